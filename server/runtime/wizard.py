"""The learning wizard in the runtime (§4.4.4, Fig. 4.6): the user's steps, the walk, the recording.

:class:`WizardLink` joins a :class:`server.learning.session.LearningSession` (the wizard's state,
its files, its training) to the runtime's loops: what the gait is commanded while the wizard waits
or walks, which path-search mode vision follows on a terrain, and which cycles are recorded.

The validation walk is walked as the runtime walks when it classifies (§4.2.3): in the
semi-autonomous drive, the cycle after every classified one gets ``learning.validation_turn_rad_s``
added to the visual following's turn, left, right, right, left, ..., so the step scheduler
(control.tactile.StepScheduler) walks a turning step (not recorded) and then a straight,
classified one, which starts from a turned stance as the runtime's do (server/terrain/collect.py
does the same for ``terrain collect``). The manual drive records what the user walks.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from control.gait.tripod import TripodGait
from control.learning import LearningState, plan_from
from perception.records import GaitCycle
from perception.terrain.features import CycleWindow
from server.config.settings import Settings
from server.learning.session import LEARNING_ACTIONS, LearningSession, default_out_dir, pose_for
from server.learning.sources import earlier_data
from server.runtime.commands import CommandQueue
from server.runtime.rows import CycleRow
from server.runtime.snapshot import Mode
from server.terrain.dataset import model_info


class WizardHost(Protocol):
    """What of the runtime the wizard drives (server.runtime.supervisor.Runtime has it)."""

    settings: Settings
    world: Any
    terrain_model: Any
    terrain_model_info: dict | None
    commands: CommandQueue
    mode: str
    gait: TripodGait
    window: CycleWindow
    first_cycle: int
    steer: tuple[float, float]
    classify_next: bool

    def log(self, msg: str) -> None: ...

    async def call(self, fn: Callable[..., Any], *args: Any) -> Any: ...

    def need_sim(self, what: str) -> None: ...

    def place(self, x: float, y: float, heading_deg: float) -> None: ...

    def teleop_command(self, t: float) -> tuple[float, float]: ...

    def command_cycle(self, speed: float, turn: float) -> None: ...

    def visual_command(self) -> tuple[float, float]: ...


class WizardLink:
    """The runtime's side of a learning session."""

    def __init__(self, rt: WizardHost) -> None:
        self.rt = rt
        self.session: LearningSession | None = None
        self._rng = np.random.default_rng(0)
        self.record_from: float = -1  # cycles up to this index are not recorded (set by placed)
        self._turns = 0  # validation walk: turning steps asked for so far (their sign: + - - + ...)
        self._prev_turn = 0.0  # the turn of the last finished cycle (recorded as after_turn_rad_s)

    # -- the user's steps (any thread) ---------------------------------------------------------------
    def start(
        self,
        terrains: list[str],
        cycles: int | None = None,
        drive: str | None = None,
        out: str | Path | None = None,
        validate: int | None = None,
        extend: str | Path | None = None,
        merge: list[str | Path] | None = None,
    ) -> dict[str, Any]:
        """Start a session: mode learning, the robot stands until it is placed on the first terrain.
        ``validate``: cycles per terrain of the validation walk (None: learning.validation_cycles; 0: none).
        ``extend``: an earlier session's directory whose kept rounds count (its new rounds go there
        unless ``out``); ``merge``: datasets trained on too (server/learning/sources.py)."""
        rt = self.rt
        ls = rt.settings.learning
        plan = plan_from(
            terrains,
            ls.cycles_per_terrain if cycles is None else cycles,
            drive or ls.drive,
            ls.validation_cycles if validate is None else validate,
        )
        world = rt.world.name if rt.world is not None else "real"
        earlier = earlier_data(extend, merge)
        out_dir = Path(out) if out else Path(extend) if extend else default_out_dir(ls.out_root, world)
        with rt.commands.lock:
            if self.session is not None and not self.session.wizard.finished:
                state = self.session.wizard.state.value
                raise ValueError(f"learning: a session is running (state {state}); cancel it first")
            class_map = getattr(rt.terrain_model, "class_map", None)
            session = LearningSession(plan, out_dir, world=world, class_map=class_map, earlier=earlier)
            self.session = session  # the wizard answers at once; the robot follows at the next tick

        def apply() -> None:
            rt.mode = Mode.LEARNING
            rt.gait.resume()
            rt.log(
                f"learning: {', '.join(plan.terrains)}, {plan.cycles} cycles each"
                f" (validation walk {plan.validate}), {plan.drive}, into {out_dir}"
            )

        rt.commands.submit(apply)
        return session.view()

    def action(self, action: str, confirm: bool = False) -> dict[str, Any]:
        """placed, place (sim: put the robot on the terrain), repeat, more (another round of the same
        terrain), next, train, accept (load the reviewed model; ``confirm`` below the minimum
        validation accuracy), cancel. Refused (ValueError naming the state) when it does not fit."""
        rt = self.rt
        s = self.session
        if s is None:
            raise ValueError("learning: no session; start one with POST /api/learning/start")
        if action == "place":
            rt.need_sim("learning place")
            if s.wizard.state is not LearningState.PLACE:
                raise ValueError(f"place: only in state place (state is {s.wizard.state.value})")
            walk = s.wizard.round_cycles * (2 if s.wizard.validating else 1)  # with its turning steps
            rt.place(*pose_for(rt.world, s.wizard.terrain, walk, self._rng))
        elif action == "placed":
            self.record_from = math.inf  # no cycle counts until the gait loop has seen this
            s.placed()

            def fresh() -> None:  # data start with the next whole cycle on the new terrain
                rt.gait.resume()  # after a fault's halt (interrupt): the robot was placed again
                rt.window.clear()
                rt.first_cycle = rt.gait.cycle_index
                self.record_from = rt.gait.cycle_index
                self._turns = 0  # each round's turning steps + - - + ... sum to no heading change

            rt.commands.submit(fresh)
        elif action == "repeat":
            s.repeat()
        elif action == "more":
            s.more()
        elif action == "next":
            s.next()
        elif action == "train":
            s.start_training()
            threading.Thread(target=self._train, args=(s,), name="hexroad-learning-train", daemon=True).start()
        elif action == "accept":
            model = s.accept(confirm)
            self._load(s, model)
        elif action == "cancel":
            s.cancel()

            def idle() -> None:
                if rt.mode == Mode.LEARNING:
                    rt.mode = Mode.IDLE
                rt.log("learning cancelled")

            rt.commands.submit(idle)
        else:
            raise ValueError(f"action: must be one of {', '.join(LEARNING_ACTIONS)}, got {action!r}")
        return s.view()

    def _train(self, session: LearningSession) -> None:
        rt = self.rt
        model = session.train_blocking(rt.settings)
        if model is None or not session.wizard.finished:  # failed, or waiting in review to be accepted
            rt.commands.submit(lambda: rt.log(f"learning: {session.wizard.message}"))
            return
        self._load(session, model)

    def _load(self, session: LearningSession, model: Any) -> None:
        rt = self.rt

        def apply() -> None:
            rt.terrain_model = model
            rt.terrain_model_info = model_info(model, session.result.get("model"), learned=True)
            rt.window.clear()
            if rt.mode == Mode.LEARNING:
                rt.mode = Mode.IDLE
            rt.log(f"learning: {session.wizard.message}")

        rt.commands.submit(apply)

    # -- the gait loop's side ------------------------------------------------------------------------
    def command(self, t: float) -> None:
        """The gait command in learning mode: stand while the wizard waits for the user; while it
        collects, walk by teleop (manual) or by the visual following in the terrain's search mode."""
        rt = self.rt
        s = self.session
        if s is None or not s.walking:
            rt.steer = (0.0, 0.0)
            rt.gait.command(0.0, 0.0)  # ends the cycle in progress, then stands
        elif s.plan.drive == "manual":
            rt.steer = rt.teleop_command(t)
            if rt.gait.phase is None:  # only straight cycles are recorded (§4.2.3)
                rt.classify_next = abs(rt.steer[1]) <= rt.settings.tactile.turn_threshold_rad_s
            rt.gait.command(*rt.steer)
        elif rt.gait.phase is None:
            turn = rt.visual_command()[1]
            amp = rt.settings.learning.validation_turn_rad_s
            if s.wizard.validating and amp > 0 and rt.classify_next:  # after a classified cycle: a turning step
                turn += amp * (1.0 if self._turns % 4 in (0, 3) else -1.0)
                self._turns += 1
            rt.command_cycle(rt.settings.gait.default_speed_m_s, turn)

    def fault(self, reason: str) -> None:
        """The backend reports a fault (its health is not "ok"; the gait is halted): a round being
        collected is interrupted and set aside, and the user is asked to place the robot again."""
        s = self.session
        if s is not None and s.interrupt(reason):
            self.rt.log(f"learning: {s.wizard.message}")

    def search_mode(self) -> str | None:
        """The path-search mode vision follows: the learnt terrain's while the semi-autonomous
        wizard walks (server/learning/session.py), else None (the road, as set)."""
        s = self.session
        if self.rt.mode != Mode.LEARNING or s is None or s.plan.drive != "semi-autonomous" or not s.walking:
            return None
        return s.search_modes[s.wizard.terrain]

    async def record(self, cycle: GaitCycle, row: CycleRow, first: bool) -> None:
        """Record a finished cycle into the session's round if the wizard is collecting it."""
        rt = self.rt
        session = self.session
        after_turn, self._prev_turn = self._prev_turn, cycle.turn_rad_s
        if (
            rt.mode != Mode.LEARNING
            or session is None
            or not rt.classify_next
            or first
            or cycle.index <= self.record_from
        ):
            return
        meta = {
            "drive": session.plan.drive,
            "phase": session.wizard.phase,
            "after_turn_rad_s": round(after_turn, 4),
            "true_class": row.true_class,
            "true_sub_terrain": row.true_sub_terrain,
            "lateral_m": row.lateral_m,
            "heading_error_deg": None if row.heading_error_deg is None else round(row.heading_error_deg, 2),
        }
        try:  # an fsync'ed line: off the event loop when live
            if await rt.call(session.record, cycle, meta):
                rt.log(f"learning: {session.wizard.message}")
        except (OSError, ValueError) as e:  # a full disk, a cycle that will not encode: stop, keep what was written
            rt.log(f"learning: cannot write the cycle ({e}); cancelled")
            session.cancel()
            rt.mode = Mode.IDLE
