"""The viser dashboard: the robot and its world in 3D, the live camera with the detected path, the
state and its time series, and the controls (start/stop, mode, controller, teleop, sim faults and
pushes).

Telemetry never blocks control: one thread of its own reads ``runtime.snapshot()`` at
``service.dashboard_hz`` and pushes what changed to viser (which runs its own thread and event
loop, drops redundant updates and windows its sends). A frame that arrives while the previous one
is still being drawn is simply skipped; the runtime never waits on the dashboard.

This module keeps the life cycle and the update loop; the parts are built, top to bottom, by
``web.scene`` (the 3D view), ``web.controls``, ``web.learning_panel``, ``web.camera_view`` (camera
image and state) and ``web.plots`` (time series).
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

from server.runtime.interface import RuntimeInterface
from server.runtime.snapshot import Snapshot
from web.camera_view import CameraView, StatusView
from web.control_state import busy, enabled
from web.controls import ControlPanel
from web.learning_panel import LearningPanel
from web.model_panel import ModelPanel
from web.plots import TimeSeries
from web.scene import Scene

log = logging.getLogger(__name__)


class Dashboard:
    """A viser server over a runtime; ``start()`` binds and returns the real port."""

    # Set by _build (in start) before the update thread runs.
    _scene: Scene
    _controls: ControlPanel
    _learning: LearningPanel
    _model: ModelPanel
    _camera: CameraView
    _status: StatusView
    _plots: TimeSeries

    def __init__(
        self, runtime: RuntimeInterface, *, host: str = "127.0.0.1", port: int = 8080, teleop_url: str | None = None
    ) -> None:
        self.rt = runtime
        self.host = host
        self.requested_port = port
        self.teleop_url = teleop_url
        self.server: Any = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._period = 1.0 / runtime.settings.service.dashboard_hz
        self.frames_sent = 0
        self.updates = 0
        self.errors = 0

    # -- lifecycle ----------------------------------------------------------------------------
    @property
    def port(self) -> int:
        """The port viser listens on (it moves on when the requested one is taken)."""
        return int(self.server.get_port())

    @property
    def url(self) -> str:
        """The dashboard's address."""
        return f"http://{self.host}:{self.port}"

    def start(self) -> int:
        """Start viser, build the page and the update thread; returns the real port."""
        import contextlib
        import sys

        import viser

        with contextlib.redirect_stdout(sys.stderr):  # viser's URL banner: keep stdout for JSON and our own lines
            self.server = viser.ViserServer(host=self.host, port=self.requested_port, label="hexroad", verbose=False)
        self._build()
        self._thread = threading.Thread(target=self._loop, name="dashboard", daemon=True)
        self._thread.start()
        return self.port

    def stop(self) -> None:
        """Stop the update thread and the server."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self.server is not None:
            self.server.stop()

    # -- building -----------------------------------------------------------------------------
    def _build(self) -> None:
        srv = self.server
        srv.gui.configure_theme(
            control_width="large", dark_mode=False, show_share_button=False, brand_color=(40, 100, 245)
        )
        self._scene = Scene(srv, self.rt)
        self._controls = ControlPanel(srv, self.rt, self.teleop_url)
        self._learning = LearningPanel(srv.gui, self.rt, self._controls.command)
        self._model = ModelPanel(srv.gui, self.rt)
        self._camera = CameraView(srv.gui, self.rt)
        self._status = StatusView(srv.gui)
        self._plots = TimeSeries(srv.gui, self.rt)

    def _set_drive(self, cmd: tuple[float, float] | None) -> None:
        self._controls.set_drive(cmd)

    # -- updating -----------------------------------------------------------------------------
    def _update(self, snap: Snapshot, now: float) -> None:
        self._scene.update(snap)
        status = snap.status()
        loading = self._model.loading
        can = enabled(status, sim=bool(getattr(self.rt, "is_sim", False)), loading_model=loading)
        self._learning.update(snap, can)
        self._model.update(snap, can)
        self._status.update(snap)
        self._controls.sync(snap, can, busy(status, loading_model=loading))
        if self._camera.update(snap, now):
            self.frames_sent += 1
        self._plots.update(snap, now)

    def _loop(self) -> None:
        last: Snapshot | None = None
        next_t = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            try:
                drive = self._controls.drive_due(now)
                if drive is not None:
                    self._controls.command(self.rt.teleop, *drive)
                snap = self.rt.snapshot()
                if snap is not None and snap is not last:
                    self._update(snap, now)
                    self.updates += 1
                    last = snap
            except Exception:  # the dashboard must never die; the runtime does not depend on it
                self.errors += 1
                if self.errors < 5:
                    log.exception("dashboard update failed")
            next_t += self._period
            delay = next_t - time.monotonic()
            if delay < 0:  # we fell behind: skip, do not catch up
                next_t = time.monotonic()
                delay = 0.0
            self._stop.wait(delay)
