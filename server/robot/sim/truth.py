"""Ground truth of a gait cycle, summarised over its ticks (majority class, Eq. 4.1)."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from perception.records import GaitCycle
from server.robot.interfaces import GroundTruth


def summarise_truth(ticks: Sequence[GroundTruth]) -> tuple[str, str, bool]:
    """A cycle's ground truth from its ticks: majority class (Eq. 4.1), majority sub-terrain, and
    whether every foot was on the road at every tick."""
    cls = Counter(g.terrain_class for g in ticks).most_common(1)[0][0]
    sub = Counter(g.sub_terrain for g in ticks).most_common(1)[0][0]
    return cls, sub, all(bool(g.on_road.all()) for g in ticks)


@dataclass(frozen=True)
class CycleTruth:
    """Ground truth of one gait cycle, summarised over its ticks."""

    index: int
    t_start: float
    t_end: float
    terrain_class: str  # majority over the ticks (Eq. 4.1)
    sub_terrain: str  # majority label, e.g. "asphalt-grass"
    all_on_road: bool  # every foot on the road at every tick of the cycle
    pose: tuple[float, float, float]  # at the end
    lateral_m: float
    heading_error_deg: float

    @classmethod
    def of(cls, cycle: GaitCycle, ticks: Sequence[GroundTruth]) -> CycleTruth:
        """The truth of ``cycle`` from the ground truth at each of its ticks (at least one)."""
        terrain_class, sub, all_on = summarise_truth(ticks)
        last = ticks[-1]
        return cls(
            index=cycle.index,
            t_start=cycle.t_start,
            t_end=cycle.t_end,
            terrain_class=terrain_class,
            sub_terrain=sub,
            all_on_road=all_on,
            pose=last.pose,
            lateral_m=last.lateral_m,
            heading_error_deg=float(np.rad2deg(last.heading_error)),
        )

    def as_dict(self) -> dict:
        return {
            "index": self.index,
            "t_start": round(self.t_start, 3),
            "t_end": round(self.t_end, 3),
            "true_class": self.terrain_class,
            "sub_terrain": self.sub_terrain,
            "all_on_road": self.all_on_road,
            "x": round(self.pose[0], 4),
            "y": round(self.pose[1], 4),
            "heading_deg": round(float(np.rad2deg(self.pose[2])), 2),
            "lateral_m": round(self.lateral_m, 4),
            "heading_error_deg": round(self.heading_error_deg, 2),
        }
