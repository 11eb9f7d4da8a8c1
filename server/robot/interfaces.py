"""The interfaces the runtime drives: a servo bus, a camera, and the backend that holds them.

Both backends implement them, the MuJoCo simulator (``server.robot.sim.backend``) and the real robot
(``server.robot.hardware``: ``server.robot.ax12.bus``, ``server.robot.camera``), so that the loops
never know which one they drive. Everything on the bus is in servo ticks (AX-12A: 0..1023 over 300 deg, 512 = centre).
"""

from __future__ import annotations

import abc
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Protocol

import numpy as np


@dataclass(frozen=True, slots=True)
class ServoReading:
    """One read of one servo: present position and load, as the AX-12A reports them."""

    servo_id: int
    position: int  # ticks, 0..1023
    load: int  # signed, -1023..1023 (AX-12A: 10 bits + direction bit), positive = CCW
    t: float  # seconds, on the robot's clock, when the value was sampled


class CameraFault(StrEnum):
    """The faults the simulated camera can be given (fusion experiments); the names REST and scenario files use."""

    LENS_COVERED = "lens_covered"  # black
    DARKNESS = "darkness"
    OVEREXPOSURE = "overexposure"
    NO_FRAMES = "no_frames"  # the camera stops delivering


class ServoBusError(RuntimeError):
    """A servo did not answer, or answered with an error byte; the message names the servo."""

    def __init__(self, message: str, servo_id: int | None = None, error: str | None = None):
        super().__init__(message)
        self.servo_id = servo_id
        self.error = error


class ServoBus(abc.ABC):
    """A half-duplex bus of position servos (AX-12A, Protocol 1.0)."""

    @property
    @abc.abstractmethod
    def servo_ids(self) -> tuple[int, ...]:
        """IDs of the servos on this bus."""

    @abc.abstractmethod
    def sync_write_goals(self, goals: Mapping[int, int]) -> None:
        """Set the goal position [ticks] of many servos at once (one SYNC_WRITE)."""

    @abc.abstractmethod
    def read_present(self, ids: Sequence[int]) -> dict[int, ServoReading]:
        """Present position and load of the given servos (one READ each: AX has no sync read)."""

    @abc.abstractmethod
    def set_torque(self, enabled: bool, ids: Sequence[int] | None = None) -> None:
        """Torque on or off for the given servos (all when None)."""

    def close(self) -> None:  # noqa: B027 - optional
        """Release the bus."""


@dataclass(frozen=True, slots=True)
class Frame:
    """A camera frame: RGB uint8 (H, W, 3) and the time it was taken on the robot's clock."""

    rgb: np.ndarray
    t: float
    index: int


class Camera(abc.ABC):
    """A camera that keeps its latest frame."""

    @abc.abstractmethod
    def latest(self) -> Frame | None:
        """The most recent frame, or None if none has arrived yet."""

    def close(self) -> None:  # noqa: B027 - optional
        """Release the camera."""


@dataclass(frozen=True)
class GroundTruth:
    """What is true at one instant: the simulator knows it (a motion-capture rig could)."""

    t: float
    pose: tuple[float, float, float]  # x [m], y [m], heading [rad]
    roll: float  # rad
    pitch: float  # rad
    feet: np.ndarray  # (6, 3) world positions [m]
    foot_terrain: tuple[str, ...]  # terrain under each foot, legs LF..RR
    on_road: np.ndarray  # (6,) bool
    contact: np.ndarray  # (6,) bool, foot touching the ground
    terrain_class: str  # On, Off, Off_left, Off_right (Eq. 4.1)
    sub_terrain: str  # e.g. "asphalt", "asphalt-grass" (left-right)
    lateral_m: float  # body centre's signed offset from the road centre line (left +)
    heading_error: float  # body heading minus road heading [rad], wrapped


class SimControls(Protocol):
    """What only a simulator can do: the hand that places and pushes the robot, camera faults."""

    def check_place(self, x: float, y: float) -> None:
        """Raise ValueError (naming x, y) when the pose is off the map."""

    def place(self, x: float, y: float, heading_deg: float) -> None:
        """Put the robot at a pose, standing."""

    def push(self, yaw_deg: float) -> None:
        """Turn the robot about its vertical axis by hand."""

    def set_camera_fault(self, kind: str | None) -> None:
        """Inject a camera fault (None clears it); ValueError when the run has no camera."""


class Backend(Protocol):
    """A robot the runtime drives: its servo bus and camera, its health, and what it knows of itself.

    ``kind`` is "sim" or "serial". ``steps_physics``: the live gait loop must call ``advance_to``
    (the simulator runs its physics in the loop's time; the real robot's runs by itself).
    ``sim_controls`` is None on the real robot; ``ground_truth`` and ``pose`` are None there.
    """

    @property
    def kind(self) -> str: ...

    @property
    def bus(self) -> ServoBus: ...

    @property
    def camera(self) -> Camera | None: ...

    @property
    def steps_physics(self) -> bool: ...

    @property
    def sim_controls(self) -> SimControls | None: ...

    def advance_to(self, t: float) -> None:
        """Bring the robot's physics to robot time t (a no-op on the real robot)."""

    def grab_frame(self, t: float) -> Frame | None:
        """The camera's frame for time t: the simulator renders it, the real camera's newest one."""

    def ground_truth(self) -> GroundTruth | None:
        """The true state now, if the backend knows it."""

    def pose(self) -> tuple[float, float, float] | None:
        """x [m], y [m], heading [rad], if the backend knows it."""

    def health(self) -> str:
        """The safe action the bus's faults call for: "ok" | "stand" | "torque_off"."""

    def faults(self) -> tuple[str, ...]:
        """One human-readable line per fault."""

    def close(self) -> None:
        """Release the bus and the camera."""
