"""Physics faults of the simulated robot (server/robot/sim/faults.py): off the world, tipped over,
MuJoCo's reset; latched by the backend, halting the gait, cleared by placing the robot again."""

from __future__ import annotations

import asyncio
import math

import mujoco
import numpy as np

from control.gait.tripod import Stage
from server.config.settings import Settings, without_deadman
from server.robot.sim.faults import TIP_DEG, physics_fault
from server.runtime.supervisor import Runtime

BOUNDS = (-1.0, -2.0, 20.0, 2.0)


def test_a_level_robot_inside_the_ground_has_no_fault() -> None:
    assert physics_fault(5.0, 0.0, math.radians(10), math.radians(-12), bounds=BOUNDS) is None
    assert physics_fault(20.0, -2.0, 0.0, 0.0, bounds=BOUNDS) is None  # on the edge is still on it


def test_each_fault_is_named_with_its_numbers() -> None:
    off = physics_fault(20.5, 0.3, 0.0, 0.0, bounds=BOUNDS)
    assert off is not None and off.startswith("world: the robot left the ground at (20.50, 0.30) m")
    assert "x -1.00..20.00" in off
    tipped = physics_fault(5.0, 0.0, math.radians(TIP_DEG + 1), 0.0, bounds=BOUNDS)
    assert tipped is not None and tipped.startswith("tipped over: roll 61°, pitch 0°")
    assert physics_fault(5.0, 0.0, 0.0, math.radians(-(TIP_DEG + 5)), bounds=BOUNDS) is not None
    assert physics_fault(5.0, 0.0, math.radians(TIP_DEG - 1), 0.0, bounds=BOUNDS) is None
    reset = physics_fault(0.0, 0.0, 0.0, 0.0, bounds=BOUNDS, resets=2)
    assert reset is not None and "reset the state 2 time(s)" in reset
    assert physics_fault(0.0, 0.0, 0.0, 0.0, bounds=BOUNDS, finite=False) is not None
    assert physics_fault(float("nan"), 0.0, 0.0, 0.0, bounds=BOUNDS) is not None


def _tip(rt: Runtime) -> None:
    """Lay the simulated robot on its side (roll 90°): what a verge or a hand can do."""
    d = rt.backend.sim.data  # type: ignore[attr-defined]
    d.qpos[3:7] = [math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0]
    mujoco.mj_forward(rt.backend.sim.model, d)  # type: ignore[attr-defined]


def test_a_tipped_robot_halts_the_gait_until_it_is_placed_again() -> None:
    rt = Runtime.for_sim("park-straight", without_deadman(Settings()), lockstep=True, seed=1, camera=False)
    try:
        rt.teleop(0.03, 0.0)
        asyncio.run(rt.run(seconds=2.0))
        assert rt.backend.health() == "ok" and rt.gait.stage is not Stage.HALT
        _tip(rt)
        asyncio.run(rt.run(seconds=0.2))
        assert rt.backend.health() == "stand"
        assert rt.gait.stage is Stage.HALT  # type: ignore[comparison-overlap]  # (mypy narrowed it above)
        faults = rt.backend.faults()
        assert len(faults) == 1 and faults[0].startswith("tipped over: roll "), faults
        assert int(faults[0].split("roll ")[1].split("°")[0]) > TIP_DEG  # on its side, not walking a verge
        status = rt.snapshot().status()
        assert status["faults"] == list(faults) and status["bus_health"] == "stand"
        assert any("halted (tipped over" in e for e in rt.snapshot().events), rt.snapshot().events
        x, y, heading_deg = rt.world.spec.start.pose  # heading in degrees
        rt.place(x, y, heading_deg)
        asyncio.run(rt.run(seconds=0.2))
        assert rt.backend.health() == "ok" and rt.backend.faults() == ()
    finally:
        rt.backend.close()


def test_mujocos_bad_acceleration_reset_is_a_fault() -> None:
    rt = Runtime.for_sim("park-straight", Settings(), lockstep=True, seed=1, camera=False)
    try:
        sim = rt.backend.sim  # type: ignore[attr-defined]
        asyncio.run(rt.run(seconds=0.2))
        sim.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number += 1  # as mj_step counts one
        asyncio.run(rt.run(seconds=0.2))
        assert rt.backend.health() == "stand" and "bad accelerations" in rt.backend.faults()[0]
        assert np.isfinite(sim.data.qpos).all()
    finally:
        rt.backend.close()
