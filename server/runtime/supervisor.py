"""The runtime: one asyncio supervisor for the gait, vision, classification and fusion loops.

Loops (each an asyncio task sleeping on a Clock, server/runtime/clock.py):

- gait, at ``gait.tick_hz``: read the servos the gait needs, step the gait, send the goals in one
  sync write; in the simulator it also steps the physics. When a gait cycle ends it is classified
  (features of §2.2.3, the SVM over the last 3 cycles), the tactile controller is stepped
  (Eq. 4.3-4.8), the fusion switch decides who steers (§4.4), and the next cycle's command is set.
- vision, at ``camera.fps``: the newest frame → road mask → path → (ω, v) and image quality q
  (§4.3, §4.4.1); q and the terrain indicators update the fusion switch.
- scenario (sim experiments only): timed faults and pushes.

Blocking work (rendering, OpenCV, the serial bus, the SVM) runs in threads in live mode; in
lockstep mode (``LockstepClock``) it runs in turn while virtual time stands still, which makes a
run deterministic by seed and as fast as the machine allows. After every gait tick the runtime
publishes an immutable ``Snapshot`` (server/runtime/snapshot.py) for telemetry, which never waits on it.

Commands (start, stop, mode, teleop, ...) may come from any thread; they are validated at once
(ValueError naming the field, nothing changed) and applied at the start of the next gait tick.
``stop`` halts the gait on that tick.

Hooks (``add_tick_hook``, ``add_cycle_hook``) see each gait tick and each finished cycle with its
ground truth; a driver (``set_driver``) gives the next cycle's (speed, turn) in autonomous mode in
place of the controllers, through the same §4.2.3 alternation. `hexroad sim walk` and `terrain
collect` run the runtime in lockstep this way: it is the only gait loop.
"""

from __future__ import annotations

import asyncio
import collections
import math
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from control.fusion import ActiveController, FusionParams, FusionSwitch
from control.gait.kinematics import ticks_to_angles
from perception.records import PHASES, GaitCycle
from control.gait.tripod import GaitOutput, Stage, TripodGait
from control.learning import LearningState, plan_from
from control.tactile import StepScheduler, TactileController, TactileParams, turn_rate
from perception.terrain.features import CycleWindow, FeatureError, cycle_features
from server.resources import MODELS_DIR
from server.runtime.clock import Clock, LiveClock, LockstepClock
from server.config.gait import gait_params
from server.config.settings import ConfigError, Settings
from server.learning.session import LEARNING_ACTIONS, LearningSession, default_out_dir, pose_for
from server.robot.interfaces import Frame, ServoBus, ServoBusError
from server.robot.servo_map import SERVO_IDS
from server.robot.sim.truth import summarise_truth
from server.runtime.snapshot import CONTROLLERS, MODES, TRACK_POINTS, LoopStats, Snapshot, TrackPoint, VisionView

DEFAULT_TERRAIN_MODEL = MODELS_DIR / "terrain_default.skops"
#: Image-quality Gaussians of the simulated camera (§4.4.1); the real camera's are the default one's.
SIM_QUALITY_MODEL = MODELS_DIR / "image_quality_sim.json"
#: The simulated camera's invariant direction θ (Eq. 4.11): orthogonal to the log-chromaticity
#: shift between shadow (sky only: 0.30, 0.34, 0.46) and sunlight (+ sun 1.0, 0.88, 0.70), which is
#: 157.4-160.3 deg for grey and green surfaces; Alg. 4.2 on a frame with a shadow across the road
#: gives 158 (tests/perception/vision/test_sim_shadow.py). Calibrated once per camera, as the seed
#: does; frames without shadows calibrate to ~145 deg, which leaves shadows in the invariant.
SIM_THETA_DEG = 158.0


# -- backends ------------------------------------------------------------------------------------
@dataclass
class SimBackend:
    """The in-process MuJoCo robot: the gait loop steps its physics (no other thread touches it)."""

    sim: Any  # SimRobot
    bus: ServoBus
    camera: Any  # SimCamera
    kind: str = "sim"

    def advance_to(self, t: float) -> None:
        """Step the physics up to robot time t (whole time steps; none if already there)."""
        ts = self.sim.model.opt.timestep
        n = int(round((t - self.sim.time) / ts))
        if n > 0:
            self.sim.advance(n * ts)

    def health(self) -> str:
        return "ok"

    def faults(self) -> tuple[str, ...]:
        if self.camera is None or self.camera.fault is None:
            return ()
        return (f"camera: {self.camera.fault}",)

    def close(self) -> None:
        if self.camera is not None:
            self.camera.close()


