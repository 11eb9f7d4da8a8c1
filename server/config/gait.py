"""The gait's parameters (control.gait.tripod.GaitParams) from the settings."""

from __future__ import annotations

from control.gait.tripod import GaitParams
from server.config.settings import Settings


def gait_params(s: Settings) -> GaitParams:
    """The gait's parameters from the settings."""
    g = s.gait
    return GaitParams(
        body_height_m=g.body_height_m,
        stance_radius_m=g.stance_radius_m,
        lift_height_m=g.lift_height_m,
        max_step_m=g.max_step_m,
        max_turn_deg=g.max_turn_deg,
        levelling_s=g.levelling_s,
        lift_s=g.lift_s,
        forward_s=g.forward_s,
        down_speed_m_s=g.down_speed_m_s,
        max_down_m=g.max_down_m,
        e_threshold_scale=g.e_threshold_scale,
        e_threshold_ticks=g.e_threshold_ticks,
        tick_hz=g.tick_hz,
        stand_s=g.stand_s,
    )
