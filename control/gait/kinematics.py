"""PhantomX Mark II leg kinematics: forward and inverse kinematics of the 3-DOF legs (§2.2.1).

Body frame (§2.2.2): origin at the body centre, x forward, y left, z up. Each leg is mounted at a
coxa pivot (x, y) on the body's mid-plane with a mount yaw ``phi`` (the coxa's outward direction
at coxa angle 0). Joint angles, in radians:

- ``q0`` coxa yaw about the body z axis, positive counter-clockwise (seen from above);
- ``q1`` femur elevation, positive = femur up;
- ``q2`` tibia bend relative to the femur, positive = tibia down.

So, with r the radial distance from the pivot along the rotated coxa direction,
``r = Lc + Lf cos q1 + Lt cos(q1 - q2)`` and ``z = Lf sin q1 + Lt sin(q1 - q2)``.
Geometry (anchors.md §3.1, consensus Mk II): coxa 52 mm, femur 66 mm, tibia 130 mm; pivots
(±122, ±61) mm front and back, (0, ±103) mm middle.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from perception.records import LEGS

COXA_M = 0.052
FEMUR_M = 0.066
TIBIA_M = 0.130

#: Coxa pivots (x, y) [m] and mount yaw [rad], in leg order LF, LM, LR, RF, RM, RR.
MOUNTS = np.array(
    [
        [0.122, 0.061, np.deg2rad(45.0)],
        [0.000, 0.103, np.deg2rad(90.0)],
        [-0.122, 0.061, np.deg2rad(135.0)],
        [0.122, -0.061, np.deg2rad(-45.0)],
        [0.000, -0.103, np.deg2rad(-90.0)],
        [-0.122, -0.061, np.deg2rad(-135.0)],
    ]
)

#: Joint limits [rad] per part (coxa about its mount, femur, tibia), from phantomx_mk2_const.h
#: (coxa ±81°, femur -105..+99°), the tibia limited to what the bracket allows in our convention.
JOINT_LIMITS = np.deg2rad(np.array([[-81.0, 81.0], [-105.0, 99.0], [-25.0, 145.0]]))


class UnreachableError(ValueError):
    """A foot target the leg cannot reach."""


@dataclass(frozen=True)
class LegGeometry:
    """Link lengths [m] and mounts of the six legs."""

    coxa: float = COXA_M
    femur: float = FEMUR_M
    tibia: float = TIBIA_M
    mounts: np.ndarray = field(default_factory=lambda: MOUNTS.copy())

    def leg_fk(self, leg: int, q: np.ndarray) -> np.ndarray:
        """Foot position (x, y, z) [m] in the body frame for joint angles q = (q0, q1, q2)."""
        x0, y0, phi = self.mounts[leg]
        q0, q1, q2 = q
        r = self.coxa + self.femur * np.cos(q1) + self.tibia * np.cos(q1 - q2)
        z = self.femur * np.sin(q1) + self.tibia * np.sin(q1 - q2)
        a = phi + q0
        return np.array([x0 + r * np.cos(a), y0 + r * np.sin(a), z])

    def leg_points(self, leg: int, q: np.ndarray) -> np.ndarray:
        """Pivot, femur joint, tibia joint and foot (4, 3) [m] in the body frame (for drawing)."""
        x0, y0, phi = self.mounts[leg]
        q0, q1, q2 = q
        a = phi + q0
        u = np.array([np.cos(a), np.sin(a)])
        radial = [0.0, self.coxa, self.coxa + self.femur * np.cos(q1), None]
        heights = [0.0, 0.0, self.femur * np.sin(q1), None]
        radial[3] = radial[2] + self.tibia * np.cos(q1 - q2)
        heights[3] = heights[2] + self.tibia * np.sin(q1 - q2)
        return np.array([[x0 + r * u[0], y0 + r * u[1], z] for r, z in zip(radial, heights)])

    def leg_ik(self, leg: int, p: np.ndarray) -> np.ndarray:
        """Joint angles (q0, q1, q2) [rad] that put the foot at p (body frame) [m].

        The knee-up solution (the tibia below the femur, as the PhantomX stands). Raises
        UnreachableError when p is out of reach or outside the joint limits.
        """
        x0, y0, phi = self.mounts[leg]
        dx, dy, z = p[0] - x0, p[1] - y0, p[2]
        q0 = _wrap(np.arctan2(dy, dx) - phi)
        r = np.hypot(dx, dy) - self.coxa
        d2 = r * r + z * z
        d = np.sqrt(d2)
        if d > self.femur + self.tibia - 1e-9 or d < abs(self.tibia - self.femur) + 1e-9:
            raise UnreachableError(f"leg {LEGS[leg]}: foot {np.round(p, 4).tolist()} out of reach ({d:.3f} m)")
        # Law of cosines: the interior knee angle, then the femur elevation.
        cos_knee = (self.femur**2 + self.tibia**2 - d2) / (2 * self.femur * self.tibia)
        q2 = np.pi - np.arccos(np.clip(cos_knee, -1.0, 1.0))
        alpha = np.arctan2(z, r)
        cos_beta = (self.femur**2 + d2 - self.tibia**2) / (2 * self.femur * d)
        q1 = alpha + np.arccos(np.clip(cos_beta, -1.0, 1.0))
        q = np.array([q0, q1, q2])
        if np.any(q < JOINT_LIMITS[:, 0] - 1e-9) or np.any(q > JOINT_LIMITS[:, 1] + 1e-9):
            raise UnreachableError(
                f"leg {LEGS[leg]}: foot {np.round(p, 4).tolist()} needs joints {np.round(np.rad2deg(q), 1).tolist()} "
                "deg, outside the limits"
            )
        return q

    def fk(self, q: np.ndarray) -> np.ndarray:
        """All six feet (6, 3) [m] for the 18 joint angles q (leg-major)."""
        q = np.asarray(q, dtype=float).reshape(6, 3)
        return np.array([self.leg_fk(i, q[i]) for i in range(6)])

    def ik(self, feet: np.ndarray) -> np.ndarray:
        """The 18 joint angles [rad] (leg-major) for six feet (6, 3) [m]."""
        return np.concatenate([self.leg_ik(i, feet[i]) for i in range(6)])

    def neutral_feet(self, radius: float, height: float) -> np.ndarray:
        """Neutral footholds (6, 3): each foot ``radius`` from its pivot along the mount yaw, ``height`` below."""
        out = np.empty((6, 3))
        for i, (x0, y0, phi) in enumerate(self.mounts):
            out[i] = [x0 + radius * np.cos(phi), y0 + radius * np.sin(phi), -height]
        return out


def _wrap(a: float) -> float:
    return float((a + np.pi) % (2 * np.pi) - np.pi)


#: AX-12A: 1024 ticks over 300 degrees.
RAD_PER_TICK = np.deg2rad(300.0) / 1024.0


def angles_to_ticks(q: np.ndarray, center: float = 512, sign: np.ndarray | float = 1.0) -> np.ndarray:
    """Joint angles [rad] to goal positions [ticks, float], 0.29°/tick around ``center``."""
    return center + np.asarray(sign) * np.asarray(q) / RAD_PER_TICK


def ticks_to_angles(ticks: np.ndarray, center: int = 512, sign: np.ndarray | float = 1.0) -> np.ndarray:
    """Positions [ticks] to joint angles [rad]."""
    return (np.asarray(ticks, dtype=float) - center) * RAD_PER_TICK / np.asarray(sign)
