"""The simulated robot as a runtime backend: MuJoCo physics, its servo bus, its camera, its hand.

The gait loop steps the physics (``advance_to``); nothing else touches the model's state while it
runs, except the hand (``place``, ``push``), which the runtime applies between gait ticks.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from server.config.settings import Settings
from server.resources import MODELS_DIR
from server.robot.interfaces import Backend, Frame, GroundTruth, ServoBus
from server.robot.sim.bus import SimServoBus
from server.robot.sim.camera import SimCamera
from server.robot.sim.faults import physics_fault
from server.robot.sim.simulator import SimRobot
from server.robot.sim.world import World, load_world

#: Image-quality Gaussians of the simulated camera (§4.4.1); the real camera's are the default one's.
SIM_QUALITY_MODEL = MODELS_DIR / "image_quality_sim.json"
#: The simulated camera's invariant direction θ (Eq. 4.11): orthogonal to the log-chromaticity
#: shift between shadow (sky only: 0.30, 0.34, 0.46) and sunlight (+ sun 1.0, 0.88, 0.70), which is
#: 157.4-160.3 deg for grey and green surfaces; Alg. 4.2 on a frame with a shadow across the road
#: gives 158 (tests/perception/vision/test_sim_shadow.py). Calibrated once per camera, as the seed
#: does; frames without shadows calibrate to ~145 deg, which leaves shadows in the invariant.
SIM_THETA_DEG = 158.0


def sim_settings(settings: Settings | None) -> Settings:
    """A copy of the settings with the simulated camera's quality model and θ where none is set."""
    settings = (settings or Settings()).model_copy(deep=True)
    if settings.quality.model_file is None:
        settings.quality.model_file = str(SIM_QUALITY_MODEL)
    if settings.vision.theta_deg is None:
        settings.vision.theta_deg = SIM_THETA_DEG
    return settings


@dataclass
class SimBackend:
    """The in-process MuJoCo robot: the gait loop steps its physics (no other thread touches it)."""

    sim: SimRobot
    bus: ServoBus
    camera: SimCamera | None
    world: World
    kind: str = "sim"
    steps_physics: bool = True
    #: The latched physics fault (server/robot/sim/faults.py), None while all is well; placing clears it.
    fault: str | None = field(default=None, init=False)
    _resets_seen: int = field(default=0, init=False)

    @classmethod
    def open(
        cls,
        world: str | Path | World,
        settings: Settings,
        *,
        seed: int | None = None,
        start: tuple[float, float, float] | None = None,
        camera: bool = True,
    ) -> SimBackend:
        """The robot in ``world`` (a shipped name, a TOML file or a World), at ``start`` or the world's start.

        ``camera=False`` renders nothing (blind tactile experiments run several times faster)."""
        w = load_world(world) if isinstance(world, (str, Path)) else world
        robot = SimRobot(w, settings, seed=seed)
        if start is not None:
            robot.place(*start)
        cam = SimCamera(robot.model, settings.camera.width, settings.camera.height, robot.seed) if camera else None
        return cls(robot, SimServoBus(robot), cam, w)

    @property
    def time(self) -> float:
        return self.sim.time

    @property
    def sim_controls(self) -> SimBackend:
        return self

    def advance_to(self, t: float) -> None:
        """Step the physics up to robot time t (whole time steps; none if already there)."""
        ts = self.sim.model.opt.timestep
        n = int(round((t - self.sim.time) / ts))
        if n > 0:
            self.sim.advance(n * ts)
            self._check()

    def _check(self) -> None:
        """Latch the first physics fault (off the world, tipped over, MuJoCo's reset)."""
        if self.fault is not None:
            return
        resets = self.sim.bad_acceleration_resets()
        new, self._resets_seen = max(0, resets - self._resets_seen), resets
        finite = self.sim.state_finite()
        x, y, _ = self.sim.pose() if finite else (0.0, 0.0, 0.0)
        roll, pitch = self.sim.roll_pitch() if finite else (0.0, 0.0)
        self.fault = physics_fault(x, y, roll, pitch, bounds=self.world.bounds, finite=finite, resets=new)

    def grab_frame(self, t: float) -> Frame | None:
        """Render the robot's state now (None without a camera or under the ``no_frames`` fault)."""
        if self.camera is None:
            return None
        qpos, ts = self.sim.state_copy()
        return self.camera.render(qpos, ts)

    def ground_truth(self) -> GroundTruth:
        return self.sim.ground_truth()

    def pose(self) -> tuple[float, float, float]:
        return self.sim.pose()

    def health(self) -> str:
        """ "stand" while a physics fault is latched (the gait halts on a safe stance), else "ok"."""
        return "ok" if self.fault is None else "stand"

    def faults(self) -> tuple[str, ...]:
        out = () if self.fault is None else (self.fault,)
        if self.camera is None or self.camera.fault is None:
            return out
        return (*out, f"camera: {self.camera.fault}")

    def clear_faults(self) -> None:
        """Forget a latched physics fault (the next tick finds it again if its cause remains)."""
        self.fault = None
        self._resets_seen = self.sim.bad_acceleration_resets()

    # -- the hand (SimControls) ----------------------------------------------------------------------
    def check_place(self, x: float, y: float) -> None:
        if not self.world.contains(x, y, inset=0.3):
            raise ValueError(f"x, y: ({x}, {y}) is off the map {np.round(self.world.bounds, 2).tolist()}")

    def place(self, x: float, y: float, heading_deg: float) -> None:
        """Put the robot there, standing; the physics clock goes on (the runtime's loops step it to their time).
        A latched physics fault is cleared: the hand has put the robot back on its feet."""
        self.sim.place(x, y, heading_deg, keep_time=True)
        self.clear_faults()

    def push(self, yaw_deg: float) -> None:
        self.sim.push(yaw_deg)

    def set_camera_fault(self, kind: str | None) -> None:
        if self.camera is None:
            raise ValueError("fault: this run has no camera")
        self.camera.set_fault(kind)

    def close(self) -> None:
        if self.camera is not None:
            self.camera.close()


def simulated(backend: Backend) -> SimRobot:
    """The simulator behind ``backend``; TypeError on the real robot (for sim-only experiments)."""
    if not isinstance(backend, SimBackend):
        raise TypeError(f"needs the simulated robot, got the {backend.kind} backend")
    return backend.sim
