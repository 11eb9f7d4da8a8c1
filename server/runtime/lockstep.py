"""Drive the gait on the simulated robot in lockstep: faster than real time, deterministic by seed.

One tick: send the gait's goals in one sync write, advance the physics by one gait period, read
the servos the gait asked for, step the gait. Ground truth is taken every tick and summarised per
gait cycle (majority class over the cycle, Eq. 4.1).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

from perception.records import GaitCycle
from control.gait.tripod import GaitOutput, TripodGait
from server.config.gait import gait_params
from server.config.settings import Settings
from server.robot.servo_map import SERVO_IDS
from server.robot.sim.bus import SimServoBus
from server.robot.sim.simulator import GroundTruth, SimRobot
from server.robot.sim.truth import CycleTruth


@dataclass
class LockstepWalker:
    """The gait driving a SimRobot through its servo bus, one tick at a time."""

    robot: SimRobot
    settings: Settings
    gait: TripodGait = field(init=False)
    bus: SimServoBus = field(init=False)

    def __post_init__(self) -> None:
        self.gait = TripodGait(gait_params(self.settings))
        self.bus = SimServoBus(self.robot)
        self.dt = 1.0 / self.settings.gait.tick_hz
        self._ticks: list[GroundTruth] = []
        self.truths: list[CycleTruth] = []
        self.cycles: list[GaitCycle] = []
        self.max_roll = 0.0
        self.max_pitch = 0.0
        self.wall_s = 0.0

    def tick(self) -> GaitOutput:
        """One gait tick; returns what the gait produced (a finished cycle gets its ground truth)."""
        t0 = time.perf_counter()
        goals = self.gait.goals
        self.bus.sync_write_goals({SERVO_IDS[j]: int(round(g)) for j, g in enumerate(goals)})
        self.robot.advance(self.dt)
        need = self.gait.reads_needed()
        readings = self.bus.read_present([SERVO_IDS[j] for j in need])
        present = {j: float(readings[SERVO_IDS[j]].position) for j in need}
        out = self.gait.step(self.robot.time, present)
        gt = self.robot.ground_truth()
        if out.sample is not None:
            self._ticks.append(gt)
            self.max_roll = max(self.max_roll, abs(gt.roll))
            self.max_pitch = max(self.max_pitch, abs(gt.pitch))
        if out.cycle is not None:
            self.cycles.append(out.cycle)
            self.truths.append(self._summarise(out.cycle))
            out.cycle.meta.update(self.truths[-1].as_dict())
        self.wall_s += time.perf_counter() - t0
        return out

    def _summarise(self, cycle: GaitCycle) -> CycleTruth:
        ticks, self._ticks = self._ticks, []
        return CycleTruth.of(cycle, ticks)

    def run(self, seconds: float, on_tick: Callable[[GaitOutput], None] | None = None) -> None:
        """Tick until the simulated clock has advanced by ``seconds``."""
        end = self.robot.time + seconds
        while self.robot.time < end - 1e-9:
            out = self.tick()
            if on_tick:
                on_tick(out)
