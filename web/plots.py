"""The dashboard's time series (Fig. 5.12b): image quality and the active controller, the steering
(commanded, visual, tactile) and the terrain class, predicted and true, over the last
``service.plot_window_s`` seconds, sampled at 10 Hz and sent at ``service.dashboard_plot_hz``."""

from __future__ import annotations

import collections
from typing import Any

import numpy as np

from control.fusion import ActiveController
from server.runtime.interface import RuntimeInterface
from server.runtime.snapshot import Snapshot

#: Levels of the terrain classes in the time series (as Fig. 5.12b: On in the middle).
TERRAIN_LEVEL = {"On": 0.0, "Off_left": 1.0, "Off_right": -1.0, "Off": 2.0}
_XS = {"x": {"time": False}}  # uplot: the x axis is robot time in seconds, not a date


class TimeSeries:
    """The "Time series" folder's three plots and the history behind them."""

    def __init__(self, gui: Any, runtime: RuntimeInterface) -> None:
        import viser

        s = runtime.settings.service
        self._period = 1.0 / s.dashboard_plot_hz
        self._last_plot = 0.0
        n = int(s.plot_window_s * 10) + 1
        self._hist: collections.deque[tuple[float, ...]] = collections.deque(maxlen=n)
        Series = viser.uplot.Series
        with gui.add_folder("Time series"):
            z = np.zeros(1)
            self._plot_q = gui.add_uplot(
                (z, z, z),
                (
                    Series(label="t [s]"),
                    Series(label="image quality", stroke="#1f77b4", width=2),
                    Series(label="tactile active", stroke="#d62728", width=2, fill="rgba(214,39,40,0.12)"),
                ),
                title="image quality, active controller",
                aspect=2.4,
                scales=_XS,
            )
            self._plot_s = gui.add_uplot(
                (z, z, z, z),
                (
                    Series(label="t [s]"),
                    Series(label="ω cmd", stroke="#111", width=2),
                    Series(label="ω visual", stroke="#1f77b4"),
                    Series(label="θ̇ tactile", stroke="#d62728"),
                ),
                title="steering [rad/s]",
                aspect=2.4,
                scales=_XS,
            )
            self._plot_t = gui.add_uplot(
                (z, z, z),
                (
                    Series(label="t [s]"),
                    Series(label="predicted", stroke="#ff9600", width=2),
                    Series(label="true", stroke="#888", dash=(4, 4)),
                ),
                title="terrain: Off 2 · Off_left 1 · On 0 · Off_right −1",
                aspect=2.4,
                scales=_XS,
            )

    def update(self, snap: Snapshot, now: float) -> None:
        """Record the snapshot (every 0.1 s of robot time) and send the plots when they are due."""
        if not self._hist or snap.t - self._hist[-1][0] >= 0.1:
            self._hist.append(
                (
                    snap.t,
                    snap.image_quality,
                    1.0 if snap.active_controller == ActiveController.TACTILE else 0.0,
                    snap.steering[1],
                    snap.visual_steering[1],
                    snap.tactile_steering,
                    TERRAIN_LEVEL.get(snap.terrain, np.nan),
                    TERRAIN_LEVEL.get(snap.true_terrain, np.nan) if snap.true_terrain else np.nan,
                )
            )
        if now - self._last_plot >= self._period and len(self._hist) > 1:
            self._last_plot = now
            h = np.array(self._hist, dtype=float).T
            self._plot_q.data = (h[0], h[1], h[2])
            self._plot_s.data = (h[0], h[3], h[4], h[5])
            self._plot_t.data = (h[0], h[6], h[7])
