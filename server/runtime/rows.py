"""One gait cycle as the experiments report it (``hexroad sim follow`` ``cycles``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class CycleRow:
    """One gait cycle: predicted and true terrain, image quality, who steered, and where the robot was."""

    index: int
    t: float
    predicted: str
    true_class: str | None
    true_sub_terrain: str | None
    all_on_road: bool | None
    image_quality: float
    active_controller: str
    steering_v: float
    steering_omega: float
    classified: bool
    x: float | None
    y: float | None
    heading_deg: float | None
    lateral_m: float | None
    heading_error_deg: float | None

    def as_dict(self) -> dict[str, Any]:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in d.items()}
