"""The interfaces the gait and the vision loop drive: a servo bus and a camera.

Both backends implement them, the MuJoCo simulator (``server.robot.sim``) and the real robot
(``server.robot.ax12.bus``, ``server.robot.camera``), so that the loops never know which one
they drive. Everything on the bus is in servo ticks (AX-12A: 0..1023 over 300 deg, 512 = centre).
"""

from __future__ import annotations

import abc
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class ServoReading:
    """One read of one servo: present position and load, as the AX-12A reports them."""

    servo_id: int
    position: int  # ticks, 0..1023
    load: int  # signed, -1023..1023 (AX-12A: 10 bits + direction bit), positive = CCW
    t: float  # seconds, on the robot's clock, when the value was sampled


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
