"""What the road looks like, remembered (hexroad, beyond Alg. 4.3): a self-supervised road band.

The adaptive threshold of ``perception.vision.pipeline`` takes the road's band (mean μ and half
width k σ of each invariant) from the bottom-centre region of every frame: the colour method's
assumption that the robot stands in front of road (§4.3.1). Under fusion that assumption fails
exactly when it matters: vision is handed back after touch has brought the robot in from the verge,
often astride the border or heading toward it, and a region of grass in front of the robot makes
the grass "road" (measured: the mask became the verge and vision led the robot off again).

The memory keeps the statistics of the regions that looked like road, exponentially weighted with
``rate`` per frame: the mean m of their means and the mean s² of their variances, and the mean of
their squared means, so that the remembered variance

    v = s² + (mean of μ² - m²)                                                  (law of total variance)

is the spread of the road over the frames as well as within each: asphalt in the sun and in a tree's
shade (whose invariant I is not quite the same in the simulator) both belong to it. A region is
taken for road when, on every feature,

    |μ - m| <= gate · k √v   and   σ <= widen · s

(k the band's factor, 1/√p_out): its mean lies inside ``gate`` of the remembered band and it is not
much more varied than the road was (a region half road, half verge has a mean between the two and
a wide spread). Then the frame uses its own band and the memory learns it. Otherwise the frame is
thresholded with the remembered band, m ± k √v: the road is what the road looked like, not what is
in front of the robot now. The first region initialises the memory (the robot starts on the road:
the seed's assumption, once). A lens-covered or dark frame has a region unlike the memory and
leaves it untouched.

Pure: no image here, only the region's statistics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MemoryParams:
    rate: float = 0.01  # weight of a road-like region in the memory, per frame [-]
    gate: float = 0.5  # the region's mean within this fraction of the remembered band's half width [-]
    widen: float = 2.0  # the region's standard deviation at most this many remembered ones [-]


class RoadMemory:
    """The remembered road; :meth:`band` gives the band to threshold a frame with."""

    def __init__(self, params: MemoryParams | None = None) -> None:
        self.params = params or MemoryParams()
        self.reset()

    def reset(self) -> None:
        self.m: np.ndarray | None = None  # mean of the regions' means
        self.m2: np.ndarray | None = None  # mean of the regions' squared means
        self.s2: np.ndarray | None = None  # mean of the regions' variances
        self.rejected = 0  # frames thresholded with the memory since the last road-like region

    def variance(self) -> np.ndarray:
        """v of the module docstring (never below the within-region part)."""
        assert self.m is not None and self.m2 is not None and self.s2 is not None
        return self.s2 + np.maximum(self.m2 - self.m**2, 0.0)

    def looks_like_road(self, mu: np.ndarray, sd: np.ndarray, k: float) -> bool:
        """Whether a region of mean ``mu`` and standard deviation ``sd`` is the remembered road."""
        if self.m is None or self.s2 is None:
            return True
        p = self.params
        half = k * np.sqrt(self.variance())
        return bool(np.all(np.abs(mu - self.m) <= p.gate * half) and np.all(sd <= p.widen * np.sqrt(self.s2) + 1e-9))

    def band(self, mu: np.ndarray, sd: np.ndarray, k: float) -> tuple[np.ndarray, np.ndarray]:
        """(centre, half width) of the band to threshold this frame with, given its region's mean and
        standard deviation per feature and the band's factor k; learns a road-like region."""
        mu, sd = np.asarray(mu, float), np.asarray(sd, float)
        if self.m is None or self.m2 is None or self.s2 is None:
            self.m, self.m2, self.s2 = mu.copy(), mu**2, sd**2
            return mu, k * sd
        if not self.looks_like_road(mu, sd, k):
            self.rejected += 1
            return self.m.copy(), k * np.sqrt(self.variance())
        self.rejected = 0
        r = self.params.rate
        self.m = self.m + r * (mu - self.m)
        self.m2 = self.m2 + r * (mu**2 - self.m2)
        self.s2 = self.s2 + r * (sd**2 - self.s2)
        return mu, k * sd
