"""rerun telemetry: the camera, road mask, invariant image and path, and the time series of image
quality, steering, predicted (and true) terrain and active controller — the decision diagram of
Fig. 5.12b, live.

A thread of its own reads ``runtime.snapshot()``; scalars go out at ``service.rerun_scalar_hz``,
images at most at ``service.rerun_image_hz`` (≤ 10 Hz), JPEG-compressed (OpenCV). rerun's SDK
batches and sends in its own threads, so a slow or absent viewer never reaches the runtime. The
image rate adapts to what the machine and the viewer carry: when logging a frame's images takes more
than a quarter of the image period (a loaded CPU, or the gRPC server blocking on a viewer that cannot
keep up), the rate halves, down to ``MIN_IMAGE_HZ``; it climbs back while logging is quick. So a slow
viewer sees fewer frames, not older ones.

Serving: the recording goes to an in-process gRPC server (``GrpcServerSink``) bound to the
service's host, buffering at most ``service.rerun_memory_limit`` for late viewers (oldest dropped
first). The browser viewer's HTML/Wasm is served by the bundled ``rerun`` CLI as a child process
bound to the same host (``rerun --serve-web --bind HOST``), because the SDK's
``serve_web_viewer`` always listens on 0.0.0.0; it dies with the service (server.service.children).
``record`` also writes an ``.rrd`` file (with its footer, so ``rerun rrd verify`` accepts it once the
service has exited).
"""

from __future__ import annotations

import importlib.util
import logging
import math
import shutil
import subprocess
import sys
import threading
import time
import urllib.parse
from pathlib import Path
from typing import Any

import numpy as np

from control.fusion import ActiveController
from server.runtime.interface import RuntimeInterface
from server.runtime.snapshot import Snapshot
from server.service import children

log = logging.getLogger(__name__)

TERRAIN_LEVEL = {"On": 0.0, "Off_left": 1.0, "Off_right": -1.0, "Off": 2.0}
CONTROLLER_LEVEL: dict[str, float] = {ActiveController.VISUAL: 0.0, ActiveController.TACTILE: 1.0}
MAX_IMAGE_HZ = 10.0
MIN_IMAGE_HZ = 0.5


def adapt_period(period: float, took_s: float, base: float) -> float:
    """The next image period: doubled when logging took over a quarter of it (up to 1/MIN_IMAGE_HZ),
    back towards ``base`` by a tenth when it took under a twentieth."""
    if took_s > 0.25 * period:
        return min(period * 2.0, max(base, 1.0 / MIN_IMAGE_HZ))
    if took_s < 0.05 * period:
        return max(base, period / 1.1)
    return period


def blueprint() -> Any:
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(origin="/camera", name="camera, road mask, path"),
                rrb.Spatial2DView(origin="/invariant", name="invariant image (Eq. 4.11)"),
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="/series/terrain", name="terrain: Off 2 · Off_left 1 · On 0 · Off_right −1"),
                rrb.TimeSeriesView(origin="/series/image_quality", name="image quality"),
                rrb.TimeSeriesView(origin="/series/steering", name="steering [rad/s]"),
                rrb.TimeSeriesView(origin="/series/active_controller", name="active controller: visual 0 · tactile 1"),
            ),
            column_shares=[2, 3],
        ),
        collapse_panels=True,
    )


def _rerun_cli() -> str | None:
    """The bundled rerun binary itself: the venv's ``rerun`` is a Python script that runs it as a
    child of its own, which a signal to the script would leave running."""
    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.origin is not None:
        exe = Path(spec.origin).parent / "rerun"
        if exe.exists():
            return str(exe)
    here = Path(sys.executable).parent / "rerun"
    return str(here) if here.exists() else shutil.which("rerun")


