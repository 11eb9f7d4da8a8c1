"""The validated command queue: commands come from any thread, the gait tick applies them.

A command is validated where it is submitted (ValueError naming the field, nothing changed) and
queued as a closure; the gait loop applies every queued closure at the start of its next tick, so
the loops never see a state change in the middle of a tick.
"""

from __future__ import annotations

import collections
import math
import threading
from collections.abc import Callable


class CommandQueue:
    """Closures queued by any thread, applied in order by the gait loop."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self._pending: collections.deque[Callable[[], None]] = collections.deque()

    def submit(self, fn: Callable[[], None]) -> None:
        with self.lock:
            self._pending.append(fn)

    def __len__(self) -> int:
        """Commands waiting for the next gait tick."""
        with self.lock:
            return len(self._pending)

    def apply_all(self) -> None:
        """Run every queued command (on the gait loop's thread)."""
        with self.lock:
            cmds = list(self._pending)
            self._pending.clear()
        for fn in cmds:
            fn()


def finite(name: str, v: object) -> float:
    """``v`` as a float; ValueError naming ``name`` unless it is a finite number."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValueError(f"{name}: must be a finite number, got {v!r}")
    return float(v)
