"""Faults only a simulated robot has: it walked off the world, tipped over, or the physics failed.

A real PhantomX stops where a wall or a person stops it; a simulated one walks off the edge of the
world's ground, can be tipped over by a raised verge or a hand, and MuJoCo resets a state whose
accelerations blow up (warning ``mjWARN_BADQACC``), which teleports the robot back to the model's
origin. Any of these makes every later cycle meaningless (a learning round records the wrong
terrain, a benchmark run measures nothing), so the backend latches the first one it sees and
reports it as the bus does a faulted servo: the gait halts on a safe stance (``health() ==
"stand"``) until the robot is placed again (server/robot/sim/backend.py).
"""

from __future__ import annotations

import math

#: Roll or pitch beyond this is a robot lying on its side or back, not one walking over a verge
#: (the raised gravel of park-gravel tilts the body by ~10°; the Mk II's legs cannot hold it past ~45°).
TIP_DEG = 60.0


def physics_fault(
    x: float,
    y: float,
    roll: float,
    pitch: float,
    *,
    bounds: tuple[float, float, float, float],
    finite: bool = True,
    resets: int = 0,
    tip_deg: float = TIP_DEG,
) -> str | None:
    """What is wrong with the simulated robot's state, in words, or None.

    ``bounds``: the world's ground (x0, y0, x1, y1) [m]; ``roll``, ``pitch`` [rad]; ``finite``:
    every coordinate of the state is finite; ``resets``: MuJoCo's bad-acceleration resets since
    the last check."""
    if not finite:
        return "physics: the state is not finite (NaN or inf); place the robot again"
    if resets > 0:
        return f"physics: MuJoCo reset the state {resets} time(s) (bad accelerations); place the robot again"
    if not all(math.isfinite(v) for v in (x, y, roll, pitch)):
        return "physics: the pose is not finite; place the robot again"
    x0, y0, x1, y1 = bounds
    if not (x0 <= x <= x1 and y0 <= y <= y1):
        return (
            f"world: the robot left the ground at ({x:.2f}, {y:.2f}) m "
            f"(bounds x {x0:.2f}..{x1:.2f}, y {y0:.2f}..{y1:.2f}); place it again"
        )
    worst = max(abs(math.degrees(roll)), abs(math.degrees(pitch)))
    if worst > tip_deg:
        return (
            f"tipped over: roll {math.degrees(roll):.0f}°, pitch {math.degrees(pitch):.0f}° "
            f"(limit {tip_deg:.0f}°); place the robot again"
        )
    return None
