"""A small stand-in for server.runtime.supervisor.Runtime with the same contract
(server/runtime/interface.py RuntimeInterface), for the service's unit tests.

It walks a point robot along its commanded speed and turn rate at the gait rate, makes a synthetic
camera frame and vision result at the camera rate, keeps a track, honours the deadman, and
validates commands as the real runtime does (ValueError naming the field, state unchanged).
No MuJoCo, no rendering: the REST, dashboard and telemetry code can be tested in milliseconds.
"""

from __future__ import annotations

import asyncio
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from control.fusion import ActiveController, Controller
from server.config.settings import Settings
from server.robot.interfaces import CameraFault, Frame
from server.robot.sim.world import World, load_world
from server.runtime.snapshot import LoopStats, Mode, Snapshot, TrackPoint, VisionView


class FakeRuntime:
    def __init__(
        self, world: str | Path = "park-curved", settings: Settings | None = None, *, sim: bool = True
    ) -> None:
        self.settings = settings or Settings()
        self.is_sim = sim
        self.world: World | None = load_world(world) if sim else None
        self.calls: list[tuple] = []
        self._lock = threading.Lock()
        self._closed = threading.Event()
        self.mode: str = Mode.IDLE
        self.controller: str = Controller.FUSED
        self.running = False
        self.teleop_cmd = (0.0, 0.0)
        self._teleop_at = 0.0
        x, y, h = self.world.spec.start.pose if self.world else (0.0, 0.0, 0.0)
        self.pose = [float(x), float(y), float(np.deg2rad(h))]
        self.t = 0.0
        self.cycle = 0
        self.faults: dict[str, float | None] = {}
        self.track: list[TrackPoint] = []
        self.frame_index = 0
        self.model_path: str | None = None
        self.ticks = 0
        self._last_view: tuple[Frame, VisionView] | None = None
        self._snap = self._make_snapshot(None, None)

    @classmethod
    def for_sim(cls, world, settings, *, lockstep=False, seed=None) -> FakeRuntime:
        return cls(world, settings)

    @property
    def learning(self) -> None:
        """The fake has no learning wizard (tests/server/service/test_api_learning.py uses the real runtime)."""
        return None

    def limits(self) -> tuple[float, float]:
        return self.settings.gait.params().limits()

    # -- commands (thread-safe, non-blocking) ---------------------------------------------
    def start(self) -> None:
        with self._lock:
            self.calls.append(("start",))
            if self.mode in (Mode.IDLE, Mode.TELEOP):
                self.mode = Mode.AUTONOMOUS
            self.running = True

    def stop(self) -> None:
        with self._lock:
            self.calls.append(("stop",))
            self.running = False
            self.teleop_cmd = (0.0, 0.0)

    def set_mode(self, mode: str) -> None:
        if mode not in tuple(Mode):
            raise ValueError(f"mode: unknown mode {mode!r} (known: {', '.join(Mode)})")
        with self._lock:
            self.calls.append(("mode", mode))
            self.mode = mode

    def set_controller(self, controller: str) -> None:
        if controller not in tuple(Controller):
            raise ValueError(f"controller: unknown controller {controller!r} (known: {', '.join(Controller)})")
        with self._lock:
            self.calls.append(("controller", controller))
            self.controller = controller

    def teleop(self, speed_m_s: float, turn_rad_s: float) -> None:
        if not np.isfinite(speed_m_s):
            raise ValueError("speed_m_s: must be finite")
        if not np.isfinite(turn_rad_s):
            raise ValueError("turn_rad_s: must be finite")
        with self._lock:
            self.calls.append(("teleop", speed_m_s, turn_rad_s))
            self.teleop_cmd = (float(speed_m_s), float(turn_rad_s))
            self._teleop_at = time.monotonic()

    def get_params(self) -> dict:
        return self.settings.model_dump()

    def set_params(self, changes: dict) -> dict:
        if not isinstance(changes, dict):
            raise ValueError("params: expected {section: {field: value}}")
        data = self.settings.model_dump()
        for section, fields in changes.items():
            if section not in data:
                raise ValueError(f"{section}: unknown section")
            if not isinstance(fields, dict):
                raise ValueError(f"{section}: expected {{field: value}}")
            for k, v in fields.items():
                if k not in data[section]:
                    raise ValueError(f"{section}.{k}: unknown parameter")
                data[section][k] = v
        try:
            new = Settings(**data)
        except Exception as e:  # pydantic ValidationError
            err = e.errors()[0]  # type: ignore[attr-defined]
            raise ValueError(f"{'.'.join(map(str, err['loc']))}: {err['msg']}") from None
        with self._lock:
            self.calls.append(("params", changes))
            self.settings = new
        return {s: {k: new.model_dump()[s][k] for k in f} for s, f in changes.items()}

    def load_terrain_model(self, path) -> None:
        from perception.terrain.classifier import TerrainModelError

        if path is None:  # the shipped model
            with self._lock:
                self.calls.append(("model", None))
                self.model_path = None
                self._snap = replace(self._snap, terrain_model=self._model_info())
            return
        p = Path(path)
        if not p.is_file():
            raise TerrainModelError(f"{p}: cannot read model file: No such file or directory")
        if not p.read_bytes().startswith(b"PK"):
            raise TerrainModelError(f"{p}: not a readable terrain model")
        with self._lock:
            self.calls.append(("model", str(p)))
            self.model_path = str(p)
            self._snap = replace(self._snap, terrain_model=self._model_info())

    def _model_info(self) -> dict:
        source = "shipped" if self.model_path is None else "file"
        return {"source": source, "path": self.model_path or "shipped.skops", "terrains": ["asphalt", "grass"]}

    def inject_fault(self, kind: str | None, seconds: float | None = None) -> None:
        if not self.is_sim:
            raise ValueError("fault: only in simulation")
        if kind is not None and kind not in tuple(CameraFault):
            raise ValueError(f"kind: unknown fault {kind!r} (known: {', '.join(CameraFault)})")
        if seconds is not None and not (seconds > 0):
            raise ValueError("seconds: must be > 0")
        with self._lock:
            self.calls.append(("fault", kind, seconds))
            if kind is None:
                self.faults.clear()
            else:
                self.faults[kind] = None if seconds is None else self.t + seconds

    def push(self, yaw_deg: float) -> None:
        if not self.is_sim:
            raise ValueError("push: only in simulation")
        with self._lock:
            self.calls.append(("push", yaw_deg))
            self.pose[2] += np.deg2rad(yaw_deg)

    def place(self, x: float, y: float, heading_deg: float) -> None:
        if not self.is_sim:
            raise ValueError("place: only in simulation")
        if self.world is not None and not self.world.contains(x, y):
            raise ValueError(f"x, y: ({x}, {y}) is off the map")
        with self._lock:
            self.calls.append(("place", x, y, heading_deg))
            self.pose = [float(x), float(y), float(np.deg2rad(heading_deg))]

    # -- loops ------------------------------------------------------------------------------
    def start_learning(
        self,
        terrains: list[str],
        cycles: int | None = None,
        drive: str | None = None,
        out: str | Path | None = None,
        validate: int | None = None,
        extend: str | Path | None = None,
        merge: list[str | Path] | None = None,
    ) -> dict:
        raise ValueError("learning: the fake runtime has no wizard")

    def learning_action(self, action: str, confirm: bool = False) -> dict:
        raise ValueError("learning: no session; start one with POST /api/learning/start")

    def snapshot(self) -> Snapshot:
        return self._snap

    def close(self) -> None:
        self._closed.set()

    async def run(self, seconds: float | None = None) -> None:
        dt = 1.0 / self.settings.gait.tick_hz
        cam_every = max(1, int(round(self.settings.gait.tick_hz / self.settings.camera.fps)))
        next_t = time.perf_counter()
        end = None if seconds is None else self.t + seconds
        while not self._closed.is_set() and (end is None or self.t < end):
            self.step(dt, camera=self.ticks % cam_every == 0)
            next_t += dt
            await asyncio.sleep(max(0.0, next_t - time.perf_counter()))

    def step(self, dt: float, camera: bool = True) -> None:
        """One gait tick of the fake robot."""
        with self._lock:
            self.ticks += 1
            self.t += dt
            if self.teleop_cmd != (0.0, 0.0) and time.monotonic() - self._teleop_at > self.settings.service.deadman_s:
                self.teleop_cmd = (0.0, 0.0)
            v, w = 0.0, 0.0
            if self.running and self.mode == Mode.TELEOP:
                v, w = self.teleop_cmd
            elif self.running and self.mode == Mode.AUTONOMOUS:
                v, w = self.settings.gait.default_speed_m_s, 0.05 * np.sin(self.t)
            self.pose[2] += w * dt
            self.pose[0] += v * dt * np.cos(self.pose[2])
            self.pose[1] += v * dt * np.sin(self.pose[2])
            self.faults = {k: e for k, e in self.faults.items() if e is None or e > self.t}
            if self.running and self.ticks % 50 == 0:
                self.cycle += 1
                terrain = ("On", "Off_left", "On", "Off_right", "Off")[self.cycle % 5]
                active = ActiveController.VISUAL if self.cycle % 3 else ActiveController.TACTILE
                self.track.append(TrackPoint(self.t, self.pose[0], self.pose[1], terrain, "On", active))
                self.track = self.track[-500:]
            if camera or self._last_view is None:
                self.frame_index += 1
                self._last_view = self._camera()
            self._snap = self._make_snapshot(*self._last_view, (v, w))

    def _camera(self) -> tuple[Frame, VisionView]:
        h, w = self.settings.camera.height, self.settings.camera.width
        k = self.frame_index
        img = np.zeros((h, w, 3), np.uint8)
        img[:] = (60, 110, 40)
        cols = np.arange(w)
        rows = np.arange(h)[:, None]
        centre = w / 2 + 30 * np.sin(k / 10.0)
        half = 20 + rows * 0.5
        road = np.abs(cols[None, :] - centre) < half
        img[road] = (90, 90, 95)
        img[: h // 3] = (150, 190, 230)
        if CameraFault.LENS_COVERED in self.faults or CameraFault.DARKNESS in self.faults:
            img[:] = 5
        mask = road.astype(np.uint8)
        mask[: h // 3] = 0
        path_rows = np.arange(h // 2, h, 4)
        centers = np.full(len(path_rows), centre)
        q = 0.0 if CameraFault.LENS_COVERED in self.faults else 0.8
        frame = Frame(rgb=img, t=self.t, index=k)
        vision = VisionView(
            k,
            self.t,
            mask,
            (img[..., 0] // 2).astype(np.uint8),
            path_rows,
            centers,
            0.01 * np.sin(k / 10.0),
            0.045,
            q,
            "intrinsic",
        )
        return frame, vision

    def _make_snapshot(self, frame, vision, steering=(0.0, 0.0)) -> Snapshot:
        stats = {
            "gait": LoopStats("gait", self.settings.gait.tick_hz, self.settings.gait.tick_hz, 0.4, 1.0, 0, self.ticks),
            "vision": LoopStats(
                "vision", self.settings.camera.fps, self.settings.camera.fps, 1.0, 2.0, 0, self.frame_index
            ),
        }
        return Snapshot(
            t=self.t,
            wall=time.time(),
            backend="sim" if self.is_sim else "serial",
            world=self.world.name if self.world else None,
            mode=self.mode,
            controller=self.controller,
            running=self.running,
            active_controller=ActiveController.VISUAL,
            terrain="On",
            true_terrain="On" if self.is_sim else None,
            true_sub_terrain="asphalt" if self.is_sim else None,
            image_quality=0.8 if vision is not None else 0.0,
            steering=(float(steering[0]), float(steering[1])),
            visual_steering=(0.045, 0.0),
            tactile_steering=0.0,
            pose=(self.pose[0], self.pose[1], self.pose[2]),
            gait_cycle=self.cycle,
            phase="BL_A" if self.running else None,
            joint_angles=np.tile(np.array([0.0, 0.3, 1.4]), 6),
            frame=frame,
            vision=vision,
            loops=stats,
            track=tuple(self.track),
            faults=tuple(self.faults),
            bus_health="ok",
            e_threshold=12.0,
            terrain_model=self._model_info(),
        )
