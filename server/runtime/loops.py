"""The supervisor's loops and ticks: gait, vision and scenario (the seed's §4.2-§4.4 in time).

- gait, at ``gait.tick_hz``: read the servos the gait needs, step the gait, send the goals in one
  sync write; in the simulator it also steps the physics. When a gait cycle ends it is classified
  (features of §2.2.3, the SVM over the last ``terrain.cycles_per_prediction`` cycles), the tactile
  controller is stepped (Eq. 4.3-4.8), the fusion switch decides who steers (§4.4), and the next
  cycle's command is set.
- vision, at ``camera.fps``: the newest frame → road mask → path → (ω, v) and image quality q
  (§4.3, §4.4.1); q and the terrain indicators update the fusion switch. Nothing is judged before
  the camera's first frame; a camera that then stops delivering for ``camera.timeout_s`` gives q = 0.
- scenario (sim experiments only): timed faults and pushes.

Blocking work (rendering, OpenCV, the serial bus, the SVM) runs in threads in live mode; in
lockstep mode (``LockstepClock``) it runs in turn while virtual time stands still, which makes a
run deterministic by seed and as fast as the machine allows. After every gait tick the loops
publish an immutable ``Snapshot`` (server/runtime/publish.py) for telemetry, which never waits on it.
"""

from __future__ import annotations

import asyncio
import collections
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from control.escape import BorderEscape
from control.fusion import ActiveController, Controller, FusionSwitch
from control.gait.tripod import Stage, TripodGait
from control.tactile import StepScheduler, TactileController, turn_rate
from perception.records import GaitCycle
from perception.terrain.features import CycleWindow, FeatureError, cycle_features
from server.config.settings import Settings
from server.robot.interfaces import Backend, Frame, GroundTruth
from server.robot.sim.truth import summarise_truth
from server.runtime.clock import Clock
from server.runtime.commands import CommandQueue
from server.runtime.meters import LoopMeter, next_tick
from server.runtime.publish import TrackView, snapshot_of
from server.runtime.rows import CycleEvent, CycleRow, TickEvent
from server.runtime.servos import ServoLink
from server.runtime.snapshot import TRACK_POINTS, Mode, Snapshot, TrackPoint, VisionView
from server.runtime.wizard import WizardLink
from server.vision.facade import Vision


