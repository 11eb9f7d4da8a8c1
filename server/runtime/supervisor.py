"""The runtime: one asyncio supervisor for the gait, vision, classification and fusion loops.

:class:`Runtime` is what the REST API, the dashboard, the experiments and the CLI hold
(server/runtime/interface.py types it). Its loops and ticks are :class:`server.runtime.loops.Loops`;
here are its construction (simulator or real robot) and its commands.

Commands (start, stop, mode, teleop, ...) may come from any thread; they are validated at once
(ValueError naming the field, nothing changed) and applied at the start of the next gait tick
(server/runtime/commands.py). ``stop`` halts the gait on that tick.

Hooks (``add_tick_hook``, ``add_cycle_hook``) see each gait tick and each finished cycle with its
ground truth; a driver (``set_driver``) gives the next cycle's (speed, turn) in autonomous mode in
place of the controllers, through the same §4.2.3 alternation. `hexroad sim walk` and `terrain
collect` run the runtime in lockstep this way: it is the only gait loop.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from control.escape import BorderEscape
from control.fusion import Controller
from control.tactile import StepScheduler, TactileController
from server.config.settings import ConfigError, Settings
from server.learning.session import LearningSession
from server.robot.interfaces import CameraFault
from server.robot.sim.world import World
from server.runtime.clock import Clock, LiveClock, LockstepClock
from server.runtime.commands import finite
from server.runtime.loops import Loops
from server.runtime.rows import CycleEvent, TickEvent
from server.runtime.snapshot import Mode
from server.terrain.dataset import load_terrain_model, model_info
from server.vision.facade import Vision


class Runtime(Loops):
    """The supervisor. Make one with ``for_sim`` or ``for_serial`` (or around any backend), then ``await run()``."""

    # -- construction ----------------------------------------------------------------------------
    @classmethod
    def for_sim(
        cls,
        world: str | Path | World,
        settings: Settings | None = None,
        *,
        lockstep: bool = False,
        seed: int | None = None,
        terrain_model: str | Path | None = None,
        start: tuple[float, float, float] | None = None,
        camera: bool = True,
    ) -> Runtime:
        """The simulated robot in ``world`` (a shipped name, a TOML file or a World), live or in lockstep.

        ``camera=False`` renders nothing (blind tactile experiments run several times faster)."""
        from server.robot.sim.backend import SimBackend, sim_settings

        settings = sim_settings(settings)
        backend = SimBackend.open(world, settings, seed=seed, start=start, camera=camera)
        clock: Clock = (
            LockstepClock(backend.advance_to, start=backend.time)
            if lockstep
            else LiveClock(offset=backend.time, elastic=True)
        )
        model = load_terrain_model(terrain_model)
        info = model_info(model, terrain_model)
        return cls(backend, settings, clock, world=backend.world, terrain_model=model, terrain_model_info=info)

    @classmethod
    def for_serial(
        cls,
        port: str | None,
        settings: Settings | None = None,
        camera: str | int | None = None,
        *,
        terrain_model: str | None = None,
    ) -> Runtime:
        """The real robot (or ``hexroad sim bus``'s pty) on the servo bus at ``port``: live clock.

        Without a camera the tactile controller steers: image quality is 0 for good (§4.4.1), and the
        fused switch, which starts on the visual controller and hears of image quality only from the
        vision loop (not run without a camera), would otherwise wait for a frame that never comes.
        """
        from server.robot.hardware import HardwareBackend

        settings = settings or Settings()
        model = load_terrain_model(terrain_model)
        backend = HardwareBackend.open(settings, port, camera)
        try:
            rt = cls(
                backend, settings, LiveClock(), terrain_model=model, terrain_model_info=model_info(model, terrain_model)
            )
            if backend.camera is None:
                rt.set_controller(Controller.TACTILE)
            return rt
        except BaseException:
            backend.close()
            raise

    @property
    def is_sim(self) -> bool:
        return self.backend.sim_controls is not None

    @property
    def learning(self) -> LearningSession | None:
        """The learning wizard's session (§4.4.4), if one was started."""
        return self.wizard.session

    # -- commands (any thread) ---------------------------------------------------------------------
    def start(self) -> None:
        """Follow the road: from idle or teleop autonomous mode is taken; learning keeps learning."""

        def apply() -> None:
            if self.mode in (Mode.IDLE, Mode.TELEOP):
                self.mode = Mode.AUTONOMOUS
            self.gait.resume()
            self.log(f"start ({self.mode}, {self.controller})")

        self.commands.submit(apply)

    def stop(self) -> None:
        """Halt the gait at the next tick (goals frozen), and go idle."""

        def apply() -> None:
            self.gait.halt()
            self.mode = Mode.IDLE
            self.teleop_cmd = (0.0, 0.0, -math.inf)
            self.log("stop")

        self.commands.submit(apply)

    def set_mode(self, mode: str) -> None:
        if mode not in tuple(Mode):
            raise ValueError(f"mode: must be one of {', '.join(Mode)}, got {mode!r}")
        if mode == Mode.LEARNING and (self.learning is None or self.learning.wizard.finished):
            raise ValueError("mode: learning needs a wizard session: start one with POST /api/learning/start")

        def apply() -> None:
            self.mode = mode
            if mode != Mode.IDLE:
                self.gait.resume()
            self.log(f"mode {mode}")

        self.commands.submit(apply)

    def set_controller(self, controller: str) -> None:
        if controller not in tuple(Controller):
            raise ValueError(f"controller: must be one of {', '.join(Controller)}, got {controller!r}")

        def apply() -> None:
            self.controller = controller
            self.switch.reset()
            self.log(f"controller {controller}")

        self.commands.submit(apply)

    def teleop(self, speed_m_s: float, turn_rad_s: float) -> None:
        """Drive by hand; the command lapses after ``service.deadman_s`` without a new one."""
        vmax, wmax = self.limits()
        for name, v, lim in (("speed", speed_m_s, vmax), ("turn_rate", turn_rad_s, wmax)):
            if abs(finite(name, v)) > lim + 1e-9:
                raise ValueError(f"{name}: {v} is beyond the gait's limit ±{lim:.3f}")

        def apply() -> None:
            self.teleop_cmd = (float(speed_m_s), float(turn_rad_s), self.clock.now())
            if self.mode == Mode.LEARNING:  # the manual drive of the wizard: it decides when to walk
                return
            if self.mode != Mode.TELEOP:
                self.mode = Mode.TELEOP
            self.gait.resume()

        self.commands.submit(apply)

    def get_params(self) -> dict[str, Any]:
        return self.settings.model_dump()

    def set_params(self, changes: dict[str, Any]) -> dict[str, Any]:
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
        fusion = new.fusion.params()

        def apply() -> None:
            self.settings = new
            if tactile_changed:  # a new control law starts with an empty history
                self.tactile = TactileController(new.tactile.params())
                self.escape = BorderEscape(new.tactile.params().escape())
                self.scheduler = StepScheduler(new.tactile.turn_threshold_rad_s)
            self.switch.params = fusion
            self.vision = Vision(new.vision, new.quality, theta_deg=new.vision.theta_deg or self.vision.theta_deg)
            self.log(f"params changed: {', '.join(changes)}")

        self.commands.submit(apply)
        return new.model_dump()

    def load_terrain_model(self, path: str | Path | None) -> None:
        """Classify with the model at ``path``; None: the shipped one (back from a learnt or loaded one)."""
        model = load_terrain_model(path)
        if model is None:
            raise ValueError("terrain model: this installation ships none (server/models/terrain_default.skops)")
        info = model_info(model, path)

        def apply() -> None:
            self.terrain_model = model
            self.terrain_model_info = info
            self.window.clear()
            self.log(f"terrain model {path or 'shipped'}")

        self.commands.submit(apply)

    # -- the learning wizard (§4.4.4; server/runtime/wizard.py) ------------------------------------
    def start_learning(
        self,
        terrains: list[str],
        cycles: int | None = None,
        drive: str | None = None,
        out: str | Path | None = None,
        validate: int | None = None,
        extend: str | Path | None = None,
        merge: list[str | Path] | None = None,
    ) -> dict[str, Any]:
        """Start a wizard session: mode learning, the robot stands until it is placed on the first terrain."""
        return self.wizard.start(terrains, cycles, drive, out, validate, extend, merge)

    def learning_action(self, action: str, confirm: bool = False) -> dict[str, Any]:
        """The user's step in the wizard (placed, place, repeat, more, next, train, accept, cancel)."""
        return self.wizard.action(action, confirm)

    # -- the simulator's hand (server/robot/interfaces.py SimControls) ------------------------------
    def need_sim(self, what: str) -> None:
        if self.backend.sim_controls is None:
            raise ValueError(f"{what}: only in the simulator")

    def inject_fault(self, kind: str | None, seconds: float | None = None) -> None:
        """Sim camera fault (lens_covered, darkness, overexposure, no_frames), None clears it."""
        self.need_sim("fault")
        if kind is not None and kind not in tuple(CameraFault):
            raise ValueError(f"fault: must be one of {', '.join(CameraFault)} or null, got {kind!r}")
        if seconds is not None and not (isinstance(seconds, (int, float)) and seconds > 0 and math.isfinite(seconds)):
            raise ValueError(f"seconds: must be a positive number, got {seconds!r}")
        if self.backend.camera is None:
            raise ValueError("fault: this run has no camera")
        controls = self.backend.sim_controls
        assert controls is not None

        def apply() -> None:
            controls.set_camera_fault(kind)
            self.fault_until = None if seconds is None or kind is None else self.clock.now() + seconds
            self.log(f"fault {kind}" + (f" for {seconds} s" if seconds else ""))

        self.commands.submit(apply)

    def push(self, yaw_deg: float) -> None:
        """Turn the simulated robot about its vertical axis by hand (the seed's pushes)."""
        self.need_sim("push")
        if not isinstance(yaw_deg, (int, float)) or not math.isfinite(yaw_deg) or abs(yaw_deg) > 180:
            raise ValueError(f"yaw_deg: must be a number in [-180, 180], got {yaw_deg!r}")
        controls = self.backend.sim_controls
        assert controls is not None

        def apply() -> None:
            controls.push(float(yaw_deg))
            self.log(f"push {yaw_deg:+.0f} deg")

        self.commands.submit(apply)

    def place(self, x: float, y: float, heading_deg: float) -> None:
        """Put the simulated robot at a pose, standing."""
        self.need_sim("place")
        for name, v in (("x", x), ("y", y), ("heading_deg", heading_deg)):
            finite(name, v)
        controls = self.backend.sim_controls
        assert controls is not None
        controls.check_place(x, y)

        def apply() -> None:
            controls.place(float(x), float(y), float(heading_deg))
            self.window.clear()
            self.log(f"placed at ({x:.2f}, {y:.2f}, {heading_deg:.0f} deg)")

        self.commands.submit(apply)

    def close(self) -> None:
        self.closing = True

    def add_tick_hook(self, fn: Callable[[TickEvent], None]) -> None:
        """Call ``fn`` after every gait tick, its snapshot published (in the gait loop: it must be quick)."""
        self.tick_hooks.append(fn)

    def add_cycle_hook(self, fn: Callable[[CycleEvent], None]) -> None:
        """Call ``fn`` after every finished gait cycle, before the next one is commanded."""
        self.cycle_hooks.append(fn)

    def set_driver(self, fn: Callable[[], tuple[float, float]] | None) -> None:
        """In autonomous mode, ``fn()`` gives (speed, turn) for the next cycle in place of the active
        controller, through the §4.2.3 alternation; asked at every tick between cycles. None: the controllers."""
        self.driver = fn

    def add_scenario_events(self, events: list[Any]) -> None:
        """Timed events (server/experiments/scenario.py Event) run by the scenario loop."""
        self.scenario = sorted(events, key=lambda e: e.at_s)
