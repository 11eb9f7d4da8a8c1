"""Progress of a long lockstep run on stderr (`hexroad sim follow`): nothing for a short run; after
``after_s`` of wall time from its first tick a tqdm bar on a terminal, else a line every ``every_s``
(logs, pipes)."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import IO, Any


class Progress:
    """Call with (simulated seconds done, gait cycles) as the run goes; ``close()`` at its end."""

    def __init__(
        self,
        total_s: float,
        *,
        what: str = "sim follow",
        after_s: float = 3.0,
        every_s: float = 10.0,
        out: IO[str] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.total_s = total_s
        self.what = what
        self.after_s = after_s
        self.every_s = every_s
        self.out = out if out is not None else sys.stderr
        self.clock = clock
        self.start: float | None = None  # wall time of the first tick (loading the world is not the run)
        self._last_line: float | None = None
        self._bar: Any = None
        self._done = 0.0

    def line(self, done_s: float, cycles: int) -> str:
        """One progress line: simulated time done of the total, cycles, the real-time factor."""
        wall = self.clock() - (self.start if self.start is not None else self.clock())
        rate = f", {done_s / wall:.1f}x real time" if wall > 0 else ""
        pct = 100.0 * done_s / self.total_s if self.total_s > 0 else 100.0
        return f"{self.what}: {done_s:.0f} of {self.total_s:.0f} s simulated ({pct:.0f}%), {cycles} gait cycles{rate}"

    def __call__(self, done_s: float, cycles: int) -> None:
        now = self.clock()
        if self.start is None:
            self.start = now
        if now - self.start < self.after_s:
            return
        if self.out.isatty():
            if self._bar is None:
                from tqdm import tqdm

                self._bar = tqdm(total=round(self.total_s, 1), desc=self.what, unit="s", file=self.out, leave=False)
            self._bar.update(round(done_s - self._done, 3))
            self._bar.set_postfix(cycles=cycles, refresh=False)
            self._done = done_s
        elif self._last_line is None or now - self._last_line >= self.every_s:
            self._last_line = now
            print(self.line(done_s, cycles), file=self.out, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
