"""Ground truth of a gait cycle, summarised over its ticks (Eq. 4.1)."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

from server.robot.interfaces import GroundTruth


def summarise_truth(ticks: Sequence[GroundTruth]) -> tuple[str, str, bool]:
    """A cycle's ground truth from its ticks: majority class (Eq. 4.1), majority sub-terrain, and
    whether every foot was on the road at every tick."""
    cls = Counter(g.terrain_class for g in ticks).most_common(1)[0][0]
    sub = Counter(g.sub_terrain for g in ticks).most_common(1)[0][0]
    return cls, sub, all(bool(g.on_road.all()) for g in ticks)
