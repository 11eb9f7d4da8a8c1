"""The viser dashboard: the robot and its world in 3D, the live camera with the detected path, the
state and its time series, and the controls (start/stop, mode, controller, teleop, sim faults and
pushes).

Telemetry never blocks control: one thread of its own reads ``runtime.snapshot()`` at
``service.dashboard_hz`` and pushes what changed to viser (which runs its own thread and event
loop, drops redundant updates and windows its sends). A frame that arrives while the previous one
is still being drawn is simply skipped; the runtime never waits on the dashboard.

Scene (Fig. 5.12a): the terrain map seen from above, the robot's body and legs (forward
kinematics of ``snapshot.joint_angles`` at ``snapshot.pose``) and its track coloured by the
*predicted* terrain class: On blue, Off red, Off_left orange, Off_right green.
"""

from __future__ import annotations

import collections
import logging
import math
import threading
import time
from typing import Any

import numpy as np
import numpy.typing as npt

from control.fusion import ActiveController, Controller
from control.gait.kinematics import LegGeometry
from server.learning.session import world_terrains
from server.robot.interfaces import CameraFault
from server.runtime.interface import RuntimeInterface
from server.runtime.snapshot import TRACK_POINTS, Mode, Snapshot

log = logging.getLogger(__name__)

#: Fig. 5.12a colours of the predicted terrain class (RGB 0..255).
TERRAIN_COLOURS: dict[str, tuple[int, int, int]] = {
    "On": (40, 100, 245),
    "Off": (225, 35, 35),
    "Off_left": (255, 150, 0),
    "Off_right": (30, 175, 60),
}
#: Levels of the terrain classes in the time series (as Fig. 5.12b: On in the middle).
TERRAIN_LEVEL = {"On": 0.0, "Off_left": 1.0, "Off_right": -1.0, "Off": 2.0}
PUSH_DEG = 30.0
_XS = {"x": {"time": False}}  # uplot: the x axis is robot time in seconds, not a date


#: Segments of the track node: as many as the runtime keeps cycle-end points.
TRACK_CAPACITY = TRACK_POINTS


def srgb_to_linear(rgb: npt.ArrayLike) -> np.ndarray:
    """sRGB 0..255 -> linear-light 0..255 (IEC 61966-2-1).

    viser's client converts a node's single colour from sRGB but shows per-vertex colours as given
    (linear), which washes (40, 100, 245) out to a pale blue; per-vertex colours go through this.
    """
    c = np.asarray(rgb, dtype=float) / 255.0
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return np.round(lin * 255.0).astype(np.uint8)


def track_segments(track: Any, capacity: int = TRACK_CAPACITY, z: float = 0.03) -> tuple[np.ndarray, np.ndarray]:
    """The track as ``capacity`` line segments (points and per-vertex colours, both (capacity, 2, 3)).

    Segment k joins cycle-end points k and k+1 and takes the colour of the predicted terrain at
    its end (``TERRAIN_COLOURS``, black when unknown); the newest ``capacity`` segments are kept.
    Unused segments collapse onto the last point. The shapes never change, so the dashboard
    updates one node in place: a node removed and re-added under its name, or given arrays of a
    new length, is drawn white by the viser client.
    """
    pts = np.array([[p.x, p.y, z] for p in track], dtype=np.float32).reshape(-1, 3)[-(capacity + 1) :]
    terr = [p.terrain for p in track][-(capacity + 1) :]
    segs = np.zeros((capacity, 2, 3), dtype=np.float32)
    cols = np.zeros((capacity, 2, 3), dtype=np.uint8)
    if len(pts) == 0:
        return segs, cols
    segs[:] = pts[-1]
    n = len(pts) - 1
    if n > 0:
        segs[:n, 0] = pts[:-1]
        segs[:n, 1] = pts[1:]
        rgb = srgb_to_linear(np.array([TERRAIN_COLOURS.get(t, (0, 0, 0)) for t in terr[1:]]))
        cols[:n] = rgb[:, None, :]
    return segs, cols


def _yaw_wxyz(yaw: float) -> tuple[float, float, float, float]:
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


