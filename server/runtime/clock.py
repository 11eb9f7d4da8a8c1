"""Clocks for the runtime's loops: live (real time) or lockstep with the simulator.

Every loop is an asyncio task that does its work and then ``await clock.sleep_until(deadline)``.

- ``LiveClock``: robot time is the monotonic wall clock since start; sleeping is asyncio.sleep.
  *Elastic* (the simulator, live): when the gait loop falls behind, robot time is held back to the
  tick's deadline (``hold``): the simulated world slows down instead of the gait skipping ticks, so
  every gait tick still sees the physics one tick later, as in lockstep. The real world cannot wait:
  on the robot the clock is not elastic and a late loop skips the ticks it missed.
- ``LockstepClock``: virtual time, a discrete-event scheduler. Time advances only when *every*
  registered loop is asleep; then the earliest deadline wins, the simulator is stepped up to it
  (``advance(t)``), and that loop wakes. Ties wake in registration order. So the loops run as
  fast as the CPU allows, interleaved exactly as they would be in real time, and a run is
  deterministic for a given seed — whatever the machine's speed.
"""

from __future__ import annotations

import abc
import asyncio
import heapq
import itertools
import time
from collections.abc import Callable

#: Lateness (in ticks) beyond which an elastic clock holds robot time back (below it the next
#: deadline catches up: a sleep's jitter does not slow the simulated world).
ELASTIC_SLACK = 0.5


class Clock(abc.ABC):
    lockstep: bool = False
    elastic: bool = False  # robot time may be held back (``hold``) when the gait falls behind

    @abc.abstractmethod
    def now(self) -> float:
        """Robot time [s]."""

    @abc.abstractmethod
    async def sleep_until(self, t: float) -> None:
        """Return once robot time has reached t."""

    def hold(self, t: float) -> float:
        """Hold robot time back to ``t`` (elastic clocks only); the seconds held."""
        return 0.0

    def start_tick(self, deadline: float, period: float) -> tuple[float, float]:
        """(robot time of the tick due at ``deadline``, how late it starts [s]). Elastic (the simulator,
        live): more than ``ELASTIC_SLACK`` periods late, robot time is held back to the deadline, and
        the tick is on the grid the physics was stepped to, as in lockstep; otherwise it is now."""
        if self.lockstep:
            return self.now(), 0.0
        late = self.now() - deadline
        if self.elastic and late > period * ELASTIC_SLACK:
            self.hold(deadline)
        return (deadline if self.elastic else self.now()), late

    def register(self) -> None:  # noqa: B027 - a no-op unless the clock waits for its loops
        """A loop joins (lockstep: time waits for it)."""

    def unregister(self) -> None:  # noqa: B027 - as register
        """A loop leaves."""


class LiveClock(Clock):
    """Real time: robot time = monotonic seconds since the clock was made (plus ``offset``).

    ``elastic=True`` (a simulated robot only): ``hold(t)`` sets robot time back to ``t``."""

    def __init__(self, offset: float = 0.0, *, elastic: bool = False) -> None:
        self._t0 = time.monotonic() - offset
        self.elastic = elastic
        self.held_s = 0.0  # robot time given up by hold() since the start
        self.holds = 0

    def now(self) -> float:
        return time.monotonic() - self._t0

    def hold(self, t: float) -> float:
        """Robot time back to ``t`` if it is past it (elastic clocks only); returns the seconds held."""
        behind = self.now() - t
        if not self.elastic or behind <= 0:
            return 0.0
        self._t0 += behind
        self.held_s += behind
        self.holds += 1
        return behind

    async def sleep_until(self, t: float) -> None:
        delay = t - self.now()
        await asyncio.sleep(delay if delay > 0 else 0)
        while self.now() < t - 1e-4:  # a hold() meanwhile moved robot time back
            await asyncio.sleep(t - self.now())


class LockstepClock(Clock):
    """Virtual time driven by the loops themselves; ``advance(t)`` steps the simulator to time t."""

    lockstep = True

    def __init__(self, advance: Callable[[float], None], start: float = 0.0) -> None:
        self._advance = advance
        self._t = start
        self._participants = 0
        self._waiters: list[tuple[float, int, asyncio.Future]] = []
        self._seq = itertools.count()

    def now(self) -> float:
        return self._t

    def register(self) -> None:
        self._participants += 1

    def unregister(self) -> None:
        self._participants -= 1
        self._wake()

    async def sleep_until(self, t: float) -> None:
        fut = asyncio.get_running_loop().create_future()
        heapq.heappush(self._waiters, (max(t, self._t), next(self._seq), fut))
        self._wake()
        await fut

    def _wake(self) -> None:
        live = [w for w in self._waiters if not w[2].done()]
        if len(live) != len(self._waiters):
            self._waiters = live
            heapq.heapify(self._waiters)
        if not self._waiters or len(self._waiters) < self._participants:
            return
        t, _, fut = heapq.heappop(self._waiters)
        if t > self._t:
            self._advance(t)
            self._t = t
        fut.set_result(None)
