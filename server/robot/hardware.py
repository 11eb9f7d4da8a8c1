"""The real robot as the runtime's backend: the AX-12A bus on a serial port and the USB camera.

``HardwareBackend.open(settings, port, camera)`` opens :class:`~server.robot.ax12.bus.AX12Bus`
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

``bus`` is the AX12Bus behind a :class:`GuardedBus`, which adds two safety rules the gait does not
know about:

 * **torque stays off**: on an AX-12A, writing a goal position turns torque back on. After
   ``set_torque(False)`` for every servo, goal writes are dropped until ``set_torque(True)`` or
   ``clear_faults()``, so a control loop that keeps sending its (frozen) goals every tick does not
   undo a torque-off;
 * **every servo is watched**: the gait reads only the servos it needs (front legs and femurs),
   so a middle-leg tibia could vanish unnoticed. Each ``read_present`` also reads one servo that
   was not asked for, round robin, so every servo is heard from every few ticks.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from server.config.settings import Settings
from server.robot.ax12.bus import AX12Bus, BusHealth, ServoFault
from server.robot.interfaces import Camera, Frame, ServoBus, ServoReading

log = logging.getLogger(__name__)

_JOINT_NAMES = tuple(
    f"{leg} {part}" for leg in ("LF", "LM", "LR", "RF", "RM", "RR") for part in ("coxa", "femur", "tibia")
)


class GuardedBus(ServoBus):
    """An AX12Bus with the torque-off latch and the round-robin liveness read (module docstring).

    Everything else (``port``, ``settings``, ``health()``, ...) is the wrapped bus's.
    """

    def __init__(self, bus: AX12Bus, *, sweep: bool = True) -> None:
        self.ax12 = bus
        self.sweep = sweep
        self.torque_latched = False  # torque turned off for all: goal writes are dropped
        self.dropped_goal_writes = 0
        self._next = 0
        self._lock = threading.Lock()

    def __getattr__(self, name: str) -> Any:  # port, settings, health, clear_faults, missing_at_start, ...
        return getattr(self.ax12, name)

    @property
    def servo_ids(self) -> tuple[int, ...]:
        return self.ax12.servo_ids

    def sync_write_goals(self, goals: Mapping[int, int]) -> None:
        if self.torque_latched:
            self.dropped_goal_writes += 1
            return
        self.ax12.sync_write_goals(goals)

    def set_torque(self, enabled: bool, ids: Sequence[int] | None = None) -> None:
        self.ax12.set_torque(enabled, ids)
        if ids is None or set(ids) >= set(self.servo_ids):
            self.torque_latched = not enabled
        elif enabled:
            self.torque_latched = False

    def read_present(self, ids: Sequence[int]) -> dict[int, ServoReading]:
        ids = list(ids)
        extra: list[int] = []
        if self.sweep:
            asked = set(ids)
            others = [i for i in self.servo_ids if i not in asked]
            if others:
                with self._lock:
                    extra = [others[self._next % len(others)]]
                    self._next += 1
        out = self.ax12.read_present(ids + extra)
        for i in extra:
            out.pop(i, None)
        return out

    def clear_faults(self) -> None:
        self.ax12.clear_faults()
        self.torque_latched = False

    def close(self) -> None:
        self.ax12.close()


class HardwareBackend:
    """The runtime's backend for the real robot (``kind == "serial"``)."""

    kind = "serial"
    sim_controls = None
    steps_physics = False  # the real robot's physics runs by itself

    def __init__(
        self, bus: AX12Bus, camera: Camera | None = None, *, port: str | None = None, sweep: bool = True
    ) -> None:
        self.ax12 = bus
        self.bus = GuardedBus(bus, sweep=sweep)
        self.camera = camera
        self.port = port or bus.port.device
        self._joint_of = {sid: _JOINT_NAMES[j] for j, sid in enumerate(bus.servo_ids) if j < len(_JOINT_NAMES)}
        self._closed = False

    @classmethod
    def open(
        cls,
        settings: Settings,
        port: str | None = None,
        camera: str | int | None = None,
        *,
        on_fault: Callable[[BusHealth], None] | None = None,
        clock: Callable[[], float] | None = None,
    ) -> HardwareBackend:
        """Open the bus on ``port`` (default ``bus.port``) and the camera ``camera`` (None: no camera).

        Raises ServoBusError when the port cannot be opened, ValueError when no port is given.
        Servos that do not answer at start do not stop the opening: they are latched faults, so
        ``health()`` is already "stand" or "torque_off".
        """
        kw: dict[str, Any] = {"on_fault": on_fault}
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

    # -- the Backend protocol (server/robot/interfaces.py) -----------------------------------------
    def advance_to(self, t: float) -> None:
        """Nothing to do: real time advances by itself."""

    def grab_frame(self, t: float) -> Frame | None:
        """The camera's newest frame (None without a camera or before the first)."""
        return None if self.camera is None else self.camera.latest()

    def ground_truth(self) -> None:
        return None

    def pose(self) -> None:
        return None

    # -- health ------------------------------------------------------------------------------------
    def health(self) -> str:
        """The safe action the bus's faults call for: "ok" | "stand" | "torque_off"."""
        return self.ax12.health().action

    def bus_health(self) -> BusHealth:
        """The driver's whole health record (faults with times and counts, warnings)."""
        return self.ax12.health()

    def describe(self, f: ServoFault) -> str:
        if f.servo_id is None:
            return f"bus {self.port}: {f.message}"
        joint = self._joint_of.get(f.servo_id)
        where = f"servo {f.servo_id}" + (f" ({joint})" if joint else "")
        state = "" if f.active else " (recovered; latched until the faults are cleared)"
        return f"{where}: {f.error.replace('_', ' ')}{state}: {f.message}"

    def faults(self) -> tuple[str, ...]:
        """One human-readable line per latched fault, oldest first."""
        return tuple(self.describe(f) for f in self.ax12.health().faults)

    def warnings(self) -> tuple[str, ...]:
        """Conditions that are not faults (e.g. a slow FTDI latency timer)."""
        return self.ax12.health().warnings

    def clear_faults(self) -> None:
        """Forget the latched faults (after the cause is fixed): silent servos are asked again."""
        self.bus.clear_faults()  # also releases the torque-off latch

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

    def __enter__(self) -> HardwareBackend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = ["GuardedBus", "HardwareBackend"]
