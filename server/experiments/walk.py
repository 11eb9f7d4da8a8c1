"""Walk the simulated robot on a constant command: the runtime in lockstep (`hexroad sim walk`).

The runtime is driven like teleop without a deadman, so a turn rate above
``tactile.turn_threshold_rad_s`` is walked on every cycle (no §4.2.3 alternation: nothing is
steering). Hooks gather what the walk reports: every tick's heading and, while the gait walks, the
body's largest roll and pitch; every cycle with its ground truth (majority class, Eq. 4.1).
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from perception.records import GaitCycle
from server.config.settings import Settings, without_deadman
from server.robot.sim.backend import simulated
from server.robot.sim.truth import CycleTruth
from server.robot.sim.world import World
from server.runtime.rows import CycleEvent, TickEvent
from server.runtime.supervisor import Runtime


@dataclass
class ConstantWalk:
    """A runtime walking at (speed, turn) for as long as it runs; ``run(seconds)`` may be called again."""

    rt: Runtime
    cycles: list[GaitCycle] = field(default_factory=list)
    truths: list[CycleTruth] = field(default_factory=list)
    headings: list[float] = field(default_factory=list)  # [rad] at every tick, the start's first
    max_roll: float = 0.0  # [rad], over the ticks the gait walks
    max_pitch: float = 0.0
    on_cycle: Callable[[CycleEvent, CycleTruth], None] | None = None  # called after each cycle with its truth

    @classmethod
    def start(
        cls,
        world: str | Path | World,
        settings: Settings | None = None,
        *,
        speed: float | None = None,
        turn: float = 0.0,
        start: tuple[float, float, float] | None = None,
        seed: int | None = None,
        camera: bool = False,
        on_cycle: Callable[[CycleEvent, CycleTruth], None] | None = None,
    ) -> ConstantWalk:
        """The robot in ``world`` commanded to walk at ``speed`` (default: gait.default_speed_m_s) and ``turn``."""
        settings = without_deadman(settings)  # one command for the whole walk
        rt = Runtime.for_sim(world, settings, lockstep=True, seed=seed, start=start, camera=camera)
        walk = cls(rt, headings=[simulated(rt.backend).pose()[2]], on_cycle=on_cycle)
        rt.teleop(settings.gait.default_speed_m_s if speed is None else speed, turn)
        rt.add_tick_hook(walk._tick)
        rt.add_cycle_hook(walk._cycle)
        return walk

    def _tick(self, ev: TickEvent) -> None:
        assert ev.truth is not None  # the simulator knows it
        self.headings.append(ev.truth.pose[2])
        if ev.out.sample is not None:
            self.max_roll = max(self.max_roll, abs(ev.truth.roll))
            self.max_pitch = max(self.max_pitch, abs(ev.truth.pitch))

    def _cycle(self, ev: CycleEvent) -> None:
        truth = CycleTruth.of(ev.cycle, ev.truth)
        self.cycles.append(ev.cycle)
        self.truths.append(truth)
        if self.on_cycle is not None:
            self.on_cycle(ev, truth)

    def run(self, seconds: float) -> None:
        """Run the runtime for ``seconds`` of robot time (the physics reaches the end; the last heading is its)."""
        asyncio.run(self.rt.run(seconds=seconds))
        self.headings.append(simulated(self.rt.backend).pose()[2])

    def close(self) -> None:
        self.rt.backend.close()
