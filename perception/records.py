"""What the gait emits: one record per servo sample and one per finished gait cycle (§2.2.3).

Leg order, everywhere in hexroad: LF, LM, LR, RF, RM, RR (index 0..5). Joint index
= 3 * leg + (0 coxa, 1 femur, 2 tibia), so 18 joints. The tripod triples are
A = (LF, RM, LR) and B = (RF, LM, RR); a gait cycle is the 8 phases below, triple A moving
in the first four and triple B in the primed four.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

LEGS: tuple[str, ...] = ("LF", "LM", "LR", "RF", "RM", "RR")
LEFT_LEGS: tuple[int, ...] = (0, 1, 2)
RIGHT_LEGS: tuple[int, ...] = (3, 4, 5)
TRIPLE_A: tuple[int, ...] = (0, 4, 2)
TRIPLE_B: tuple[int, ...] = (3, 1, 5)
JOINTS_PER_LEG = 3
N_JOINTS = 18
COXA, FEMUR, TIBIA = 0, 1, 2

#: The 8 gait phases (§2.2.3): body levelling, leg lifting, forward, laying down; primed = triple B.
PHASES: tuple[str, ...] = ("BL", "UP", "F", "D", "BL'", "UP'", "F'", "D'")
#: Joints whose position errors are the terrain features: coxa, femur, tibia of LF then RF.
FRONT_LEG_JOINTS: tuple[int, ...] = (0, 1, 2, 9, 10, 11)


def joint(leg: int, part: int) -> int:
    """Joint index of ``part`` (COXA, FEMUR, TIBIA) of ``leg``."""
    return JOINTS_PER_LEG * leg + part


@dataclass(frozen=True, slots=True)
class ServoSample:
    """One gait tick: goal and present position of the joints read in this tick [ticks].

    ``present`` is NaN for a joint that was not read in this tick (AX-12A has no sync read, so
    only the servos the gait and the features need are read).
    """

    t: float  # s, robot clock
    phase: int  # index into PHASES
    goal: np.ndarray  # (18,) float ticks
    present: np.ndarray  # (18,) float ticks, NaN = not read
    contact: np.ndarray  # (6,) bool, foot on the ground as the gait believes it


@dataclass(frozen=True, slots=True)
class GaitCycle:
    """One finished gait cycle (phases BL .. D'), with its commanded motion."""

    index: int
    t_start: float
    t_end: float
    samples: tuple[ServoSample, ...]
    speed_m_s: float  # commanded forward speed
    turn_rad_s: float  # commanded turn rate (positive = counter-clockwise)
    meta: dict = field(default_factory=dict)  # e.g. ground truth filled in by the simulator

    def arrays(self, joints: tuple[int, ...] = FRONT_LEG_JOINTS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t (n,), phase (n,), error present-goal (n, len(joints))) over the cycle's samples."""
        t = np.array([s.t for s in self.samples], dtype=float)
        phase = np.array([s.phase for s in self.samples], dtype=np.int8)
        err = np.array([s.present[list(joints)] - s.goal[list(joints)] for s in self.samples], dtype=float)
        return t, phase, err
