"""The real robot as the runtime's backend: the AX-12A bus on a serial port and the USB camera.

``HardwareBackend.open(settings, port, camera)`` opens :class:`~server.robot.dynamixel.AX12Bus`
on ``port`` (a ``/dev/ttyUSB0``, a ``/dev/serial/by-id/...`` name, or the ``/dev/pts/N`` of
``hexroad servo emulate`` / ``hexroad sim bus``) and, when ``camera`` is given, an
:class:`~server.robot.camera.OpenCVCamera` on it (device index, ``/dev/videoN`` or a video file).
It has the shape the runtime consumes (``kind``, ``bus``, ``camera``, ``sim``, ``health()``,
``faults()``, ``close()``); ``sim`` is None: the physics, if any, is on the far side of the port.

Health is the driver's policy (dynamixel.py): ``health()`` is ``AX12Bus.health().action``:

 * ``"ok"``: walk;
 * ``"stand"``: a servo of one leg is faulted: stop the gait on a safe stance, keep torque;
 * ``"torque_off"``: faults on ``bus.torque_off_legs`` legs or more, low input voltage, or the
   port lost: lower the body and turn torque off.

Faults stay latched until :meth:`HardwareBackend.clear_faults` (the operator fixed the cause), so
a flaky servo never lets the robot resume walking by itself. ``faults()`` names every latched
fault, one line each, with the servo, its joint and the error.
"""

from __future__ import annotations

import logging
from typing import Callable

from server.config import Settings
from server.robot.dynamixel import AX12Bus, BusHealth, ServoFault
from server.robot.interfaces import Camera

log = logging.getLogger(__name__)

_JOINT_NAMES = tuple(f"{leg} {part}" for leg in ("LF", "LM", "LR", "RF", "RM", "RR") for part in ("coxa", "femur", "tibia"))


class HardwareBackend:
    """The runtime's backend for the real robot (``kind == "serial"``)."""

    kind = "serial"
    sim = None

    def __init__(self, bus: AX12Bus, camera: Camera | None = None, *, port: str | None = None) -> None:
        self.bus = bus
        self.camera = camera
        self.port = port or bus.port.device
        self._joint_of = {sid: _JOINT_NAMES[j] for j, sid in enumerate(bus.servo_ids) if j < len(_JOINT_NAMES)}
        self._closed = False

    @classmethod
    def open(cls, settings: Settings, port: str | None = None, camera: str | int | None = None, *,
             on_fault: Callable[[BusHealth], None] | None = None, clock: Callable[[], float] | None = None) -> "HardwareBackend":
        """Open the bus on ``port`` (default ``bus.port``) and the camera ``camera`` (None: no camera).

        Raises ServoBusError when the port cannot be opened, ValueError when no port is given.
        Servos that do not answer at start do not stop the opening: they are latched faults, so
        ``health()`` is already "stand" or "torque_off".
        """
        kw = {"on_fault": on_fault}
        if clock is not None:
            kw["clock"] = clock
        bus = AX12Bus.from_settings(settings, port, **kw)
        cam = None
        if camera is not None and camera != "":
            try:
                from server.robot.camera import OpenCVCamera

                cam = OpenCVCamera.from_settings(camera, settings.camera)
            except BaseException:
                bus.close()
                raise
        backend = cls(bus, cam, port=port or settings.bus.port)
        h = bus.health()
        if not h.ok:
            log.warning("servo bus on %s opened with faults: %s", backend.port, "; ".join(backend.faults()))
        return backend

    # -- health ------------------------------------------------------------------------------------
    def health(self) -> str:
        """The safe action the bus's faults call for: "ok" | "stand" | "torque_off"."""
        return self.bus.health().action

    def bus_health(self) -> BusHealth:
        """The driver's whole health record (faults with times and counts, warnings)."""
        return self.bus.health()

    def describe(self, f: ServoFault) -> str:
        if f.servo_id is None:
            return f"bus {self.port}: {f.message}"
        joint = self._joint_of.get(f.servo_id)
        where = f"servo {f.servo_id}" + (f" ({joint})" if joint else "")
        state = "" if f.active else " (recovered; latched until the faults are cleared)"
        return f"{where}: {f.error.replace('_', ' ')}{state}: {f.message}"

    def faults(self) -> tuple[str, ...]:
        """One human-readable line per latched fault, oldest first."""
        return tuple(self.describe(f) for f in self.bus.health().faults)

    def warnings(self) -> tuple[str, ...]:
        """Conditions that are not faults (e.g. a slow FTDI latency timer)."""
        return self.bus.health().warnings

    def clear_faults(self) -> None:
        """Forget the latched faults (after the cause is fixed): silent servos are asked again."""
        self.bus.clear_faults()

    # -- life cycle ----------------------------------------------------------------------------------
    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            if self.camera is not None:
                self.camera.close()
        finally:
            self.bus.close()

    def __enter__(self) -> "HardwareBackend":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = ["HardwareBackend"]
