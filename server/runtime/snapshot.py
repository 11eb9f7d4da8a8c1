"""The immutable state the runtime publishes for telemetry (REST status, dashboard, rerun).

Readers never block the control loops: the runtime replaces ``Runtime.snapshot()`` as a whole each
gait tick (a new frozen object), and a reader takes whichever is current. Arrays in a snapshot are
never written again after publication.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from enum import StrEnum
from functools import cached_property
from typing import Any

import numpy as np

from perception.vision.pipeline import equalise
from server.robot.interfaces import Frame


class Mode(StrEnum):
    """What the runtime is doing; the values are the names in REST and JSON."""

    IDLE = "idle"
    TELEOP = "teleop"
    AUTONOMOUS = "autonomous"
    LEARNING = "learning"


@dataclass(frozen=True)
class LoopStats:
    """Measured rate and lateness of one loop (gait, vision, classify)."""

    name: str
    target_hz: float
    rate_hz: float  # measured over the last second of the robot clock
    lateness_p99_ms: float  # wall-clock lateness of the tick start vs its deadline (live mode)
    lateness_max_ms: float
    overruns: int  # ticks that started more than one period late
    ticks: int
    real_time_factor: float = 1.0  # robot s per wall s over the last second (elastic sim: < 1 if overloaded)


#: Cycle-end points the runtime keeps in ``Snapshot.track``.
TRACK_POINTS = 2000


@dataclass(frozen=True)
class TrackPoint:
    t: float
    x: float
    y: float
    terrain: str  # predicted class when the point was recorded (On, Off, Off_left, Off_right)
    true_terrain: str | None
    active_controller: str


@dataclass(frozen=True)
class VisionView:
    """The latest vision result, for drawing: mask (H, W) uint8 0/1, path centre per row."""

    frame_index: int
    t: float
    mask: np.ndarray
    invariant_raw: np.ndarray | None  # the intrinsic image (H, W) as computed (float), when the intrinsic method ran
    path_rows: np.ndarray  # row indices with a path
    path_centers: np.ndarray  # centre column per such row
    omega: float
    v: float
    quality: float
    method: str

    @classmethod
    def of(cls, frame: Frame, res: Any) -> VisionView:
        """The view of a frame's vision result (server.vision.facade.VisionResult)."""
        return cls(
            frame_index=frame.index,
            t=frame.t,
            mask=res.mask,
            invariant_raw=res.invariant_raw,
            path_rows=res.path.rows,
            path_centers=res.path.centers,
            omega=res.omega,
            v=res.v,
            quality=res.quality,
            method=res.method,
        )

    @cached_property
    def invariant(self) -> np.ndarray | None:
        """The intrinsic image scaled and equalised for display, uint8 (H, W): computed by the viewer
        that asks (once per view), not in the control loop (issue 13: 0.3 ms of the vision tick)."""
        return None if self.invariant_raw is None else equalise(self.invariant_raw)


@dataclass(frozen=True)
class Snapshot:
    t: float  # robot clock [s]
    wall: float  # time.time() at publication
    backend: str  # "sim" or "serial"
    world: str | None
    mode: str  # a Mode
    controller: str  # a control.fusion.Controller: what autonomous mode uses
    running: bool  # the gait is walking (not halted)
    active_controller: str  # "visual" or "tactile": who steers now (fused: the switch's choice)
    terrain: str  # predicted class (On until enough data)
    true_terrain: str | None  # sim only: ground truth class (Eq. 4.1)
    true_sub_terrain: str | None  # sim only: e.g. "asphalt-grass"
    image_quality: float  # q of the latest frame (0 when no frame), Eq. 4.17
    steering: tuple[float, float]  # commanded (v [m/s], ω [rad/s]) this cycle
    visual_steering: tuple[float, float]
    tactile_steering: float  # θ̇ of Eq. 4.3 as the turn rate it asks of the gait [rad/s]
    pose: tuple[float, float, float] | None  # x [m], y [m], heading [rad] (sim: ground truth)
    gait_cycle: int
    phase: str | None
    joint_angles: np.ndarray  # (18,) rad, measured where read, else goal
    frame: Frame | None  # latest camera frame
    vision: VisionView | None
    loops: dict[str, LoopStats]
    track: tuple[TrackPoint, ...]  # last N cycle-end points
    faults: tuple[str, ...]  # active faults (sim camera faults, servo faults)
    bus_health: str  # "ok", "stand", "torque_off"
    e_threshold: float | None
    events: tuple[str, ...] = field(default=())  # recent log lines
    learning: dict | None = None  # the learning wizard's state (server.learning.session.LearningSession.view)
    terrain_model: dict | None = (
        None  # the classifier in use: source, path, terrains (server.terrain.dataset.model_info)
    )

    def status(self) -> dict:
        """JSON-ready summary (no images) for REST and scripts."""
        d = {
            "t": round(self.t, 3),
            "backend": self.backend,
            "world": self.world,
            "mode": self.mode,
            "controller": self.controller,
            "running": self.running,
            "active_controller": self.active_controller,
            "terrain": self.terrain,
            "true_terrain": self.true_terrain,
            "true_sub_terrain": self.true_sub_terrain,
            "image_quality": round(float(self.image_quality), 4),
            "steering": {"v": round(self.steering[0], 4), "omega": round(self.steering[1], 4)},
            "visual_steering": {"v": round(self.visual_steering[0], 4), "omega": round(self.visual_steering[1], 4)},
            "tactile_steering": round(self.tactile_steering, 4),
            "pose": None
            if self.pose is None
            else {
                "x": round(self.pose[0], 4),
                "y": round(self.pose[1], 4),
                "heading_deg": round(float(np.rad2deg(self.pose[2])), 2),
            },
            "gait_cycle": self.gait_cycle,
            "phase": self.phase,
            "loops": {
                k: {kk: (round(vv, 3) if isinstance(vv, float) else vv) for kk, vv in asdict(v).items()}
                for k, v in self.loops.items()
            },
            "faults": list(self.faults),
            "bus_health": self.bus_health,
            "e_threshold": self.e_threshold,
            "frame_index": None if self.frame is None else self.frame.index,
            "events": list(self.events[-10:]),
            "learning": self.learning,
            "terrain_model": self.terrain_model,
        }
        return d
