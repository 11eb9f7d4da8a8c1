"""The physics behind the emulated AX-12A control tables (``server.robot.ax12.emulated_servo``).

:class:`ServoBackend` is what an emulated servo asks for its present state and tells about goal and
torque writes; :class:`ServoState` is its answer. The default, :class:`FirstOrderBackend`, moves
each servo to its goal with a first-order lag capped at the AX-12A no-load speed; the simulator
(``server.robot.sim.realtime.SimServoBackend``) implements the same protocol to serve the
simulated robot's servos.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

#: The PhantomX Mark II servo IDs (coxa/femur/tibia): LF 1/3/5, RF 2/4/6, LR 7/9/11, RR 8/10/12,
#: LM 13/15/17, RM 14/16/18.
PHANTOMX_IDS: tuple[int, ...] = tuple(range(1, 19))

_NO_LOAD_TICKS_S = 59.0 / 60.0 * 360.0 / (300.0 / 1024.0)  # 59 rpm -> ~1208 ticks/s
_SPEED_UNIT_RPM = 0.111  # moving / present speed register unit [rpm]


@dataclass(slots=True)
class ServoState:
    """What a backend reports for one servo; the emulator puts it into the control table."""

    position: int  # present position [ticks] 0..1023
    speed: int = 0  # present speed, signed, register units (0.111 rpm), positive = CCW
    load: int = 0  # present load, signed -1023..1023, positive = CCW
    voltage_dv: int = 111  # present voltage [0.1 V]
    temperature_c: int = 35  # present temperature [deg C]
    overloaded: bool = False  # the servo's own overload detection tripped


@runtime_checkable
class ServoBackend(Protocol):
    """The physics behind the emulated control tables.

    ``key`` identifies a physical servo: the ID it had when the emulator was created. It stays
    the same when the bus re-IDs the servo (``hexroad servo set-id``), so a backend can map keys to
    joints once. The emulator calls these from its own thread, one call at a time, whenever a
    packet needs them (a READ calls ``state`` just before answering); ``now`` is
    ``time.monotonic()`` seconds, which a backend that steps itself (the simulator) may ignore.
    """

    def set_goal(self, key: int, goal_ticks: int, moving_speed: int, now: float) -> None:
        """New goal position [ticks 0..1023] and moving speed [register units, 0 = maximum]."""

    def set_torque(self, key: int, enabled: bool, now: float) -> None:
        """Torque enable (addr 24) changed; with torque off the joint is free."""

    def state(self, key: int, now: float) -> ServoState:
        """Present position, speed, load, voltage and temperature of the servo."""


class FirstOrderBackend:
    """Default physics: each joint follows its goal with a first-order lag.

    dp/dt = (goal - p) / tau, capped at the moving speed (AX-12A no-load 59 rpm when 0); load is
    proportional to the position error plus an injectable external load; torque off freezes the
    joint where it is (``move_by_hand`` moves it, as a person would during calibration).
    """

    def __init__(
        self,
        keys: Iterable[int] = PHANTOMX_IDS,
        *,
        tau_s: float = 0.03,
        start_ticks: int = 512,
        load_per_tick: float = 8.0,
        voltage_dv: int = 111,
        temperature_c: int = 35,
    ):
        self.tau_s = tau_s
        self.load_per_tick = load_per_tick
        self._pos = {k: float(start_ticks) for k in keys}
        self._goal = dict(self._pos)
        self._vmax = dict.fromkeys(self._pos, _NO_LOAD_TICKS_S)
        self._torque = dict.fromkeys(self._pos, False)
        self._t = dict.fromkeys(self._pos)
        self._speed = dict.fromkeys(self._pos, 0.0)
        self.external_load = dict.fromkeys(self._pos, 0)
        self.voltage_dv = dict.fromkeys(self._pos, voltage_dv)
        self.temperature_c = dict.fromkeys(self._pos, temperature_c)
        self.overloaded = dict.fromkeys(self._pos, False)
        self._lock = threading.Lock()

    def _advance(self, key: int, now: float) -> None:
        t0 = self._t[key]
        self._t[key] = now
        if t0 is None or not self._torque[key]:
            self._speed[key] = 0.0
            return
        dt = max(0.0, now - t0)
        n = min(200, max(1, math.ceil(dt / 0.005)))  # sub-steps: the speed cap binds within a step
        h = dt / n
        decay = 1.0 - math.exp(-h / self.tau_s)
        cap = self._vmax[key] * h
        step = 0.0
        for _ in range(n):
            step = max(-cap, min(cap, (self._goal[key] - self._pos[key]) * decay))
            self._pos[key] += step
        self._speed[key] = step / h if h > 0 else 0.0

    def set_goal(self, key: int, goal_ticks: int, moving_speed: int, now: float) -> None:
        with self._lock:
            self._advance(key, now)
            self._goal[key] = float(goal_ticks)
            rpm = moving_speed * _SPEED_UNIT_RPM if moving_speed else 59.0
            self._vmax[key] = min(rpm, 59.0) / 60.0 * 360.0 / (300.0 / 1024.0)

    def set_torque(self, key: int, enabled: bool, now: float) -> None:
        with self._lock:
            self._advance(key, now)
            self._torque[key] = enabled

    def state(self, key: int, now: float) -> ServoState:
        with self._lock:
            self._advance(key, now)
            p = self._pos[key]
            err = p - self._goal[key] if self._torque[key] else 0.0
            load = int(max(-1023, min(1023, -err * self.load_per_tick + self.external_load[key])))
            speed = int(round(self._speed[key] * (300.0 / 1024.0) / 360.0 * 60.0 / _SPEED_UNIT_RPM))
            return ServoState(
                position=int(round(max(0.0, min(1023.0, p)))),
                speed=max(-1023, min(1023, speed)),
                load=load,
                voltage_dv=self.voltage_dv[key],
                temperature_c=self.temperature_c[key],
                overloaded=self.overloaded[key],
            )

    def move_by_hand(self, key: int, ticks: float) -> None:
        """Put a joint at ``ticks`` (with torque off this is where it stays)."""
        with self._lock:
            self._pos[key] = float(ticks)
            if not self._torque[key]:
                self._goal[key] = float(ticks)

    def goal(self, key: int) -> float:
        with self._lock:
            return self._goal[key]