class Telemetry:
    """Logs snapshots to rerun; ``start()`` opens the sinks and the logging thread."""

    def __init__(
        self,
        runtime: RuntimeInterface,
        *,
        host: str = "127.0.0.1",
        grpc_port: int | None = 9876,
        web_port: int | None = None,
        record: str | Path | None = None,
        recording_id: str | None = None,
    ) -> None:
        self.rt = runtime
        self.host = host
        self.grpc_port = grpc_port
        self.web_port = web_port
        self.record = Path(record) if record else None
        self.recording_id = recording_id or f"hexroad-{int(time.time())}"
        s = runtime.settings.service
        self._image_period = 1.0 / min(s.rerun_image_hz, MAX_IMAGE_HZ)
        self.image_period = self._image_period  # the adapted period now (adapt_period)
        self._scalar_period = 1.0 / s.rerun_scalar_hz
        self._jpeg = s.jpeg_quality
        self._memory_limit = s.rerun_memory_limit
        self.rec: Any = None
        self.grpc_uri: str | None = None
        self._viewer: subprocess.Popen | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._lut: tuple[float, np.ndarray] | None = None
        self.images_logged = 0
        self.scalars_logged = 0
        self.errors = 0

    @property
    def viewer_url(self) -> str | None:
        if self.web_port is None or self.grpc_uri is None:
            return None
        return f"http://{self.host}:{self.web_port}/?url={urllib.parse.quote(self.grpc_uri, safe='')}"

    def start(self) -> None:
        import rerun as rr

        rec = rr.RecordingStream("hexroad", recording_id=self.recording_id)
        sinks: list[rr.GrpcServerSink | rr.FileSink] = []
        if self.grpc_port is not None:
            grpc = rr.GrpcServerSink(bind_ip=self.host, port=self.grpc_port, server_memory_limit=self._memory_limit)
            sinks.append(grpc)
            self.grpc_uri = grpc.uri
        if self.record is not None:
            self.record.parent.mkdir(parents=True, exist_ok=True)
            sinks.append(rr.FileSink(str(self.record)))
        if not sinks:
            raise ValueError("telemetry: neither a gRPC port nor a recording file")
        rec.set_sinks(*sinks, default_blueprint=blueprint())
        self.rec = rec
        self._static()
        if self.web_port is not None and self.grpc_uri is not None:
            self._start_viewer()
        self._thread = threading.Thread(target=self._loop, name="telemetry", daemon=True)
        self._thread.start()

    def _start_viewer(self) -> None:
        cli = _rerun_cli()
        if cli is None:
            log.warning("rerun CLI not found: no web viewer (the gRPC server still runs at %s)", self.grpc_uri)
            self.web_port = None
            return
        assert self.grpc_uri is not None  # start() calls this only with a gRPC server
        cmd = [cli, "--serve-web", "--bind", self.host, "--web-viewer-port", str(self.web_port), self.grpc_uri]
        quiet = subprocess.DEVNULL
        self._viewer = children.spawn(cmd, stdin=quiet, stdout=quiet, stderr=quiet)

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=3.0)
        if self._viewer is not None:
            children.stop(self._viewer, timeout=3.0)
            self._viewer = None
        if self.rec is not None:
            try:
                self.rec.flush(timeout_sec=5.0)
            except TypeError:
                self.rec.flush()
            self.rec.disconnect()
            self.rec = None

    # -- logging ------------------------------------------------------------------------------
    def _static(self) -> None:
        import rerun as rr

        rec = self.rec
        rec.log(
            "/camera/mask",
            rr.AnnotationContext([(0, "background", (0, 0, 0, 0)), (1, "road", (40, 120, 255, 110))]),
            static=True,
        )
        rec.log(
            "/series/terrain",
            rr.SeriesLines(names=["predicted", "true"], colors=[(255, 150, 0), (130, 130, 130)], widths=[2.5, 1.5]),
            static=True,
        )
        rec.log(
            "/series/image_quality", rr.SeriesLines(names=["q"], colors=[(31, 119, 180)], widths=[2.0]), static=True
        )
        rec.log(
            "/series/steering",
            rr.SeriesLines(
                names=["commanded ω", "visual ω", "tactile θ̇"],
                colors=[(20, 20, 20), (31, 119, 180), (214, 39, 40)],
                widths=[2.0, 1.2, 1.2],
            ),
            static=True,
        )
        rec.log(
            "/series/active_controller",
            rr.SeriesLines(names=["active (0 visual, 1 tactile)"], colors=[(214, 39, 40)], widths=[2.0]),
            static=True,
        )
        world = getattr(self.rt, "world", None)
        rec.log(
            "/info",
            rr.TextDocument(
                f"hexroad: world {getattr(world, 'name', '–')}, backend {'sim' if self.rt.is_sim else 'serial'}"
            ),
            static=True,
        )

    def _invariant(self, snap: Snapshot) -> np.ndarray | None:
        v = snap.vision
        if v is not None and v.invariant is not None:
            return v.invariant
        theta = getattr(getattr(self.rt, "vision", None), "theta_deg", None)
        if theta is None or snap.frame is None:
            return None
        from perception.vision.intrinsic import invariant_fast, invariant_lut

        if self._lut is None or self._lut[0] != theta:
            self._lut = (theta, invariant_lut(theta))
        inv = invariant_fast(np.ascontiguousarray(snap.frame.rgb), self._lut[1])
        lo, hi = np.percentile(inv, (1, 99))
        return (np.clip((inv - lo) / max(hi - lo, 1e-6), 0, 1) * 255).astype(np.uint8)

    def log_images(self, snap: Snapshot) -> None:
        import rerun as rr

        rec = self.rec
        f = snap.frame
        if f is None:
            return
        rec.set_time("robot_time", duration=float(f.t))
        rec.log("/camera", self._jpeg_image(f.rgb))
        v = snap.vision
        if v is not None and v.mask is not None:
            rec.log("/camera/mask", rr.SegmentationImage(np.ascontiguousarray(v.mask.astype(np.uint8))))
            if len(v.path_rows):
                strip = np.column_stack([np.asarray(v.path_centers, float), np.asarray(v.path_rows, float)])
                rec.log("/camera/path", rr.LineStrips2D([strip], colors=[(255, 40, 40)], radii=[1.5]))
            else:
                rec.log("/camera/path", rr.Clear(recursive=False))
        inv = self._invariant(snap)
        if inv is not None:
            rec.log("/invariant", self._jpeg_image(inv))
        self.images_logged += 1

    def _jpeg_image(self, img: np.ndarray) -> Any:
        """An RGB or grey image as a JPEG for rerun (OpenCV encodes ~2x faster than the SDK's Pillow)."""
        import cv2
        import rerun as rr

        bgr = cv2.cvtColor(img, cv2.COLOR_RGB2BGR) if img.ndim == 3 else np.ascontiguousarray(img)
        ok, jpg = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, self._jpeg])
        if not ok:
            raise ValueError("telemetry: JPEG encoding failed")
        return rr.EncodedImage(contents=jpg.tobytes(), media_type="image/jpeg")

    def log_scalars(self, snap: Snapshot) -> None:
        import rerun as rr

        rec = self.rec
        rec.set_time("robot_time", duration=float(snap.t))
        true = TERRAIN_LEVEL.get(snap.true_terrain, math.nan) if snap.true_terrain else math.nan
        rec.log("/series/terrain", rr.Scalars(np.array([TERRAIN_LEVEL.get(snap.terrain, math.nan), true])))
        rec.log("/series/image_quality", rr.Scalars(float(snap.image_quality)))
        rec.log(
            "/series/steering",
            rr.Scalars(np.array([snap.steering[1], snap.visual_steering[1], snap.tactile_steering], dtype=float)),
        )
        rec.log("/series/active_controller", rr.Scalars(CONTROLLER_LEVEL.get(snap.active_controller, math.nan)))
        self.scalars_logged += 1

    def _loop(self) -> None:
        last_t = -math.inf
        last_frame = -1
        last_image = 0.0
        period = min(self._scalar_period, self._image_period) / 2
        while not self._stop.wait(period):
            now = time.monotonic()
            try:
                snap = self.rt.snapshot()
                if snap is None:
                    continue
                if snap.t - last_t >= self._scalar_period * 0.999:
                    self.log_scalars(snap)
                    last_t = snap.t
                if (
                    snap.frame is not None
                    and snap.frame.index != last_frame
                    and now - last_image >= self.image_period * 0.999
                ):
                    t0 = time.perf_counter()
                    self.log_images(snap)
                    self.image_period = adapt_period(self.image_period, time.perf_counter() - t0, self._image_period)
                    last_frame = snap.frame.index
                    last_image = now
            except Exception:  # telemetry must never take the service down
                self.errors += 1
                if self.errors < 5:
                    log.exception("telemetry logging failed")
