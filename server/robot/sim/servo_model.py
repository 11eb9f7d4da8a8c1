"""The AX-12A as a torque source: its P controller with compliance, driving a DC motor.

The AX-12A's controller (control table addresses 26-29, 48) gives no torque within the
compliance margin of the goal, then a drive that grows linearly with the error over the
compliance slope, starting at the punch, saturating at full drive u = ±1. The motor then
delivers tau = tau_stall (u - omega / omega_0) (a DC motor at fixed supply: stall torque at
rest, no torque at the no-load speed omega_0), clipped to ±tau_stall. So the servo is a stiff
spring near its goal whose error under a load tau is about margin + slope · tau / tau_stall
ticks, and whose speed is limited to the no-load 59 rpm: "present - goal" under load comes
from the physics, as on the real servo.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from control.gait.kinematics import RAD_PER_TICK


@dataclass(frozen=True)
class AX12Params:
    stall_torque_nm: float = 1.5
    no_load_speed_rad_s: float = 59.0 * 2 * np.pi / 60.0
    compliance_margin_ticks: float = 1.0
    compliance_slope_ticks: float = 32.0
    punch_fraction: float = 0.02


def drive(error_rad: np.ndarray, p: AX12Params) -> np.ndarray:
    """Normalised drive u in [-1, 1] for the position errors goal - present [rad]."""
    e = np.asarray(error_rad) / RAD_PER_TICK
    mag = np.abs(e) - p.compliance_margin_ticks
    u = np.where(mag > 0, p.punch_fraction + mag / p.compliance_slope_ticks, 0.0)
    return np.sign(e) * np.minimum(u, 1.0)


def torque(
    goal_rad: np.ndarray, q_rad: np.ndarray, qdot_rad_s: np.ndarray, torque_on: np.ndarray, p: AX12Params
) -> np.ndarray:
    """Motor torque [N·m] of each servo given goal, position and velocity; 0 where torque is off."""
    u = drive(np.asarray(goal_rad) - np.asarray(q_rad), p)
    tau = p.stall_torque_nm * (u - np.asarray(qdot_rad_s) / p.no_load_speed_rad_s)
    tau = np.clip(tau, -p.stall_torque_nm, p.stall_torque_nm)
    return np.where(torque_on, tau, 0.0)