# -- per-cycle record for experiments -----------------------------------------------------------
@dataclass(frozen=True)
class CycleRow:
    """One gait cycle as the experiments report it (hexroad sim follow ``cycles``)."""

    index: int
    t: float
    predicted: str
    true_class: str | None
    true_sub_terrain: str | None
    all_on_road: bool | None
    image_quality: float
    active_controller: str
    steering_v: float
    steering_omega: float
    classified: bool
    x: float | None
    y: float | None
    heading_deg: float | None
    lateral_m: float | None
    heading_error_deg: float | None

    def as_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in d.items()}


@dataclass(frozen=True)
class TickEvent:
    """One gait tick, for the tick hooks: robot time, what the gait produced, the simulator's ground truth."""

    t: float
    out: GaitOutput
    truth: Any  # GroundTruth (sim), None on the real robot


@dataclass(frozen=True)
class CycleEvent:
    """One finished gait cycle, for the cycle hooks; they run before the next cycle is commanded."""

    cycle: GaitCycle
    row: CycleRow
    truth: tuple[Any, ...]  # GroundTruth at each tick of the cycle (sim), () on the real robot
    classifiable: bool  # goes to the classifier: not a turning step (§4.2.3) nor the first after a standstill


_STATS_EVERY = 10


class _LoopMeter:
    def __init__(self, name: str, target_hz: float) -> None:
        self.name, self.target_hz = name, target_hz
        self.times: collections.deque[float] = collections.deque(maxlen=512)
        self.late: collections.deque[float] = collections.deque(maxlen=2048)
        self.overruns = 0
        self.ticks = 0
        self._cached: LoopStats | None = None
        self._cached_at = 0

    def tick(self, t: float, lateness_s: float) -> None:
        self.ticks += 1
        self.times.append(t)
        self.late.append(max(0.0, lateness_s) * 1000.0)
        if lateness_s > 1.0 / self.target_hz:
            self.overruns += 1

    def stats(self) -> LoopStats:
        """The loop's figures, recomputed at most every ``_STATS_EVERY`` ticks (the snapshot asks
        every gait tick; a percentile over 2048 samples per tick is work the gait need not do)."""
        if self._cached is None or self.ticks - self._cached_at >= _STATS_EVERY:
            self._cached, self._cached_at = self._compute(), self.ticks
        return self._cached

    def _compute(self) -> LoopStats:
        ts = [x for x in self.times if x >= (self.times[-1] - 1.0)] if self.times else []
        rate = (len(ts) - 1) / (ts[-1] - ts[0]) if len(ts) > 2 and ts[-1] > ts[0] else 0.0
        late = np.asarray(self.late) if self.late else np.zeros(1)
        return LoopStats(self.name, self.target_hz, float(rate), float(np.percentile(late, 99)), float(late.max()), self.overruns, self.ticks)


