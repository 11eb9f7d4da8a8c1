"""One gait cycle as the experiments report it (``hexroad sim follow`` ``cycles``), and the events
the runtime's hooks see (server/runtime/supervisor.py ``add_tick_hook``, ``add_cycle_hook``)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from control.gait.tripod import GaitOutput
from perception.records import GaitCycle
from server.robot.interfaces import GroundTruth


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

    @classmethod
    def of(
        cls,
        index: int,
        t: float,
        predicted: str,
        truth: tuple[str, str, bool] | None,
        quality: float,
        active_controller: str,
        steer: tuple[float, float],
        *,
        classified: bool,
        pose: tuple[float, float, float] | None,
        gt: GroundTruth | None,
    ) -> CycleRow:
        """The row of a finished cycle: ``truth`` is its summary (Eq. 4.1), ``pose`` and ``gt`` at its end."""
        return cls(
            index=index,
            t=t,
            predicted=predicted,
            true_class=truth[0] if truth else None,
            true_sub_terrain=truth[1] if truth else None,
            all_on_road=truth[2] if truth else None,
            image_quality=float(quality),
            active_controller=active_controller,
            steering_v=steer[0],
            steering_omega=steer[1],
            classified=classified,
            x=None if pose is None else pose[0],
            y=None if pose is None else pose[1],
            heading_deg=None if pose is None else math.degrees(pose[2]),
            lateral_m=None if gt is None else gt.lateral_m,
            heading_error_deg=None if gt is None else math.degrees(gt.heading_error),
        )

    def as_dict(self) -> dict[str, Any]:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in d.items()}


@dataclass(frozen=True)
class TickEvent:
    """One gait tick, for the tick hooks: robot time, what the gait produced, the ground truth (None on
    the real robot)."""

    t: float
    out: GaitOutput
    truth: GroundTruth | None


@dataclass(frozen=True)
class CycleEvent:
    """One finished gait cycle, for the cycle hooks; they run before the next cycle is commanded."""

    cycle: GaitCycle
    row: CycleRow
    truth: tuple[GroundTruth, ...]  # at each tick of the cycle (sim), () on the real robot
    classifiable: bool  # goes to the classifier: not a turning step (§4.2.3) nor the first after a standstill
