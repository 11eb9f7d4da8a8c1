"""Loop meters: the measured rate and lateness of the runtime's loops (LoopStats in the snapshot)."""

from __future__ import annotations

import collections
import math
import time

import numpy as np

from server.runtime.clock import Clock
from server.runtime.snapshot import LoopStats

#: Ticks between recomputations of a loop's figures.
STATS_EVERY = 10


class LoopMeter:
    """Tick times and lateness of one loop over its last ticks."""

    def __init__(self, name: str, target_hz: float) -> None:
        self.name, self.target_hz = name, target_hz
        self.times: collections.deque[float] = collections.deque(maxlen=512)
        self.walls: collections.deque[float] = collections.deque(maxlen=512)  # monotonic wall time of each tick
        self.late: collections.deque[float] = collections.deque(maxlen=2048)
        self.overruns = 0
        self.ticks = 0
        self._cached: LoopStats | None = None
        self._cached_at = 0

    def tick(self, t: float, lateness_s: float) -> None:
        self.ticks += 1
        self.times.append(t)
        self.walls.append(time.monotonic())
        self.late.append(max(0.0, lateness_s) * 1000.0)
        if lateness_s > 1.0 / self.target_hz:
            self.overruns += 1

    def stats(self) -> LoopStats:
        """The loop's figures, recomputed at most every ``STATS_EVERY`` ticks (the snapshot asks
        every gait tick; a percentile over 2048 samples per tick is work the gait need not do)."""
        if self._cached is None or self.ticks - self._cached_at >= STATS_EVERY:
            self._cached, self._cached_at = self._compute(), self.ticks
        return self._cached

    def _compute(self) -> LoopStats:
        ts = [x for x in self.times if x >= (self.times[-1] - 1.0)] if self.times else []
        rate = (len(ts) - 1) / (ts[-1] - ts[0]) if len(ts) > 2 and ts[-1] > ts[0] else 0.0
        late = np.asarray(self.late) if self.late else np.zeros(1)
        recent = [i for i, w in enumerate(self.walls) if w >= self.walls[-1] - 1.0] if self.walls else []
        wall = self.walls[-1] - self.walls[recent[0]] if len(recent) > 2 else 0.0
        rtf = (self.times[-1] - self.times[recent[0]]) / wall if wall > 0 else 1.0
        return LoopStats(
            self.name,
            self.target_hz,
            float(rate),
            float(np.percentile(late, 99)),
            float(late.max()),
            self.overruns,
            self.ticks,
            float(rtf),
        )


def next_tick(k: int, period: float, clock: Clock) -> int:
    """The next tick index; live, a loop that fell behind skips the ticks it missed (counted as
    overruns by its meter) instead of running late forever."""
    k += 1
    if not clock.lockstep:
        k = max(k, math.floor(clock.now() / period) + 1)
    return k
