"""The simulated robot in real time: a thread that steps the physics paced to the wall clock.

``SimRobot`` is not thread-safe, and in lockstep (server/runtime/clock.py) the runtime advances it itself.
In live mode the world does not wait for the gait: :class:`RealtimeSim` owns the stepping. Its
thread advances the physics in small chunks (``chunk_s``, a whole number of time steps, ~5 ms)
and sleeps between them so that simulated time follows ``rate`` x wall time. Every other thread
(the runtime's bus, the bus emulator of ``hexroad sim bus``, the camera's state copy) holds
:attr:`RealtimeSim.lock` while it calls any method of the robot; :class:`LockedSimBus` and
:class:`SimServoBackend` do that for the two servo interfaces.

When the physics cannot keep up (a loaded machine), the simulation falls behind: the lag (target
minus simulated time) grows until ``max_lag_s``, then the pacing drops the backlog and starts
over from where the simulation is (the simulated world slows down rather than jumps), counting a
*slip*. :meth:`RealtimeSim.stats` reports the measured real-time factor (simulated seconds per
wall second, over the whole run and over the last second), the lag and the slips.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from perception.records import LEGS
from server.robot.ax12.backend import ServoState
from server.robot.interfaces import ServoBus, ServoReading
from server.robot.servo_map import SERVO_IDS
from server.robot.sim.bus import SimServoBus
from server.robot.sim.simulator import SimRobot

_SPEED_UNIT_RAD_S = 0.111 * 2 * np.pi / 60.0  # AX-12A present speed register unit (0.111 rpm) [rad/s]


@dataclass(frozen=True, slots=True)
class RealtimeStats:
    """How well the simulation keeps to the wall clock."""

    sim_time_s: float  # simulated time now
    wall_s: float  # wall time since start
    real_time_factor: float  # simulated s / wall s since start (target: rate)
    recent_factor: float  # the same over the last ~1 s
    lag_s: float  # how far simulated time is behind its target now (>= 0)
    max_lag_s: float  # the largest lag seen
    slips: int  # times the backlog was dropped because the physics could not keep up
    chunks: int  # advance() calls
    step_ms: float  # mean wall time of one chunk's physics [ms]
    rate: float  # target real-time factor

    def as_dict(self) -> dict:
        return {
            k: (round(v, 4) if isinstance(v, float) else v)
            for k, v in ((f, getattr(self, f)) for f in self.__dataclass_fields__)
        }


class RealtimeSim:
    """Steps ``robot`` in a thread, ``rate`` simulated seconds per wall second.

    ``lock`` (an RLock) is held while the thread advances the physics; every other thread must hold
    it while calling the robot. ``time`` is the simulated time.
    """

    def __init__(
        self,
        robot: SimRobot,
        rate: float = 1.0,
        *,
        chunk_s: float = 0.005,
        max_lag_s: float = 0.25,
        clock: Callable[[], float] = time.monotonic,
    ):
        if not rate > 0:
            raise ValueError(f"rate must be positive, got {rate}")
        self.robot = robot
        self.rate = float(rate)
        ts = float(robot.model.opt.timestep)
        self.chunk_s = max(1, round(chunk_s / ts)) * ts  # whole time steps: advance() rounds otherwise
        self.max_lag_s = max_lag_s
        self.clock = clock
        self.lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None
        self._w0 = self._s0 = 0.0  # wall and sim time at start
        self._wb = self._sb = 0.0  # pacing baseline (moved on a slip)
        self._recent: list[tuple[float, float]] = []  # (wall, sim) samples for the recent factor
        self._lag = self._max_lag = 0.0
        self._slips = self._chunks = 0
        self._physics_s = 0.0

    # -- life cycle ---------------------------------------------------------------------------------
    def start(self) -> RealtimeSim:
        if self._thread is not None:
            raise RuntimeError("RealtimeSim already started")
        with self.lock:
            self._s0 = self._sb = self.robot.time
        self._w0 = self._wb = self.clock()
        self._thread = threading.Thread(target=self._run, name="sim-realtime", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    @property
    def error(self) -> BaseException | None:
        """The exception that stopped the stepping thread, if any."""
        return self._error

    def __enter__(self) -> RealtimeSim:
        return self.start() if self._thread is None else self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        with self.lock:
            return self.robot.time

    # -- the pacing loop ------------------------------------------------------------------------------
    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                now = self.clock()
                with self.lock:
                    sim = self.robot.time
                    target = self._sb + self.rate * (now - self._wb)
                    behind = target - sim
                    if behind >= self.chunk_s * 0.5:
                        t0 = time.perf_counter()
                        self.robot.advance(self.chunk_s)
                        self._physics_s += time.perf_counter() - t0
                        self._chunks += 1
                        sim = self.robot.time
                self._lag = max(0.0, target - sim)
                self._max_lag = max(self._max_lag, self._lag)
                if self._lag > self.max_lag_s:  # cannot keep up: slow the world down, do not jump
                    self._slips += 1
                    self._wb, self._sb = self.clock(), sim
                self._sample(now, sim)
                # sleep until the wall time at which the simulation is due for its next chunk
                due = self._wb + (sim + self.chunk_s * 0.5 - self._sb) / self.rate
                wait = due - self.clock()
                if wait > 0:
                    self._stop.wait(wait)
                else:
                    time.sleep(0)  # behind: still let the bus threads take the lock between chunks
        except BaseException as e:  # reported through .error and stats
            self._error = e
            raise

    def _sample(self, wall: float, sim: float) -> None:
        r = self._recent
        if not r or wall - r[-1][0] >= 0.05:
            r.append((wall, sim))
            while len(r) > 2 and wall - r[0][0] > 1.0:
                r.pop(0)

    def stats(self) -> RealtimeStats:
        now = self.clock()
        sim = self.time
        wall = now - self._w0
        r = list(self._recent)
        recent = (r[-1][1] - r[0][1]) / (r[-1][0] - r[0][0]) if len(r) >= 2 and r[-1][0] > r[0][0] else 0.0
        return RealtimeStats(
            sim_time_s=sim,
            wall_s=wall,
            real_time_factor=(sim - self._s0) / wall if wall > 0 else 0.0,
            recent_factor=recent,
            lag_s=self._lag,
            max_lag_s=self._max_lag,
            slips=self._slips,
            chunks=self._chunks,
            step_ms=1e3 * self._physics_s / self._chunks if self._chunks else 0.0,
            rate=self.rate,
        )


class LockedSimBus(ServoBus):
    """The simulated robot's ServoBus for a robot stepped by a :class:`RealtimeSim`.

    Each call holds the RealtimeSim's lock around the wrapped :class:`SimServoBus`, so the gait's
    thread and the physics thread never touch the robot at once. Readings carry the simulated time
    at which they were sampled. ``vanished`` is the wrapped bus's fault injection set.
    """

    def __init__(self, realtime: RealtimeSim, servo_ids: Sequence[int] = SERVO_IDS) -> None:
        self.realtime = realtime
        self.lock = realtime.lock
        self.inner = SimServoBus(realtime.robot, servo_ids)

    @property
    def robot(self) -> SimRobot:
        return self.inner.robot

    @property
    def vanished(self) -> set[int]:
        return self.inner.vanished

    @property
    def servo_ids(self) -> tuple[int, ...]:
        return self.inner.servo_ids

    def sync_write_goals(self, goals: Mapping[int, int]) -> None:
        with self.lock:
            self.inner.sync_write_goals(goals)

    def read_present(self, ids: Sequence[int]) -> dict[int, ServoReading]:
        with self.lock:
            return self.inner.read_present(ids)

    def set_torque(self, enabled: bool, ids: Sequence[int] | None = None) -> None:
        with self.lock:
            self.inner.set_torque(enabled, ids)


class SimServoBackend:
    """The bus emulator's physics (``server.robot.ax12.backend.ServoBackend``) from the simulated robot.

    Keys are servo IDs as in ``servo_ids`` (default ``SERVO_IDS``, the standard PhantomX numbering),
    each mapped to its joint index; every call holds the RealtimeSim's lock. ``now`` is ignored: the
    RealtimeSim steps the physics. Goal position and torque enable go to the simulated servo;
    present position (with the simulator's quantisation and read noise), speed (from the joint
    velocity) and load (the drive's share of stall torque) come from it. The AX-12A's moving-speed
    register is not modelled (the simulated servo always moves at its torque-speed curve); voltage
    and temperature are constant (``voltage_dv``, ``temperature_c``).
    """

    def __init__(
        self,
        realtime: RealtimeSim,
        servo_ids: Sequence[int] = SERVO_IDS,
        *,
        voltage_dv: int = 111,
        temperature_c: int = 35,
    ) -> None:
        self.realtime = realtime
        self.robot = realtime.robot
        self.lock = realtime.lock
        self.joint = {sid: j for j, sid in enumerate(servo_ids)}
        names = [f"{leg}_{part}" for leg in LEGS for part in ("coxa", "femur", "tibia")]
        self._vadr = np.array([self.robot.model.joint(n).dofadr[0] for n in names])
        self.voltage_dv = voltage_dv
        self.temperature_c = temperature_c
        self.goals = 0  # goal writes received, for inspection

    def set_goal(self, key: int, goal_ticks: int, moving_speed: int, now: float) -> None:
        j = self.joint[key]
        with self.lock:
            self.robot.set_goal_ticks(np.array([j]), np.array([goal_ticks]))
            self.goals += 1

    def set_torque(self, key: int, enabled: bool, now: float) -> None:
        j = self.joint[key]
        with self.lock:
            if bool(self.robot.torque_on[j]) != enabled:  # the sim re-targets on torque on: only on a change
                self.robot.set_torque(enabled, np.array([j]))

    def state(self, key: int, now: float) -> ServoState:
        j = self.joint[key]
        idx = np.array([j])
        with self.lock:
            pos = int(self.robot.present_ticks(idx)[0])
            load = int(self.robot.load_ticks(idx)[0])
            qd = float(self.robot.data.qvel[self._vadr[j]])
        speed = int(round(max(-1023.0, min(1023.0, qd / _SPEED_UNIT_RAD_S))))
        return ServoState(
            position=pos, speed=speed, load=load, voltage_dv=self.voltage_dv, temperature_c=self.temperature_c
        )

    def torque_enabled(self, key: int) -> bool:
        with self.lock:
            return bool(self.robot.torque_on[self.joint[key]])


def sim_bus_emulator(realtime: RealtimeSim, *, baud: int = 1_000_000, servo_ids: Sequence[int] = SERVO_IDS, **kw):
    """A :class:`~server.robot.ax12.emulator.BusEmulator` (not started) serving the simulated servos.

    The simulated robot stands with its servos holding (torque on, goal = present); the emulated
    control tables are set to match (Torque Enable = 1), as on a robot that was powered and stood up.
    """
    from server.robot.ax12 import protocol as ax
    from server.robot.ax12.emulator import BusEmulator

    backend = SimServoBackend(realtime, servo_ids)
    emu = BusEmulator(ids=servo_ids, baud=baud, backend=backend, **kw)
    for s in emu.servos:
        s.table[ax.TORQUE_ENABLE] = int(backend.torque_enabled(s.key))
    return emu


__all__ = ["LockedSimBus", "RealtimeSim", "RealtimeStats", "SimServoBackend", "sim_bus_emulator"]