class Runtime:
    """The supervisor. Make one with ``for_sim`` (or around any backend), then ``await run()``."""

    def __init__(
        self,
        backend: Any,
        settings: Settings,
        clock: Clock,
        *,
        world: Any = None,
        terrain_model: Any = None,
        theta_deg: float | None = None,
    ) -> None:
        from server.vision.facade import Vision

        self.backend = backend
        self.settings = settings
        self.clock = clock
        self.world = world
        self.is_sim = backend.kind == "sim"
        self.gait = TripodGait(gait_params(settings))
        self.vision = Vision(settings.vision, settings.quality, theta_deg=theta_deg)
        self.tactile = TactileController(TactileParams.from_mapping(settings.tactile.model_dump()))
        self.scheduler = StepScheduler(settings.tactile.turn_threshold_rad_s)
        self.switch = FusionSwitch(FusionParams.from_mapping(settings.fusion.model_dump()))
        self.window = CycleWindow(settings.terrain.cycles_per_prediction, min_cycles=1)
        self.terrain_model = terrain_model
        self.mode = "idle"
        self.controller = "fused"
        self.rows: list[CycleRow] = []
        self.switches = 0
        self._lock = threading.Lock()
        self._commands: collections.deque[Callable[[], None]] = collections.deque()
        self._closing = False
        self._teleop = (0.0, 0.0, -math.inf)  # speed, turn, robot time of the command
        self._visual = (0.0, 0.0)
        self._visual_omegas: list[float] = []
        self._quality = 0.0
        self._vision_view: VisionView | None = None
        self._frame: Frame | None = None
        self._steer = (0.0, 0.0)
        self._classify_next = True
        self._present: dict[int, float] = {}
        self._cycle_truth: list[Any] = []
        self._track: collections.deque[TrackPoint] = collections.deque(maxlen=TRACK_POINTS)
        self._track_tuple: tuple[TrackPoint, ...] = ()
        self._events: collections.deque[str] = collections.deque(maxlen=50)
        self._scenario: list[Any] = []
        self._fault_until: float | None = None
        self._torque_off = False
        self._first_cycle = 0  # index of the first cycle after a standstill (not classified)
        self.learning: LearningSession | None = None  # the learning wizard's session (§4.4.4)
        self._learning_rng = np.random.default_rng(0)
        self._learning_from: float = -1  # cycles up to this index are not recorded (set by placed)
        self._meters = {
            "gait": _LoopMeter("gait", settings.gait.tick_hz),
            "vision": _LoopMeter("vision", settings.camera.fps),
        }
        self._snapshot: Snapshot | None = None
        self._tick_hooks: list[Callable[[TickEvent], None]] = []
        self._cycle_hooks: list[Callable[[CycleEvent], None]] = []
        self._driver: Callable[[], tuple[float, float]] | None = None
        self._publish(self.clock.now())

    # -- construction ----------------------------------------------------------------------------
    @classmethod
    def for_sim(
        cls,
        world: str | Path,
        settings: Settings | None = None,
        *,
        lockstep: bool = False,
        seed: int | None = None,
        terrain_model: str | Path | None = None,
        start: tuple[float, float, float] | None = None,
        camera: bool = True,
    ) -> "Runtime":
        """The simulated robot in ``world`` (a shipped name, a TOML file or a World), live or in lockstep.

        ``camera=False`` renders nothing (blind tactile experiments run several times faster)."""
        from server.robot.sim.bus import SimServoBus
        from server.robot.sim.camera import SimCamera
        from server.robot.sim.simulator import SimRobot
        from server.robot.sim.world import load_world

        settings = (settings or Settings()).model_copy(deep=True)
        if settings.quality.model_file is None:
            settings.quality.model_file = str(SIM_QUALITY_MODEL)
        if settings.vision.theta_deg is None:
            settings.vision.theta_deg = SIM_THETA_DEG
        w = load_world(world) if isinstance(world, (str, Path)) else world
        robot = SimRobot(w, settings, seed=seed)
        if start is not None:
            robot.place(*start)
        cam = SimCamera(robot.model, settings.camera.width, settings.camera.height, robot.seed) if camera else None
        backend = SimBackend(robot, SimServoBus(robot), cam)
        clock: Clock = LockstepClock(backend.advance_to, start=robot.time) if lockstep else LiveClock(offset=robot.time)
        model = load_terrain_model(terrain_model)
        return cls(backend, settings, clock, world=w, terrain_model=model)

    # -- commands (any thread) ---------------------------------------------------------------------
    def _submit(self, fn: Callable[[], None]) -> None:
        with self._lock:
            self._commands.append(fn)

    def start(self) -> None:
        """Walk (in the current mode); from idle, autonomous mode is taken."""
        def apply() -> None:
            if self.mode == "idle":
                self.mode = "autonomous"
            self.gait.resume()
            self._log(f"start ({self.mode}, {self.controller})")

        self._submit(apply)

    def stop(self) -> None:
        """Halt the gait at the next tick (goals frozen), and go idle."""
        def apply() -> None:
            self.gait.halt()
            self.mode = "idle"
            self._teleop = (0.0, 0.0, -math.inf)
            self._log("stop")

        self._submit(apply)

    def set_mode(self, mode: str) -> None:
        if mode not in MODES:
            raise ValueError(f"mode: must be one of {', '.join(MODES)}, got {mode!r}")
        if mode == "learning" and (self.learning is None or self.learning.wizard.finished):
            raise ValueError("mode: learning needs a wizard session: start one with POST /api/learning/start")

        def apply() -> None:
            self.mode = mode
            if mode != "idle":
                self.gait.resume()
            self._log(f"mode {mode}")

        self._submit(apply)

    def set_controller(self, controller: str) -> None:
        if controller not in CONTROLLERS:
            raise ValueError(f"controller: must be one of {', '.join(CONTROLLERS)}, got {controller!r}")

        def apply() -> None:
            self.controller = controller
            self.switch.reset()
            self._log(f"controller {controller}")

        self._submit(apply)

    def limits(self) -> tuple[float, float]:
        """Largest forward speed [m/s] and turn rate [rad/s] the gait can do."""
        T = self.gait.p.half_cycle_s
        return self.gait.p.max_step_m / T, math.radians(self.gait.p.max_turn_deg) / T

    def teleop(self, speed_m_s: float, turn_rad_s: float) -> None:
        """Drive by hand; the command lapses after ``service.deadman_s`` without a new one."""
        vmax, wmax = self.limits()
        for name, v, lim in (("speed", speed_m_s, vmax), ("turn_rate", turn_rad_s, wmax)):
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"{name}: must be a finite number, got {v!r}")
            if abs(v) > lim + 1e-9:
                raise ValueError(f"{name}: {v} is beyond the gait's limit ±{lim:.3f}")

        def apply() -> None:
            self._teleop = (float(speed_m_s), float(turn_rad_s), self.clock.now())
            if self.mode == "learning":  # the manual drive of the wizard: it decides when to walk
                return
            if self.mode != "teleop":
                self.mode = "teleop"
            self.gait.resume()

        self._submit(apply)

    def get_params(self) -> dict:
        return self.settings.model_dump()

    def set_params(self, changes: dict) -> dict:
        """Change settings {section: {field: value}}; validated as a whole, applied at once.

        The controllers' constants (tactile, fusion, vision) take effect immediately; gait and
        simulator geometry take effect on the next start of the service.
        """
        if not isinstance(changes, dict):
            raise ValueError("params: expected an object {section: {field: value}}")
        merged = self.settings.model_dump()
        for section, values in changes.items():
            if section not in merged:
                raise ValueError(f"params: unknown section {section!r}")
            if not isinstance(values, dict):
                raise ValueError(f"params.{section}: expected an object of fields")
            for k in values:
                if k not in merged[section]:
                    raise ValueError(f"params.{section}.{k}: unknown parameter")
            merged[section] = {**merged[section], **values}
        try:
            new = Settings.model_validate(merged)
        except Exception as e:  # pydantic ValidationError
            errs = getattr(e, "errors", None)
            if errs:
                err = errs()[0]
                raise ValueError(f"params.{'.'.join(str(p) for p in err['loc'])}: {err['msg']}") from None
            raise ConfigError(str(e)) from None
        tactile_changed = new.tactile != self.settings.tactile
        fusion = FusionParams.from_mapping(new.fusion.model_dump())

        def apply() -> None:
            from server.vision.facade import Vision

            self.settings = new
            if tactile_changed:  # a new control law starts with an empty history
                self.tactile = TactileController(TactileParams.from_mapping(new.tactile.model_dump()))
                self.scheduler = StepScheduler(new.tactile.turn_threshold_rad_s)
            self.switch.params = fusion
            self.vision = Vision(new.vision, new.quality, theta_deg=new.vision.theta_deg or self.vision.theta_deg)
            self._log(f"params changed: {', '.join(changes)}")

        self._submit(apply)
        return new.model_dump()

    def load_terrain_model(self, path: str | Path) -> None:
        model = load_terrain_model(path)

        def apply() -> None:
            self.terrain_model = model
            self.window.clear()
            self._log(f"terrain model {path}")

        self._submit(apply)

    # -- the learning wizard (§4.4.4; control/learning.py, server/learning/session.py) ------------------------
    def start_learning(
        self, terrains: list[str], cycles: int | None = None, drive: str | None = None, out: str | Path | None = None
    ) -> dict:
        """Start a wizard session: mode learning, the robot stands until it is placed on the first terrain."""
        ls = self.settings.learning
        plan = plan_from(terrains, ls.cycles_per_terrain if cycles is None else cycles, drive or ls.drive)
        world = self.world.name if self.world is not None else "real"
        out_dir = Path(out) if out else default_out_dir(ls.out_root, world)
        with self._lock:
            if self.learning is not None and not self.learning.wizard.finished:
                raise ValueError(f"learning: a session is running (state {self.learning.wizard.state.value}); cancel it first")
            class_map = getattr(self.terrain_model, "class_map", None)
            session = LearningSession(plan, out_dir, world=world, class_map=class_map)
            self.learning = session  # the wizard answers at once; the robot follows at the next tick

        def apply() -> None:
            self.mode = "learning"
            self.gait.resume()
            self._log(f"learning: {', '.join(plan.terrains)}, {plan.cycles} cycles each, {plan.drive}, into {out_dir}")

        self._submit(apply)
        return session.view()

    def learning_action(self, action: str) -> dict:
        """The user's step in the wizard: placed, place (sim: put the robot on the terrain), repeat,
        more (another round of the same terrain), next, train, cancel. Refused (ValueError naming the state) when it does not fit."""
        s = self.learning
        if s is None:
            raise ValueError("learning: no session; start one with POST /api/learning/start")
        if action == "place":
            self._need_sim("learning place")
            if s.wizard.state is not LearningState.PLACE:
                raise ValueError(f"place: only in state place (state is {s.wizard.state.value})")
            self.place(*pose_for(self.world, s.wizard.terrain, s.plan.cycles, self._learning_rng))
        elif action == "placed":
            self._learning_from = math.inf  # no cycle counts until the gait loop has seen this
            s.placed()

            def fresh() -> None:  # data start with the next whole cycle on the new terrain
                self.window.clear()
                self._first_cycle = self.gait.cycle_index
                self._learning_from = self.gait.cycle_index

            self._submit(fresh)
        elif action == "repeat":
            s.repeat()
        elif action == "more":
            s.more()
        elif action == "next":
            s.next()
        elif action == "train":
            s.start_training()
            threading.Thread(target=self._train_learning, args=(s,), name="hexroad-learning-train", daemon=True).start()
        elif action == "cancel":
            s.cancel()

            def idle() -> None:
                if self.mode == "learning":
                    self.mode = "idle"
                self._log("learning cancelled")

            self._submit(idle)
        else:
            raise ValueError(f"action: must be one of {', '.join(LEARNING_ACTIONS)}, got {action!r}")
        return s.view()

    def _train_learning(self, session: LearningSession) -> None:
        model = session.train_blocking(self.settings)
        if model is None:
            self._submit(lambda: self._log(f"learning: {session.wizard.message}"))
            return

        def apply() -> None:
            self.terrain_model = model
            self.window.clear()
            if self.mode == "learning":
                self.mode = "idle"
            self._log(f"learning: {session.wizard.message}")

        self._submit(apply)

    def _learning_command(self, t: float) -> None:
        """The gait command in learning mode: stand while the wizard waits for the user; while it
        collects, walk by teleop (manual) or by the visual following in the terrain's search mode."""
        s = self.learning
        if s is None or not s.walking:
            self._steer = (0.0, 0.0)
            self.gait.command(0.0, 0.0)  # ends the cycle in progress, then stands
        elif s.plan.drive == "manual":
            self._steer = self._teleop_command(t)
            if self.gait.phase is None:  # only straight cycles are recorded (§4.2.3)
                self._classify_next = abs(self._steer[1]) <= self.settings.tactile.turn_threshold_rad_s
            self.gait.command(*self._steer)
        elif self.gait.phase is None:
            self._command_cycle(self.settings.gait.default_speed_m_s, self._visual_turn())

    def _wizard_search_mode(self) -> str | None:
        """The path-search mode vision follows: the learnt terrain's while the semi-autonomous
        wizard walks (server/learning/session.py), else None (the road, as set)."""
        s = self.learning
        if self.mode != "learning" or s is None or s.plan.drive != "semi-autonomous" or not s.walking:
            return None
        return s.search_modes[s.wizard.terrain]

    def _need_sim(self, what: str) -> None:
        if not self.is_sim:
            raise ValueError(f"{what}: only in the simulator")

    def inject_fault(self, kind: str | None, seconds: float | None = None) -> None:
        """Sim camera fault (lens_covered, darkness, overexposure, no_frames), None clears it."""
        from server.robot.sim.camera import FAULTS

        self._need_sim("fault")
        if kind is not None and kind not in FAULTS:
            raise ValueError(f"fault: must be one of {', '.join(FAULTS)} or null, got {kind!r}")
        if seconds is not None and not (isinstance(seconds, (int, float)) and seconds > 0 and math.isfinite(seconds)):
            raise ValueError(f"seconds: must be a positive number, got {seconds!r}")

        if self.backend.camera is None:
            raise ValueError("fault: this run has no camera")

        def apply() -> None:
            self.backend.camera.set_fault(kind)
            self._fault_until = None if seconds is None or kind is None else self.clock.now() + seconds
            self._log(f"fault {kind}" + (f" for {seconds} s" if seconds else ""))

        self._submit(apply)

    def push(self, yaw_deg: float) -> None:
        """Turn the simulated robot about its vertical axis by hand (the seed's pushes)."""
        self._need_sim("push")
        if not isinstance(yaw_deg, (int, float)) or not math.isfinite(yaw_deg) or abs(yaw_deg) > 180:
            raise ValueError(f"yaw_deg: must be a number in [-180, 180], got {yaw_deg!r}")

        def apply() -> None:
            self.backend.sim.push(float(yaw_deg))
            self._log(f"push {yaw_deg:+.0f} deg")

        self._submit(apply)

    def place(self, x: float, y: float, heading_deg: float) -> None:
        """Put the simulated robot at a pose, standing."""
        self._need_sim("place")
        for name, v in (("x", x), ("y", y), ("heading_deg", heading_deg)):
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"{name}: must be a finite number, got {v!r}")
        if not self.world.contains(x, y, inset=0.3):
            raise ValueError(f"x, y: ({x}, {y}) is off the map {np.round(self.world.bounds, 2).tolist()}")

        def apply() -> None:
            self.backend.sim.place(float(x), float(y), float(heading_deg))
            self.window.clear()
            self._log(f"placed at ({x:.2f}, {y:.2f}, {heading_deg:.0f} deg)")

        self._submit(apply)

    def close(self) -> None:
        self._closing = True

    def snapshot(self) -> Snapshot:
        return self._snapshot  # type: ignore[return-value]

    def add_tick_hook(self, fn: Callable[[TickEvent], None]) -> None:
        """Call ``fn`` after every gait tick, its snapshot published (in the gait loop: it must be quick)."""
        self._tick_hooks.append(fn)

    def add_cycle_hook(self, fn: Callable[[CycleEvent], None]) -> None:
        """Call ``fn`` after every finished gait cycle, before the next one is commanded."""
        self._cycle_hooks.append(fn)

    def set_driver(self, fn: Callable[[], tuple[float, float]] | None) -> None:
        """In autonomous mode, ``fn()`` gives (speed, turn) for the next cycle in place of the active
        controller, through the §4.2.3 alternation; asked at every tick between cycles. None: the controllers."""
        self._driver = fn

    def add_scenario_events(self, events: list[Any]) -> None:
        """Timed events (server/experiments/scenario.py Event) run by the scenario loop."""
        self._scenario = sorted(events, key=lambda e: e.at_s)

    # -- running -----------------------------------------------------------------------------------
    async def run(self, seconds: float | None = None) -> None:
        """Run every loop until ``close()`` (or for ``seconds`` of robot time)."""
        self._end = None if seconds is None else self.clock.now() + seconds
        loops = [self._gait_loop()]
        if self.has_camera:
            loops.append(self._vision_loop())
        if self._scenario:
            loops.append(self._scenario_loop())
        for _ in loops:  # all join the clock before any runs (lockstep: time waits for each)
            self.clock.register()
        tasks = [asyncio.create_task(c) for c in loops]
        try:
            await asyncio.gather(*tasks)
        finally:
            for t in tasks:
                t.cancel()

    @property
    def has_camera(self) -> bool:
        return getattr(self.backend, "camera", None) is not None

    def _done(self) -> bool:
        return self._closing or (self._end is not None and self.clock.now() >= self._end - 1e-9)

    async def _call(self, fn: Callable, *args: Any) -> Any:
        """Blocking work: in a thread when live, inline in lockstep (time stands still meanwhile)."""
        if self.clock.lockstep:
            return fn(*args)
        return await asyncio.to_thread(fn, *args)

    async def _gait_loop(self) -> None:
        clock = self.clock
        dt = 1.0 / self.settings.gait.tick_hz
        k0 = round(clock.now() / dt)
        k = k0
        meter = self._meters["gait"]
        try:
            while not self._done():
                deadline = k * dt
                meter.tick(clock.now(), 0.0 if clock.lockstep else clock.now() - deadline)
                await self._gait_tick(clock.now())
                k = _next_tick(k, dt, clock)
                if self.is_sim and not clock.lockstep:
                    await asyncio.to_thread(self.backend.advance_to, k * dt)
                await clock.sleep_until(k * dt)
        finally:
            clock.unregister()

    def _apply_commands(self) -> None:
        with self._lock:
            cmds = list(self._commands)
            self._commands.clear()
        for fn in cmds:
            fn()

    async def _gait_tick(self, t: float) -> None:
        self._apply_commands()
        self.vision.walk_on(self._wizard_search_mode())
        if self._fault_until is not None and t >= self._fault_until:
            self.backend.camera.set_fault(None)
            self._fault_until = None
            self._log("fault cleared")
        if self.mode == "teleop":
            self._steer = self._teleop_command(t)
            self.gait.command(*self._steer)
        elif self.mode == "idle":
            self._steer = (0.0, 0.0)
            self.gait.command(0.0, 0.0)
        elif self.mode == "learning":
            self._learning_command(t)
        elif self.mode == "autonomous" and self.gait.phase is None:
            # Between gait cycles: the active controller commands the next one (§4.2.3 alternation).
            self._command_cycle(*(self._driver() if self._driver is not None else self._command_for_next_cycle()))
        need = self.gait.reads_needed()
        try:
            readings = await self._call(self.backend.bus.read_present, [SERVO_IDS[j] for j in need])
        except ServoBusError as e:
            self._log(f"bus: {e}")
            readings = {}
        present = {j: float(readings[SERVO_IDS[j]].position) for j in need if SERVO_IDS[j] in readings}
        self._present = present
        health = self.backend.health()
        if health != "ok" and self.gait.stage is not Stage.HALT:
            self.gait.halt()
            self._log(f"bus health {health}: halted")
        if health == "torque_off" and not self._torque_off:
            # also after a "stand" halt or a user's stop: a fault on a second leg still torques off
            await self._call(self.backend.bus.set_torque, False, None)
            self._torque_off = True
            self._log("bus health torque_off: torque off")
        elif health == "ok":
            self._torque_off = False
        was_walking = self.gait.stage is Stage.WALK
        out = self.gait.step(t, present)
        if not was_walking and self.gait.stage is Stage.WALK:
            self._first_cycle = self.gait.cycle_index
        goals = {SERVO_IDS[j]: int(round(g)) for j, g in enumerate(out.goals)}
        await self._call(self.backend.bus.sync_write_goals, goals)
        if self.is_sim:
            gt = self.backend.sim.ground_truth()
            if out.sample is not None:
                self._cycle_truth.append(gt)
        else:
            gt = None
        if out.cycle is not None:
            await self._on_cycle(out.cycle, t, gt)
        self._publish(t, gt)
        for hook in self._tick_hooks:
            hook(TickEvent(t, out, gt))

    async def _on_cycle(self, cycle: GaitCycle, t: float, gt: Any) -> None:
        predicted = None
        # The first cycle from a standstill is a transient (the stride starts from the neutral
        # stance), unlike the straight steady-state cycles the SVM is trained on: not classified.
        first = cycle.index == self._first_cycle
        if self._classify_next and self.terrain_model is not None and not first:
            try:
                self.window.push(cycle_features(cycle, self.settings.terrain.resample_hz))
                predicted = await self._call(self.terrain_model.predict_one, self.window.combined())
            except FeatureError as e:
                self._log(f"features: {e}")
        self.tactile.update(predicted)
        decision = self.switch.update(self._quality, self.tactile)
        if decision.switched and self.controller == "fused":
            self.switches += 1
            self._log(f"switch to {decision.active.value}: {decision.reason}")
        ticks = tuple(self._cycle_truth)
        truth = self._truth_of_cycle()
        pose = self.backend.sim.pose() if self.is_sim else None
        row = CycleRow(
            index=cycle.index,
            t=t,
            predicted=self.tactile.terrain.value,
            true_class=truth[0] if truth else None,
            true_sub_terrain=truth[1] if truth else None,
            all_on_road=truth[2] if truth else None,
            image_quality=float(self._quality),
            active_controller=self.active_controller(),
            steering_v=self._steer[0],
            steering_omega=self._steer[1],
            classified=predicted is not None,
            x=None if pose is None else pose[0],
            y=None if pose is None else pose[1],
            heading_deg=None if pose is None else math.degrees(pose[2]),
            lateral_m=None if gt is None else gt.lateral_m,
            heading_error_deg=None if gt is None else math.degrees(gt.heading_error),
        )
        self.rows.append(row)
        session = self.learning
        if self.mode == "learning" and session is not None and self._classify_next and not first and cycle.index > self._learning_from:
            meta = {"drive": session.plan.drive, "true_class": row.true_class, "true_sub_terrain": row.true_sub_terrain}
            try:  # an fsync'ed line: off the event loop when live
                if await self._call(session.record, cycle, meta):
                    self._log(f"learning: {session.wizard.message}")
            except (OSError, ValueError) as e:  # a full disk, a cycle that will not encode: stop, keep what was written
                self._log(f"learning: cannot write the cycle ({e}); cancelled")
                session.cancel()
                self.mode = "idle"
        if pose is not None:
            self._track.append(TrackPoint(t, pose[0], pose[1], row.predicted, row.true_class, row.active_controller))
        for hook in self._cycle_hooks:
            hook(CycleEvent(cycle, row, ticks, self._classify_next and not first))

    def _truth_of_cycle(self) -> tuple[str, str, bool] | None:
        ticks, self._cycle_truth = self._cycle_truth, []
        return summarise_truth(ticks) if ticks else None

    def active_controller(self) -> str:
        if self.controller == "fused":
            return self.switch.active.value
        return self.controller

    def _command_for_next_cycle(self) -> tuple[float, float]:
        """(speed, turn) for the next gait cycle: the robot walks at a constant speed (§4.2.2) and
        the active controller gives the turn rate (visual: ω of §4.3.3, 0 when no path is seen;
        tactile: θ̇ of Eq. 4.3 times the gait's full turn rate, control/tactile.py)."""
        speed = self.settings.gait.default_speed_m_s
        if self.active_controller() == ActiveController.VISUAL.value:
            return speed, self._visual_turn()
        self._visual_omegas = []
        return speed, turn_rate(self.tactile.action, self.limits()[1])

    def _visual_turn(self) -> float:
        """The mean ω of the frames seen during the last cycle: one gait cycle turns ~2.5 s on one
        command, which a single frame (a shadow edge, a bush) should not set alone."""
        omegas, self._visual_omegas = self._visual_omegas, []
        return float(np.mean(omegas)) if omegas else self._visual[1]

    def _command_cycle(self, speed: float, turn: float) -> None:
        """Command the next gait cycle through the §4.2.3 alternation (it says whether to classify)."""
        cmd = self.scheduler.next(turn)
        self._classify_next = cmd.classify
        self._steer = (speed, cmd.turn_rad_s)
        self.gait.command(speed, cmd.turn_rad_s)

    def _teleop_command(self, t: float) -> tuple[float, float]:
        """The teleop (speed, turn), or (0, 0) once ``service.deadman_s`` has passed without a command."""
        v, w, t_cmd = self._teleop
        return (0.0, 0.0) if t - t_cmd > self.settings.service.deadman_s else (v, w)

    async def _vision_loop(self) -> None:
        clock = self.clock
        period = 1.0 / self.settings.camera.fps
        k = math.ceil(clock.now() / period - 1e-9)
        meter = self._meters["vision"]
        try:
            while not self._done():
                await clock.sleep_until(k * period)
                if self._done():
                    break
                meter.tick(clock.now(), 0.0 if clock.lockstep else clock.now() - k * period)
                await self._vision_tick(clock.now())
                k = _next_tick(k, period, clock)
        finally:
            clock.unregister()

    async def _vision_tick(self, t: float) -> None:
        cam = self.backend.camera
        if self.is_sim:
            qpos, ts = self.backend.sim.state_copy()
            frame = await self._call(cam.render, qpos, ts)
        else:
            frame = cam.latest()
        if frame is None or (t - frame.t) > self.settings.camera.timeout_s:
            self._quality = 0.0
            self._visual = (0.0, 0.0)
            self._visual_omegas.append(0.0)
            self._frame = None if frame is None else frame
        else:
            if self.vision.theta_deg is None and self.settings.vision.method == "intrinsic":
                theta = await self._call(self.vision.calibrate, [frame.rgb])
                self._log(f"θ calibrated on the first frame: {theta:.1f} deg")
            res = await self._call(self.vision.process, frame.rgb)
            self._frame = frame
            self._quality = res.quality
            self._visual = (res.v, res.omega)
            self._visual_omegas.append(res.omega)
            invariant = None
            if res.method == "intrinsic" and self.vision.theta_deg is not None:
                invariant = await self._call(self.vision.detector().equalised, frame.rgb)
            self._vision_view = VisionView(
                frame_index=frame.index,
                t=frame.t,
                mask=res.mask,
                invariant=invariant,
                path_rows=res.path.rows,
                path_centers=res.path.centers,
                omega=res.omega,
                v=res.v,
                quality=res.quality,
                method=res.method,
            )
        decision = self.switch.update(self._quality, self.tactile)
        if decision.switched and self.controller == "fused":
            self.switches += 1
            self._log(f"switch to {decision.active.value}: {decision.reason}")

    async def _scenario_loop(self) -> None:
        clock = self.clock
        try:
            for ev in self._scenario:
                await clock.sleep_until(ev.at_s)
                if self._done():
                    break
                ev.apply(self)
                self._apply_commands()
        finally:
            clock.unregister()

    # -- publication -------------------------------------------------------------------------------
    def _log(self, msg: str) -> None:
        self._events.append(f"{self.clock.now():8.2f} {msg}")

    def _track_view(self) -> tuple[TrackPoint, ...]:
        if len(self._track_tuple) != len(self._track) or (self._track and self._track_tuple[-1] is not self._track[-1]):
            self._track_tuple = tuple(self._track)
        return self._track_tuple

    def _publish(self, t: float, gt: Any = None) -> None:
        goals = self.gait.goals
        ticks = goals.copy()
        for j, v in self._present.items():
            ticks[j] = v
        phase = self.gait.phase
        pose = None
        if self.is_sim:
            pose = self.backend.sim.pose()
        self._snapshot = Snapshot(
            t=t,
            wall=time.time(),
            backend=self.backend.kind,
            world=None if self.world is None else self.world.name,
            mode=self.mode,
            controller=self.controller,
            running=self.gait.stage is Stage.WALK,
            active_controller=self.active_controller(),
            terrain=self.tactile.terrain.value,
            true_terrain=None if gt is None else gt.terrain_class,
            true_sub_terrain=None if gt is None else gt.sub_terrain,
            image_quality=float(self._quality),
            steering=self._steer,
            visual_steering=self._visual,
            tactile_steering=turn_rate(self.tactile.action, self.limits()[1]),
            pose=pose,
            gait_cycle=self.gait.cycle_index,
            phase=None if phase is None else PHASES[phase],
            joint_angles=ticks_to_angles(ticks),
            frame=self._frame,
            vision=self._vision_view,
            loops={k: m.stats() for k, m in self._meters.items()},
            track=self._track_view(),
            faults=self.backend.faults(),
            bus_health=self.backend.health(),
            e_threshold=self.gait.e_threshold,
            events=tuple(self._events),
            learning=None if self.learning is None else self.learning.view(),
        )


def _next_tick(k: int, period: float, clock: Clock) -> int:
    """The next tick index; live, a loop that fell behind skips the ticks it missed (counted as
    overruns by its meter) instead of running late forever."""
    k += 1
    if not clock.lockstep:
        k = max(k, math.floor(clock.now() / period) + 1)
    return k


def load_terrain_model(path: str | Path | None) -> Any:
    """The terrain model at ``path`` (None: the shipped one, if present); TerrainModelError
    (a ValueError naming the file) for a foreign, corrupt or other-version file."""
    from server.terrain.dataset import load_model

    if path is None:
        if not DEFAULT_TERRAIN_MODEL.exists():
            return None
        path = DEFAULT_TERRAIN_MODEL
    return load_model(path)
