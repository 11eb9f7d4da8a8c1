"""Closed-loop road-following experiments in lockstep (the seed's §5.2, §5.4): run and measure.

``follow(...)`` runs the runtime on the simulated robot with one controller (visual, tactile or
fused), optionally a scenario's timed faults and pushes, and returns the figures the seed reports:
the fraction of gait cycles with every foot on the road, the largest lateral offset, the heading
error at the end, whether it ended on the road, the number of controller switches, and per cycle:
time, predicted and true class, image quality, active controller and steering.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from control.fusion import Controller
from server.config.settings import Settings
from server.experiments.scenario import Scenario
from server.robot.sim.backend import simulated
from server.runtime.supervisor import Runtime


def follow(
    controller: str,
    *,
    world: str | Path | None = None,
    scenario: Scenario | None = None,
    seconds: float | None = None,
    start: tuple[float, float, float] | None = None,
    model: str | Path | None = None,
    seed: int | None = None,
    settings: Settings | None = None,
    progress: Callable[[float, int], None] | None = None,
) -> tuple[dict, Runtime]:
    """Run one experiment; returns (the JSON-ready result, the runtime for plotting). ``progress``
    is called after every gait tick with the simulated seconds done and the gait cycles so far."""
    if scenario is None and world is None:
        raise ValueError("follow: give a world or a scenario")
    world_src = scenario.world_source if scenario is not None else world
    assert world_src is not None
    start = start if start is not None else (scenario.start if scenario is not None else None)
    seconds = seconds if seconds is not None else (scenario.duration_s if scenario is not None else 120.0)
    if not (seconds > 0 and math.isfinite(seconds)):
        raise ValueError(f"--seconds must be a positive number, got {seconds}")
    # Tactile following is blind: no camera is rendered at all (and the run is much faster).
    rt = Runtime.for_sim(
        world_src,
        settings,
        lockstep=True,
        seed=seed,
        terrain_model=model,
        start=start,
        camera=controller != Controller.TACTILE,
    )
    x0, y0, _ = simulated(rt.backend).pose()
    rt.set_controller(controller)
    rt.start()
    if scenario is not None:
        rt.add_scenario_events(list(scenario.events))
    if progress is not None:
        t0 = rt.clock.now()
        rt.add_tick_hook(lambda ev: progress(ev.t - t0, len(rt.rows)))
    wall0 = time.perf_counter()
    try:
        asyncio.run(rt.run(seconds=seconds))
    finally:
        rt.backend.close()
    wall = time.perf_counter() - wall0
    return summarise(rt, controller, seconds, wall, scenario, (x0, y0)), rt


def summarise(
    rt: Runtime, controller: str, seconds: float, wall: float, scenario: Scenario | None, start_xy: tuple[float, float]
) -> dict:
    rows = rt.rows
    gt = simulated(rt.backend).ground_truth()
    on = [r.all_on_road for r in rows if r.all_on_road is not None]
    return {
        "controller": controller,
        "scenario": None if scenario is None else scenario.name,
        "world": rt.world.name,
        "seconds": seconds,
        "seed": simulated(rt.backend).seed,
        "on_road_fraction": round(float(np.mean(on)) if on else 0.0, 4),
        "max_lateral_m": round(max((abs(r.lateral_m) for r in rows if r.lateral_m is not None), default=0.0), 4),
        "final_heading_error_deg": round(math.degrees(gt.heading_error), 2),
        "final_lateral_m": round(gt.lateral_m, 4),
        "ended_on_road": bool(gt.on_road.all()),
        "switches": rt.switches,
        "distance_along_road_m": round(_arc(rt, start_xy), 3),
        "real_time_factor": round(seconds / wall, 2) if wall > 0 else None,
        "gait_cycles": len(rows),
        "events": [] if scenario is None else [e.model_dump(exclude_none=True) for e in scenario.events],
        "cycles": [r.as_dict() for r in rows],
    }


def _arc(rt: Runtime, start_xy: tuple[float, float]) -> float:
    """Progress along the road's centre line from the start [m]."""
    x, y, _ = simulated(rt.backend).pose()
    _, arc, _ = rt.world.road_frame(np.array([[x, y], start_xy]))
    return float(arc[0] - arc[1])
