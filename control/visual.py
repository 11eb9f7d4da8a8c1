"""Visual road following: path -> steering (§4.3.3, Alg. 4.4 lines 50-52).

    ω = c_ω · offset,   v = c_v · length

offset is the path centre in the last row with a path, measured from the image middle and
normalised to [-1, 1] (positive = the path is left of the middle, so positive ω turns the robot
left, counter-clockwise); length is the path length as a fraction [0, 1] of the searched rows
(bottom half of the image). With the normalisation c_ω is the turn rate at a path at the image
edge [rad/s] and c_v the speed when the path reaches the middle row [m/s], whatever the image size.
No path gives (0, 0): stop, do not guess.
"""

from __future__ import annotations

import math
from typing import Protocol


class PathLike(Protocol):
    @property
    def offset(self) -> float: ...

    @property
    def mean_offset(self) -> float: ...

    @property
    def length(self) -> float: ...


def steering(path: PathLike, c_omega: float, c_v: float, aim: str = "last") -> tuple[float, float]:
    """(ω [rad/s], v [m/s]) from a path (``perception.vision.path.Path``); never NaN.

    ``aim``: ``"last"`` steers on the offset of the last row with a path (Alg. 4.4 line 50),
    ``"mean"`` on the mean offset over the path's rows (hexroad)."""
    if aim not in ("last", "mean"):
        raise ValueError(f"aim must be 'last' or 'mean', got {aim!r}")
    offset = float(path.offset if aim == "last" else path.mean_offset)
    length = float(path.length)
    if not (math.isfinite(offset) and math.isfinite(length)) or length <= 0:
        return 0.0, 0.0
    return c_omega * offset, c_v * length