def terrain_map(world: Any, cell: float = 0.05) -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """The world's terrains seen from above as an RGB image (row 0 = largest y) and its bounds."""
    from server.robot.sim.terrains import TERRAINS

    x0, y0, x1, y1 = world.bounds
    xs = np.arange(x0 + cell / 2, x1, cell)
    ys = np.arange(y0 + cell / 2, y1, cell)
    X, Y = np.meshgrid(xs, ys)
    idx = world.terrain_index_at(np.column_stack([X.ravel(), Y.ravel()])).reshape(len(ys), len(xs))
    lut = np.array([TERRAINS[n].rgb for n in world.terrain_names], dtype=float)
    srgb = np.clip(lut, 0, 1) ** (1 / 2.2)  # the albedos are linear
    img = (srgb[idx] * 255).astype(np.uint8)[::-1]
    return np.ascontiguousarray(img), (x0, y0, x0 + cell * len(xs), y0 + cell * len(ys))


def draw_camera(snap: Snapshot) -> np.ndarray | None:
    """The latest camera frame with the road mask tinted and the detected path drawn on it."""
    import cv2

    if snap.frame is None:
        return None
    img = np.array(snap.frame.rgb, dtype=np.uint8, copy=True)
    v = snap.vision
    if v is not None and v.mask is not None and v.mask.shape[:2] == img.shape[:2]:
        m = v.mask.astype(bool)
        tint = np.array([40, 120, 255], dtype=np.uint16)
        img[m] = ((img[m].astype(np.uint16) * 3 + tint) // 4).astype(np.uint8)
        if len(v.path_rows):
            pts = (
                np.column_stack([np.asarray(v.path_centers, float), np.asarray(v.path_rows, float)])
                .round()
                .astype(np.int32)
            )
            cv2.polylines(img, [pts.reshape(-1, 1, 2)], False, (255, 40, 40), 2, cv2.LINE_AA)
    h, w = img.shape[:2]
    # steering: an arrow from the bottom centre, turned by the commanded turn rate
    omega = snap.steering[1]
    ang = max(-1.2, min(1.2, omega * 4.0))
    base = (w // 2, h - 6)
    tip = (int(base[0] - math.sin(ang) * h * 0.25), int(base[1] - math.cos(ang) * h * 0.25))
    cv2.arrowedLine(img, base, tip, (255, 230, 0), 2, cv2.LINE_AA, tipLength=0.25)
    label = f"q {snap.image_quality:.2f}  {snap.active_controller}"
    cv2.putText(img, label, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, label, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    if snap.faults:
        cv2.putText(
            img, ",".join(snap.faults), (6, h - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 80, 80), 1, cv2.LINE_AA
        )
    return img


def default_terrains(world: Any) -> list[str]:
    """What to learn by default: the world's road, verges and borders; on the real robot a park's."""
    if world is None:
        return ["asphalt", "grass", "grass-asphalt", "asphalt-grass"]
    return list(world_terrains(world))


def learning_markdown(view: dict | None) -> str:
    """The wizard's state for a person: what to do now, and what has been collected."""
    if not view:
        return "No session. Start one: the robot then waits to be placed on the first terrain."
    got = ", ".join(f"{k} {v}" for k, v in view["collected"].items())
    lines = [
        f"**{view['state']}** — {view['message']}",
        f"- terrain {min(view['terrain_index'] + 1, len(view['terrains']))} of {len(view['terrains'])}, "
        f"{view['cycles']} cycles each, {view['drive']}",
        f"- kept cycles: {got}" + (f" ({view['discarded']} discarded)" if view["discarded"] else ""),
        f"- into `{view['out']}`",
    ]
    if view.get("result", {}).get("model"):
        lines.append(f"- model `{view['result']['model']}` (2-fold CV {view['result']['cv_accuracy']:.1%})")
    return "\n".join(lines)


def status_markdown(snap: Snapshot) -> str:
    s = snap.status()
    pose = s["pose"]
    loops = " · ".join(
        f"{k} {v['rate_hz']:.1f}/{v['target_hz']:.0f} Hz (late p99 {v['lateness_p99_ms']:.1f} ms)"
        for k, v in s["loops"].items()
    )
    rows = [
        ("mode", f"**{s['mode']}** ({s['controller']})" + (" — walking" if s["running"] else " — halted")),
        ("active controller", f"**{s['active_controller']}**"),
        (
            "terrain predicted / true",
            f"**{s['terrain']}** / {s['true_terrain'] or '–'} ({s['true_sub_terrain'] or '–'})",
        ),
        ("image quality", f"{s['image_quality']:.2f}"),
        (
            "steering",
            f"v {s['steering']['v']:.3f} m/s, ω {s['steering']['omega']:+.3f} rad/s "
            f"(tactile {s['tactile_steering']:+.3f})",
        ),
        ("pose", "–" if pose is None else f"x {pose['x']:.2f} m, y {pose['y']:.2f} m, {pose['heading_deg']:.0f}°"),
        ("gait", f"cycle {s['gait_cycle']}, phase {s['phase'] or '–'}, bus {s['bus_health']}"),
        ("loops", loops or "–"),
        ("faults", ", ".join(s["faults"]) or "none"),
    ]
    return "\n".join(f"- {k}: {v}" for k, v in rows)


class Dashboard:
    """A viser server over a runtime; ``start()`` binds and returns the real port."""

    # Set by _loop (the update thread) before _update reads them.
    _last_frame: int
    _last_image: float
    _last_plot: float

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
        self._lock = threading.Lock()
        self._drive: tuple[float, float] | None = None  # dashboard teleop, repeated while set
        self.geometry = LegGeometry()
        s = runtime.settings.service
        self._period = 1.0 / s.dashboard_hz
        self._image_period = 1.0 / s.dashboard_image_hz
        self._plot_period = 1.0 / s.dashboard_plot_hz
        n = int(s.plot_window_s * 10) + 1
        self._hist: collections.deque[tuple[float, ...]] = collections.deque(maxlen=n)
        self.frames_sent = 0
        self.updates = 0
        self.errors = 0

    # -- lifecycle ----------------------------------------------------------------------------
    @property
    def port(self) -> int:
        return int(self.server.get_port())

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}"

    def start(self) -> int:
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
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self.server is not None:
            self.server.stop()

    # -- building -----------------------------------------------------------------------------
    def _build(self) -> None:
        import viser

        srv = self.server
        rt = self.rt
        srv.gui.configure_theme(
            control_width="large", dark_mode=False, show_share_button=False, brand_color=(40, 100, 245)
        )
        srv.scene.set_up_direction("+z")
        world = getattr(rt, "world", None)
        self._world_center = np.zeros(3)
        if world is not None:
            img, (x0, y0, x1, y1) = terrain_map(world)
            cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
            self._world_center = np.array([cx, cy, 0.0])
            srv.scene.add_image(
                "/world/terrain",
                img,
                x1 - x0,
                y1 - y0,
                format="png",
                position=(cx, cy, -0.005),
                receive_shadow=True,
                cast_shadow=False,
            )
            for i, ob in enumerate(world.spec.obstacle):
                x, y = ob.position
                sc = ob.scale
                if ob.kind == "tree":
                    srv.scene.add_cylinder(
                        f"/world/obstacles/{i}/trunk", 0.08 * sc, 1.2 * sc, (110, 75, 45), position=(x, y, 0.6 * sc)
                    )
                    srv.scene.add_icosphere(
                        f"/world/obstacles/{i}/crown",
                        0.6 * sc,
                        (50, 120, 45),
                        position=(x, y, 1.5 * sc),
                        flat_shading=True,
                        subdivisions=1,
                    )
                elif ob.kind == "bush":
                    srv.scene.add_icosphere(
                        f"/world/obstacles/{i}/bush",
                        0.35 * sc,
                        (60, 130, 50),
                        position=(x, y, 0.25 * sc),
                        flat_shading=True,
                        subdivisions=1,
                    )
                else:
                    srv.scene.add_box(
                        f"/world/obstacles/{i}/bench",
                        (140, 100, 60),
                        (1.2 * sc, 0.4 * sc, 0.45 * sc),
                        position=(x, y, 0.22 * sc),
                        wxyz=_yaw_wxyz(math.radians(ob.yaw_deg)),
                    )
        body_h = rt.settings.gait.body_height_m
        self._robot = srv.scene.add_frame("/robot", show_axes=False, position=(0, 0, body_h))
        srv.scene.add_box("/robot/body", (35, 35, 40), (0.30, 0.17, 0.045))
        srv.scene.add_box("/robot/nose", (245, 200, 0), (0.03, 0.08, 0.05), position=(0.16, 0.0, 0.01))
        self._legs = srv.scene.add_line_segments(
            "/robot/legs", self._leg_segments(np.tile([0.0, 0.3, 1.4], 6)), (200, 200, 205), thickness=0.014
        )
        self._track = srv.scene.add_line_segments("/track", *track_segments(()), thickness=0.05, visible=False)
        self._track_key: tuple = ()
        srv.scene.add_grid("/grid", width=40, height=40, cell_size=1.0, position=(0, 0, -0.01), visible=world is None)

        @srv.on_client_connect
        def _(client: Any) -> None:
            snap = rt.snapshot()
            x, y, yaw = snap.pose if snap.pose is not None else (0.0, 0.0, 0.0)
            client.camera.position = (
                x - 1.5 * math.cos(yaw) + 0.5 * math.sin(yaw),
                y - 1.5 * math.sin(yaw) - 0.5 * math.cos(yaw),
                0.9,
            )
            client.camera.look_at = (x + 0.6 * math.cos(yaw), y + 0.6 * math.sin(yaw), 0.0)
            client.camera.up_direction = (0.0, 0.0, 1.0)

        @srv.on_client_disconnect
        def _(client: Any) -> None:
            if not srv.get_clients():
                self._set_drive(None)  # nobody watching: the dashboard stops driving

        gui = srv.gui
        gui.add_markdown(
            "**hexroad** — road following by vision and touch"
            + (f" · [teleop page]({self.teleop_url})" if self.teleop_url else "")
        )
        legend = " ".join(
            '<span style="display:inline-block;width:.8em;height:.8em;'
            f'background:rgb{c};margin:0 .25em 0 .6em;border-radius:2px"></span>{k}'
            for k, c in TERRAIN_COLOURS.items()
        )
        gui.add_html(f'<div style="font-size:0.85em;padding:0 0 .3em .2em">track by predicted terrain:{legend}</div>')
        with gui.add_folder("Controls"):
            b_start = gui.add_button("Start", color="green", icon=viser.Icon.PLAYER_PLAY)
            b_stop = gui.add_button("Stop", color="red", icon=viser.Icon.PLAYER_STOP)
            self._mode = gui.add_dropdown("Mode", [m.value for m in Mode], initial_value=rt.snapshot().mode)
            self._controller = gui.add_dropdown(
                "Controller", [c.value for c in Controller], initial_value=rt.snapshot().controller
            )
            drive = gui.add_button_group(
                "Teleop",
                ["◀", "▲", "■", "▼", "▶"],
                hint="held until ■ or Stop; the runtime's deadman covers a lost dashboard",
            )
        self._message = gui.add_markdown("")

        @b_start.on_click
        def _(ev: Any) -> None:
            self._command(rt.start)

        @b_stop.on_click
        def _(ev: Any) -> None:
            self._set_drive(None)
            self._command(rt.stop)

        @self._mode.on_update
        def _(ev: Any) -> None:
            if ev.client is not None:  # a person changed it (not our own sync)
                self._command(rt.set_mode, self._mode.value)

        @self._controller.on_update
        def _(ev: Any) -> None:
            if ev.client is not None:
                self._command(rt.set_controller, self._controller.value)

        @drive.on_click
        def _(ev: Any) -> None:
            lim = rt.settings.gait.params().limits()
            v, w = {"◀": (0.0, 1.0), "▲": (1.0, 0.0), "▼": (-1.0, 0.0), "▶": (0.0, -1.0), "■": (0.0, 0.0)}[
                ev.target.value
            ]
            if v == 0 and w == 0:
                self._set_drive(None)
                self._command(rt.teleop, 0.0, 0.0)
            else:
                self._set_drive((0.8 * v * lim[0], 0.8 * w * lim[1]))

        if getattr(rt, "is_sim", False):
            with gui.add_folder("Simulation", expand_by_default=False):
                fault = gui.add_dropdown(
                    "Fault", [f.value for f in CameraFault], initial_value=CameraFault.LENS_COVERED.value
                )
                secs = gui.add_number("Seconds (0 = until cleared)", 0.0, min=0.0, max=600.0, step=1.0)
                b_fault = gui.add_button("Inject fault", color="orange")
                b_clear = gui.add_button("Clear faults")
                push = gui.add_button_group("Push (turn by hand)", [f"⟲ {PUSH_DEG:.0f}°", f"⟳ {PUSH_DEG:.0f}°"])

            @b_fault.on_click
            def _(ev: Any) -> None:
                self._command(rt.inject_fault, fault.value, secs.value or None)

            @b_clear.on_click
            def _(ev: Any) -> None:
                self._command(rt.inject_fault, None)

            @push.on_click
            def _(ev: Any) -> None:
                self._command(rt.push, PUSH_DEG if ev.target.value.startswith("⟲") else -PUSH_DEG)

        self._build_learning(gui, rt)
        with gui.add_folder("Camera"):
            cam = self.rt.settings.camera
            self._image = gui.add_image(
                np.zeros((cam.height, cam.width, 3), np.uint8),
                label="camera: road mask (blue), path (red), steering (yellow)",
                format="jpeg",
                jpeg_quality=self.rt.settings.service.jpeg_quality,
            )
        with gui.add_folder("State"):
            self._status = gui.add_markdown("")
        with gui.add_folder("Time series"):
            z = np.zeros(1)
            self._plot_q = gui.add_uplot(
                (z, z, z),
                (
                    viser.uplot.Series(label="t [s]"),
                    viser.uplot.Series(label="image quality", stroke="#1f77b4", width=2),
                    viser.uplot.Series(label="tactile active", stroke="#d62728", width=2, fill="rgba(214,39,40,0.12)"),
                ),
                title="image quality, active controller",
                aspect=2.4,
                scales=_XS,
            )
            self._plot_s = gui.add_uplot(
                (z, z, z, z),
                (
                    viser.uplot.Series(label="t [s]"),
                    viser.uplot.Series(label="ω cmd", stroke="#111", width=2),
                    viser.uplot.Series(label="ω visual", stroke="#1f77b4"),
                    viser.uplot.Series(label="θ̇ tactile", stroke="#d62728"),
                ),
                title="steering [rad/s]",
                aspect=2.4,
                scales=_XS,
            )
            self._plot_t = gui.add_uplot(
                (z, z, z),
                (
                    viser.uplot.Series(label="t [s]"),
                    viser.uplot.Series(label="predicted", stroke="#ff9600", width=2),
                    viser.uplot.Series(label="true", stroke="#888", dash=(4, 4)),
                ),
                title="terrain: Off 2 · Off_left 1 · On 0 · Off_right −1",
                aspect=2.4,
                scales=_XS,
            )

    # -- commands -----------------------------------------------------------------------------
    def _build_learning(self, gui: Any, rt: RuntimeInterface) -> None:
        """The learning wizard (§4.4.4, Fig. 4.6): plan, start, and the user's steps."""
        ls = rt.settings.learning
        with gui.add_folder("Learning", expand_by_default=False):
            terrains = gui.add_text(
                "Terrains",
                ", ".join(default_terrains(rt.world)),
                hint="sub-terrains in walking order; 'left-right' for a border (Table 5.1)",
            )
            cycles = gui.add_number("Cycles per terrain", ls.cycles_per_terrain, min=5, max=1000, step=1)
            drive = gui.add_dropdown("Drive", ["semi-autonomous", "manual"], initial_value=ls.drive)
            b_learn = gui.add_button("Start learning")
            steps = (["place"] if getattr(rt, "is_sim", False) else []) + [
                "placed",
                "repeat",
                "more",
                "next",
                "train",
                "cancel",
            ]
            step = gui.add_button_group(
                "Step",
                steps,
                hint="place: the sim puts the robot on the terrain; placed: it stands there, walk and record",
            )
            self._learning_md = gui.add_markdown(learning_markdown(None))

        @b_learn.on_click
        def _(ev: Any) -> None:
            names = [t.strip() for t in terrains.value.split(",") if t.strip()]
            self._command(rt.start_learning, names, int(cycles.value), drive.value)

        @step.on_click
        def _(ev: Any) -> None:
            self._command(rt.learning_action, ev.target.value)

    def _command(self, fn: Any, *args: Any) -> None:
        try:
            fn(*args)
            self._message.content = ""
        except ValueError as e:
            self._message.content = f"⚠️ {e}"

    def _set_drive(self, cmd: tuple[float, float] | None) -> None:
        with self._lock:
            self._drive = cmd
            self._drive_sent = 0.0

    # -- drawing ------------------------------------------------------------------------------
    def _leg_segments(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float).reshape(6, 3)
        segs = []
        for leg in range(6):
            p = self.geometry.leg_points(leg, q[leg])
            segs.extend([[p[0], p[1]], [p[1], p[2]], [p[2], p[3]]])
        return np.asarray(segs, dtype=np.float32)

    def _update_track(self, snap: Snapshot) -> None:
        tr = snap.track
        key = (len(tr), tr[-1].t if tr else None)
        if key == self._track_key:
            return
        self._track_key = key
        if len(tr) < 2:
            self._track.visible = False
            return
        segs, cols = track_segments(tr)
        with self.server.atomic():
            self._track.points = segs
            self._track.colors = cols
            self._track.visible = True

    def _update(self, snap: Snapshot, now: float) -> None:
        srv = self.server
        with srv.atomic():
            if snap.pose is not None:
                x, y, yaw = snap.pose
                self._robot.position = (x, y, self.rt.settings.gait.body_height_m)
                self._robot.wxyz = _yaw_wxyz(yaw)
            self._legs.points = self._leg_segments(snap.joint_angles)
        self._update_track(snap)
        lt = learning_markdown(snap.learning)
        if lt != self._learning_md.content:
            self._learning_md.content = lt
        text = status_markdown(snap)
        if text != self._status.content:
            self._status.content = text
        if self._mode.value != snap.mode and snap.mode in self._mode.options:
            self._mode.value = snap.mode
        if self._controller.value != snap.controller:
            self._controller.value = snap.controller
        if (
            snap.frame is not None
            and snap.frame.index != self._last_frame
            and now - self._last_image >= self._image_period
        ):
            img = draw_camera(snap)
            if img is not None:
                self._image.image = img
                self._last_frame = snap.frame.index
                self._last_image = now
                self.frames_sent += 1
        if not self._hist or snap.t - self._hist[-1][0] >= 0.1:
            self._hist.append(
                (
                    snap.t,
                    snap.image_quality,
                    1.0 if snap.active_controller == ActiveController.TACTILE else 0.0,
                    snap.steering[1],
                    snap.visual_steering[1],
                    snap.tactile_steering,
                    TERRAIN_LEVEL.get(snap.terrain, np.nan),
                    TERRAIN_LEVEL.get(snap.true_terrain, np.nan) if snap.true_terrain else np.nan,
                )
            )
        if now - self._last_plot >= self._plot_period and len(self._hist) > 1:
            self._last_plot = now
            h = np.array(self._hist, dtype=float).T
            self._plot_q.data = (h[0], h[1], h[2])
            self._plot_s.data = (h[0], h[3], h[4], h[5])
            self._plot_t.data = (h[0], h[6], h[7])

    def _loop(self) -> None:
        last: Snapshot | None = None
        self._last_frame = -1
        self._last_image = 0.0
        self._last_plot = 0.0
        self._drive_sent = 0.0
        next_t = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            try:
                with self._lock:
                    drive = self._drive
                    resend = drive is not None and now - self._drive_sent >= min(
                        0.1, self.rt.settings.service.deadman_s / 3
                    )
                    if resend:
                        self._drive_sent = now
                if resend:
                    self._command(self.rt.teleop, *drive)  # type: ignore[misc]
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
