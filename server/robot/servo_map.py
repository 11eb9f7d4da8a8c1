"""Which servo ID drives which joint (the standard PhantomX Mark II numbering).

Joint order is the gait's (perception.records): legs LF, LM, LR, RF, RM, RR, each coxa, femur,
tibia. IDs: LF 1/3/5, RF 2/4/6, LR 7/9/11, RR 8/10/12, LM 13/15/17, RM 14/16/18.
"""

from __future__ import annotations

SERVO_IDS: tuple[int, ...] = (
    1,
    3,
    5,  # LF
    13,
    15,
    17,  # LM
    7,
    9,
    11,  # LR
    2,
    4,
    6,  # RF
    14,
    16,
    18,  # RM
    8,
    10,
    12,  # RR
)

JOINT_OF_ID: dict[int, int] = {sid: j for j, sid in enumerate(SERVO_IDS)}
