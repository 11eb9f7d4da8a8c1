"""The learning wizard in the runtime (§4.4.4, Fig. 4.6): the user's steps, the walk, the recording.

:class:`WizardLink` joins a :class:`server.learning.session.LearningSession` (the wizard's state,
its files, its training) to the runtime's loops: what the gait is commanded while the wizard waits
or walks, which path-search mode vision follows on a terrain, and which cycles are recorded.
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

    def visual_turn(self) -> float: ...


class WizardLink:
    """The runtime's side of a learning session."""

    def __init__(self, rt: WizardHost) -> None:
        self.rt = rt
        self.session: LearningSession | None = None
        self._rng = np.random.default_rng(0)
        self.record_from: float = -1  # cycles up to this index are not recorded (set by placed)

    # -- the user's steps (any thread) ---------------------------------------------------------------
    def start(
        self, terrains: list[str], cycles: int | None = None, drive: str | None = None, out: str | Path | None = None
    ) -> dict[str, Any]:
        """Start a session: mode learning, the robot stands until it is placed on the first terrain."""
        rt = self.rt
        ls = rt.settings.learning
        plan = plan_from(terrains, ls.cycles_per_terrain if cycles is None else cycles, drive or ls.drive)
        world = rt.world.name if rt.world is not None else "real"
        out_dir = Path(out) if out else default_out_dir(ls.out_root, world)
        with rt.commands.lock:
            if self.session is not None and not self.session.wizard.finished:
                state = self.session.wizard.state.value
                raise ValueError(f"learning: a session is running (state {state}); cancel it first")
            class_map = getattr(rt.terrain_model, "class_map", None)
            session = LearningSession(plan, out_dir, world=world, class_map=class_map)
            self.session = session  # the wizard answers at once; the robot follows at the next tick

        def apply() -> None:
            rt.mode = Mode.LEARNING
            rt.gait.resume()
            rt.log(f"learning: {', '.join(plan.terrains)}, {plan.cycles} cycles each, {plan.drive}, into {out_dir}")

        rt.commands.submit(apply)
        return session.view()

    def action(self, action: str) -> dict[str, Any]:
        """placed, place (sim: put the robot on the terrain), repeat, more (another round of the same
        terrain), next, train, cancel. Refused (ValueError naming the state) when it does not fit."""
        rt = self.rt
        s = self.session
        if s is None:
            raise ValueError("learning: no session; start one with POST /api/learning/start")
        if action == "place":
            rt.need_sim("learning place")
            if s.wizard.state is not LearningState.PLACE:
                raise ValueError(f"place: only in state place (state is {s.wizard.state.value})")
            rt.place(*pose_for(rt.world, s.wizard.terrain, s.plan.cycles, self._rng))
        elif action == "placed":
            self.record_from = math.inf  # no cycle counts until the gait loop has seen this
            s.placed()

            def fresh() -> None:  # data start with the next whole cycle on the new terrain
                rt.window.clear()
                rt.first_cycle = rt.gait.cycle_index
                self.record_from = rt.gait.cycle_index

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
        if model is None:
            rt.commands.submit(lambda: rt.log(f"learning: {session.wizard.message}"))
            return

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
            rt.command_cycle(rt.settings.gait.default_speed_m_s, rt.visual_turn())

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
        if (
            rt.mode != Mode.LEARNING
            or session is None
            or not rt.classify_next
            or first
            or cycle.index <= self.record_from
        ):
            return
        meta = {"drive": session.plan.drive, "true_class": row.true_class, "true_sub_terrain": row.true_sub_terrain}
        try:  # an fsync'ed line: off the event loop when live
            if await rt.call(session.record, cycle, meta):
                rt.log(f"learning: {session.wizard.message}")
        except (OSError, ValueError) as e:  # a full disk, a cycle that will not encode: stop, keep what was written
            rt.log(f"learning: cannot write the cycle ({e}); cancelled")
            session.cancel()
            rt.mode = Mode.IDLE