class Loops:
    """The runtime's state and its loops; :class:`server.runtime.supervisor.Runtime` adds the commands."""

    def __init__(
        self,
        backend: Backend,
        settings: Settings,
        clock: Clock,
        *,
        world: Any = None,
        terrain_model: Any = None,
        terrain_model_info: dict | None = None,
        theta_deg: float | None = None,
    ) -> None:
        self.backend = backend
        self.settings = settings
        self.clock = clock
        self.world = world
        self.gait = TripodGait(settings.gait.params())
        self.vision = Vision(settings.vision, settings.quality, theta_deg=theta_deg)
        self.tactile = TactileController(settings.tactile.params())
        self.escape = BorderEscape(settings.tactile.params().escape())
        self.scheduler = StepScheduler(settings.tactile.turn_threshold_rad_s)
        self.switch = FusionSwitch(settings.fusion.params())
        self.window = CycleWindow(settings.terrain.cycles_per_prediction, min_cycles=1)
        self.terrain_model = terrain_model
        self.terrain_model_info = terrain_model_info  # server.terrain.dataset.model_info of it
        self.mode: str = Mode.IDLE
        self.controller: str = Controller.FUSED
        self.rows: list[CycleRow] = []
        self.switches = 0
        self.commands = CommandQueue()
        self.wizard = WizardLink(self)  # type: ignore[arg-type]  # the Runtime subclass
        self.closing = False
        self.end: float | None = None
        self.teleop_cmd = (0.0, 0.0, -math.inf)  # speed, turn, robot time of the command
        self.visual = (0.0, 0.0)
        self.visual_omegas: list[float] = []
        self.visual_speeds: list[float] = []
        self.quality = 0.0
        self.vision_view: VisionView | None = None
        self.frame: Frame | None = None
        self.delivered: tuple[int, float] | None = None  # the newest frame's index, robot time it came
        self.steer = (0.0, 0.0)
        self.classify_next = True
        self.servos = ServoLink(backend, self.gait, self.log, self.call)
        self.cycle_truth: list[GroundTruth] = []
        self.track: collections.deque[TrackPoint] = collections.deque(maxlen=TRACK_POINTS)
        self.track_view = TrackView()
        self.events: collections.deque[str] = collections.deque(maxlen=50)
        self.scenario: list[Any] = []
        self.fault_until: float | None = None
        self.first_cycle = 0  # index of the first cycle after a standstill (not classified)
        self.meters = {
            "gait": LoopMeter("gait", settings.gait.tick_hz),
            "vision": LoopMeter("vision", settings.camera.fps),
        }
        self.tick_hooks: list[Callable[[TickEvent], None]] = []
        self.cycle_hooks: list[Callable[[CycleEvent], None]] = []
        self.driver: Callable[[], tuple[float, float]] | None = None
        self._snapshot: Snapshot = snapshot_of(self, self.clock.now())

    # -- helpers the commands and the wizard use -----------------------------------------------------
    def log(self, msg: str) -> None:
        self.events.append(f"{self.clock.now():8.2f} {msg}")

    async def call(self, fn: Callable[..., Any], *args: Any) -> Any:
        """Blocking work: in a thread when live, inline in lockstep (time stands still meanwhile)."""
        if self.clock.lockstep:
            return fn(*args)
        return await asyncio.to_thread(fn, *args)

    def limits(self) -> tuple[float, float]:
        """Largest forward speed [m/s] and turn rate [rad/s] the gait can do."""
        return self.gait.p.limits()

    def active_controller(self) -> str:
        if self.controller == Controller.FUSED:
            return self.switch.active.value
        return self.controller

    @property
    def has_camera(self) -> bool:
        return self.backend.camera is not None

    def snapshot(self) -> Snapshot:
        return self._snapshot

    # -- running -----------------------------------------------------------------------------------
    async def run(self, seconds: float | None = None) -> None:
        """Run every loop until ``close()`` (or for ``seconds`` of robot time)."""
        self.end = None if seconds is None else self.clock.now() + seconds
        loops = [self._gait_loop()]
        if self.has_camera:
            loops.append(self._vision_loop())
        if self.scenario:
            loops.append(self._scenario_loop())
        for _ in loops:  # all join the clock before any runs (lockstep: time waits for each)
            self.clock.register()
        tasks = [asyncio.create_task(c) for c in loops]
        try:
            await asyncio.gather(*tasks)
        finally:
            for t in tasks:
                t.cancel()

    def _done(self) -> bool:
        return self.closing or (self.end is not None and self.clock.now() >= self.end - 1e-9)

    # -- the gait loop -------------------------------------------------------------------------------
    async def _gait_loop(self) -> None:
        clock = self.clock
        dt = 1.0 / self.settings.gait.tick_hz
        k = round(clock.now() / dt)
        meter = self.meters["gait"]
        try:
            while not self._done():
                t, late = clock.start_tick(k * dt, dt)  # elastic: the simulated world waits for its gait
                meter.tick(clock.now(), late)
                await self._gait_tick(t)
                k = k + 1 if clock.elastic else next_tick(k, dt, clock)
                if self.backend.steps_physics and not clock.lockstep:
                    await asyncio.to_thread(self.backend.advance_to, k * dt)
                await clock.sleep_until(k * dt)
        finally:
            clock.unregister()

    async def _gait_tick(self, t: float) -> None:
        self.commands.apply_all()
        self.vision.walk_on(self.wizard.search_mode())
        if self.fault_until is not None and t >= self.fault_until:
            self._clear_fault()
        if self.mode == Mode.TELEOP:
            self.steer = self.teleop_command(t)
            self.gait.command(*self.steer)
        elif self.mode == Mode.IDLE:
            self.steer = (0.0, 0.0)
            self.gait.command(0.0, 0.0)
        elif self.mode == Mode.LEARNING:
            self.wizard.command(t)
        elif self.mode == Mode.AUTONOMOUS and self.gait.phase is None:
            # Between gait cycles: the active controller commands the next one (§4.2.3 alternation).
            self.command_cycle(*(self.driver() if self.driver is not None else self._command_for_next_cycle()))
        present = await self.servos.read()
        await self.servos.guard()
        if self.mode == Mode.LEARNING and self.backend.health() != "ok":
            self.wizard.fault("; ".join(self.backend.faults()) or f"bus health {self.backend.health()}")
        was_walking = self.gait.stage is Stage.WALK
        out = self.gait.step(t, present)
        if not was_walking and self.gait.stage is Stage.WALK:
            self.first_cycle = self.gait.cycle_index
        await self.servos.write(out.goals)
        gt = self.backend.ground_truth()
        if gt is not None and out.sample is not None:
            self.cycle_truth.append(gt)
        if out.cycle is not None:
            await self._on_cycle(out.cycle, t, gt)
        self._snapshot = snapshot_of(self, t, gt)
        for hook in self.tick_hooks:
            hook(TickEvent(t, out, gt))

    def _clear_fault(self) -> None:
        controls = self.backend.sim_controls
        if controls is not None:
            controls.set_camera_fault(None)
        self.fault_until = None
        self.log("fault cleared")

    async def _on_cycle(self, cycle: GaitCycle, t: float, gt: GroundTruth | None) -> None:
        predicted = None
        # The first cycle from a standstill is a transient (the stride starts from the neutral
        # stance), unlike the straight steady-state cycles the SVM is trained on: not classified.
        first = cycle.index == self.first_cycle
        if self.classify_next and self.terrain_model is not None and not first:
            try:
                self.window.push(cycle_features(cycle, self.settings.terrain.resample_hz))
                predicted = await self.call(self.terrain_model.predict_one, self.window.combined())
            except FeatureError as e:
                self.log(f"features: {e}")
        self.tactile.update(predicted)
        self.escape.after_cycle(cycle.speed_m_s, cycle.turn_rad_s, cycle.t_end - cycle.t_start, predicted)
        self._update_switch()
        ticks, self.cycle_truth = self.cycle_truth, []
        truth = summarise_truth(ticks) if ticks else None
        pose = self.backend.pose()
        row = CycleRow.of(
            cycle.index,
            t,
            self.tactile.terrain.value,
            truth,
            self.quality,
            self.active_controller(),
            self.steer,
            classified=predicted is not None,
            pose=pose,
            gt=gt,
        )
        self.rows.append(row)
        await self.wizard.record(cycle, row, first)
        if pose is not None:
            self.track.append(TrackPoint(t, pose[0], pose[1], row.predicted, row.true_class, row.active_controller))
        for hook in self.cycle_hooks:
            hook(CycleEvent(cycle, row, tuple(ticks), self.classify_next and not first))

    def _update_switch(self) -> None:
        if self.has_camera and self.delivered is None:
            return  # no frame yet is no bad image: q judges a camera that has delivered (§4.4.1)
        decision = self.switch.update(self.quality, self.tactile, self.escape.manoeuvring)
        if decision.switched and self.controller == Controller.FUSED:
            self.switches += 1
            self.log(f"switch to {decision.active.value}: {decision.reason}")

    def _command_for_next_cycle(self) -> tuple[float, float]:
        """(speed, turn) for the next gait cycle: the turn rate of the active controller (visual: ω of
        §4.3.3, 0 without a path, clipped to the gait's full rate, which the legs cannot exceed and
        the escape dead-reckons from; tactile: θ̇ of Eq. 4.3 times the full rate, control/tactile.py)
        at a constant speed (§4.2.2) or, with ``vision.forward_speed = "path"``, c_v · path length."""
        speed = self.settings.gait.default_speed_m_s
        full = self.limits()[1]
        if self.active_controller() == ActiveController.VISUAL.value:
            v, turn = self.visual_command()
            self.escape.clear()
            return (v if self.settings.vision.forward_speed == "path" else speed), max(-full, min(full, turn))
        self.visual_omegas, self.visual_speeds = [], []
        return speed, turn_rate(self.escape.action(self.tactile.action, full), full)

    def visual_command(self) -> tuple[float, float]:
        """(v, ω): the means over the frames seen during the last cycle. One gait cycle turns ~2.5 s
        on one command, which a single frame (a shadow edge, a bush) should not set alone."""
        omegas, self.visual_omegas = self.visual_omegas, []
        speeds, self.visual_speeds = self.visual_speeds, []
        v = float(np.mean(speeds)) if speeds else self.visual[0]
        return v, (float(np.mean(omegas)) if omegas else self.visual[1])

    def command_cycle(self, speed: float, turn: float) -> None:
        """Command the next gait cycle through the §4.2.3 alternation (it says whether to classify)."""
        cmd = self.scheduler.next(turn)
        self.classify_next = cmd.classify
        self.steer = (speed, cmd.turn_rad_s)
        self.gait.command(speed, cmd.turn_rad_s)

    def teleop_command(self, t: float) -> tuple[float, float]:
        """The teleop (speed, turn), or (0, 0) once ``service.deadman_s`` has passed without a command."""
        v, w, t_cmd = self.teleop_cmd
        return (0.0, 0.0) if t - t_cmd > self.settings.service.deadman_s else (v, w)

    # -- the vision loop -----------------------------------------------------------------------------
    async def _vision_loop(self) -> None:
        clock = self.clock
        period = 1.0 / self.settings.camera.fps
        k = math.ceil(clock.now() / period - 1e-9)
        meter = self.meters["vision"]
        try:
            while not self._done():
                await clock.sleep_until(k * period)
                if self._done():
                    break
                meter.tick(clock.now(), 0.0 if clock.lockstep else clock.now() - k * period)
                await self._vision_tick(clock.now())
                k = next_tick(k, period, clock)
        finally:
            clock.unregister()

    async def _vision_tick(self, t: float) -> None:
        frame = await self.call(self.backend.grab_frame, t)
        if frame is not None and (self.delivered is None or frame.index != self.delivered[0]):
            self.delivered = (frame.index, t)  # on the runtime's clock, not the camera's
        if self.delivered is None:
            return
        if frame is None or t - self.delivered[1] > self.settings.camera.timeout_s:  # stopped delivering
            self.quality = 0.0
            self.visual = (0.0, 0.0)
            self.visual_omegas.append(0.0)
            self.visual_speeds.append(0.0)
            self.frame = frame
        else:
            if self.vision.theta_deg is None and self.settings.vision.method == "intrinsic":
                theta = await self.call(self.vision.calibrate, [frame.rgb])
                self.log(f"θ calibrated on the first frame: {theta:.1f} deg")
            res = await self.call(self.vision.process, frame.rgb)
            self.frame = frame
            self.quality = res.quality
            self.visual = (res.v, res.omega)
            self.visual_omegas.append(res.omega)
            self.visual_speeds.append(res.v)
            self.vision_view = VisionView.of(frame, res)
        self._update_switch()

    # -- the scenario loop ---------------------------------------------------------------------------
    async def _scenario_loop(self) -> None:
        clock = self.clock
        try:
            for ev in self.scenario:
                await clock.sleep_until(ev.at_s)
                if self._done():
                    break
                ev.apply(self)
                self.commands.apply_all()
        finally:
            clock.unregister()
