"""The learning wizard (§4.4.4, Fig. 4.6): collect gait cycles on every terrain, then train.

"The robot crawls the specified number of steps on the given terrain while controlled by the
selected mode. A user is then asked if the data collection for the terrain should be repeated or
it can continue with a new terrain. When a new terrain is selected, the robot has to be manually
placed on the new terrain. Gathering can then continue. After data for all terrains are collected,
the SVM model is trained."

:class:`LearningWizard` is that flow as a state machine, pure (no files, no robot): the runtime
asks it what to do each gait cycle and tells it what the user and the recorder did. States::

    place ──placed()──> collect ──(cycles recorded)──> ask ──next()──> place (next terrain)
      ^                                                 │  └─next() on the last──> ready ──train()──> training
      └───────────────repeat() | more()─────────────────┘                                 │
                                                                  done <──trained(ok)──────┤
                                                                  failed <──trained(error)─┘ (train() again)
    any state ──cancel()──> cancelled

With validation rounds (``plan.validate`` > 0, beyond the seed's flow), the last terrain's
``next()`` starts the **validation walk** instead of ``ready``: the same place -> collect -> ask
rounds once more per terrain, ``phase`` "validate", from another place and walked as the runtime
walks when it classifies (turning steps alternating with straight ones, §4.2.3); the kernel is
chosen on them and training ends in ``review``: the model is only loaded by ``accept()``, and one
whose validation accuracy is below the minimum only by ``accept(confirm=True)``::

    ask (last terrain) ──next()──> place (validate, first terrain) ... ask (validate, last) ──next()──> ready
    training ──trained(ok)──> review ──accept()──> done (loaded)    review ──cancel()──> cancelled (not loaded)

``repeat()`` throws away the round just collected (the recorder keeps its file aside, nothing is
deleted) and asks for the robot to be placed on the same terrain again; ``more()`` keeps it and
asks for another round of the same terrain from another place (beyond the seed's flow: one walk's
cycles are alike, and a model of one walk per terrain scores far lower on new walks than its
cross-validation says, docs/learning.md). Drives (§4.4.4): ``manual``
(the user steers, teleop) or ``semi-autonomous`` (the visual road following of §4.3.3 leads, in
the path-search mode that keeps the robot on the terrain being learnt: :func:`search_mode_for`).
Only straight cycles are recorded (the SVM is trained on straight steps, §4.2.3); the runtime says
which ones were.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum

from perception.terrain.classes import ClassMap, TerrainClass

DRIVES: tuple[str, ...] = ("semi-autonomous", "manual")


class LearningError(ValueError):
    """A wizard request that does not fit its state or plan; the message says what is wrong."""


class LearningState(StrEnum):
    PLACE = "place"
    COLLECT = "collect"
    ASK = "ask"
    READY = "ready"
    TRAINING = "training"
    REVIEW = "review"
    DONE = "done"
    FAILED = "failed"
    CANCELLED = "cancelled"


#: The user's steps the wizard takes in each state (the others are refused); "place" is the simulator's.
ACTIONS_IN_STATE: dict[LearningState, tuple[str, ...]] = {
    LearningState.PLACE: ("place", "placed", "cancel"),
    LearningState.COLLECT: ("cancel",),
    LearningState.ASK: ("repeat", "more", "next", "cancel"),
    LearningState.READY: ("train", "cancel"),
    LearningState.TRAINING: (),
    LearningState.REVIEW: ("accept", "cancel"),
    LearningState.DONE: (),
    LearningState.FAILED: ("train", "cancel"),
    LearningState.CANCELLED: (),
}


@dataclass(frozen=True)
class LearningPlan:
    """What to learn: sub-terrain labels in the order they are walked, cycles per terrain, drive,
    and the cycles per terrain of the validation walk (0: none, the seed's flow)."""

    terrains: tuple[str, ...]
    cycles: int
    drive: str = "semi-autonomous"
    validate: int = 0

    def __post_init__(self) -> None:
        terrains = tuple(self.terrains)
        object.__setattr__(self, "terrains", terrains)
        if len(terrains) < 2:
            raise LearningError(f"terrains: need at least 2 sub-terrains to tell apart, got {list(terrains)}")
        for t in terrains:
            parts = t.split("-") if isinstance(t, str) else []
            if not isinstance(t, str) or not t.strip() or len(parts) > 2 or not all(p.strip() for p in parts):
                raise LearningError(f"terrains: {t!r} is neither 'terrain' nor 'left-right' (Table 5.1 naming)")
            if not re.fullmatch(r"[A-Za-z0-9_.+]+(-[A-Za-z0-9_.+]+)?", t):
                raise LearningError(
                    f"terrains: {t!r}: use letters, digits and _ . + in a terrain's name (it names the dataset files)"
                )
        dup = sorted({t for t in terrains if terrains.count(t) > 1})
        if dup:
            raise LearningError(f"terrains: {', '.join(dup)} listed twice")
        if not isinstance(self.cycles, int) or isinstance(self.cycles, bool) or self.cycles < 1:
            raise LearningError(f"cycles: must be a whole number >= 1, got {self.cycles!r}")
        if self.drive not in DRIVES:
            raise LearningError(f"drive: must be one of {', '.join(DRIVES)}, got {self.drive!r}")
        if not isinstance(self.validate, int) or isinstance(self.validate, bool) or self.validate < 0:
            raise LearningError(f"validate: must be a whole number >= 0 (0: no validation walk), got {self.validate!r}")


def search_mode_for(label: str, class_map: ClassMap | None = None) -> str:
    """The path-search mode (Alg. 4.4) that walks the robot on a sub-terrain (§4.4.4 with §4.3.3):
    On -> ``road``; Off -> ``off_road``; Off_left -> ``left_border`` (left legs off the road);
    Off_right -> ``right_border``."""
    cls = TerrainClass((class_map or ClassMap()).generic(label))
    return {
        TerrainClass.ON: "road",
        TerrainClass.OFF: "off_road",
        TerrainClass.OFF_LEFT: "left_border",
        TerrainClass.OFF_RIGHT: "right_border",
    }[cls]


TRAIN_PHASE, VALIDATE_PHASE = "train", "validate"


@dataclass
class LearningWizard:
    """Fig. 4.6 as a state machine; see the module docstring."""

    plan: LearningPlan
    state: LearningState = LearningState.PLACE
    terrain_index: int = 0
    round: int = 0  # rounds started so far (a repeated terrain starts a new round)
    in_round: int = 0  # cycles recorded in the current round
    collected: dict[str, int] = field(default_factory=dict)  # kept training cycles per terrain
    validated: dict[str, int] = field(default_factory=dict)  # kept validation cycles per terrain
    discarded: int = 0  # cycles thrown away by repeat()
    phase: str = TRAIN_PHASE  # "train" rounds, then (plan.validate > 0) the "validate" walk
    validation_accuracy: float | None = None  # of the trained model on the validation walk
    min_accuracy: float = 0.0  # below it, accept() needs confirm=True
    message: str = ""

    def __post_init__(self) -> None:
        self.collected = dict.fromkeys(self.plan.terrains, 0)
        self.validated = dict.fromkeys(self.plan.terrains, 0) if self.plan.validate else {}
        self.message = self._place_message()

    # -- what the runtime asks ---------------------------------------------------------------------
    @property
    def terrain(self) -> str:
        """The sub-terrain being (or next to be) collected."""
        return self.plan.terrains[min(self.terrain_index, len(self.plan.terrains) - 1)]

    @property
    def walking(self) -> bool:
        """Should the robot walk (collect), or stand and wait for the user?"""
        return self.state is LearningState.COLLECT

    @property
    def validating(self) -> bool:
        """Is this round (being, or next to be, collected) of the validation walk?"""
        return self.phase == VALIDATE_PHASE

    @property
    def round_cycles(self) -> int:
        """Cycles a round of the current phase records."""
        return self.plan.validate if self.validating else self.plan.cycles

    @property
    def finished(self) -> bool:
        return self.state in (LearningState.DONE, LearningState.CANCELLED)

    @property
    def below_minimum(self) -> bool:
        """Is the trained model's validation accuracy below the minimum (accept needs confirm)?"""
        return self.validation_accuracy is not None and self.validation_accuracy < self.min_accuracy

    # -- what the user does ------------------------------------------------------------------------
    def placed(self) -> int:
        """The robot stands on :attr:`terrain`: start a round of collection; returns its number."""
        self._need(LearningState.PLACE, "placed")
        self.round += 1
        self.in_round = 0
        self.state = LearningState.COLLECT
        self.message = self._walk_message()
        return self.round

    def repeat(self) -> int:
        """Throw the round just collected away and collect this terrain again; returns the cycles dropped."""
        self._need(LearningState.ASK, "repeat")
        dropped = self.in_round
        self._kept()[self.terrain] -= dropped
        self.discarded += dropped
        self.in_round = 0
        self.state = LearningState.PLACE
        self.message = f"round discarded ({dropped} cycles kept aside); " + self._place_message()
        return dropped

    def more(self) -> None:
        """Keep the round and collect another one of the same terrain, from another place (in a
        park: another patch of the same grass)."""
        self._need(LearningState.ASK, "more")
        self.in_round = 0
        self.state = LearningState.PLACE
        self.message = f"round kept ({self._kept()[self.terrain]} cycles of {self.terrain}); " + self._place_message()

    def next(self) -> None:
        """Keep the round and go on with the next terrain; after the last, to the validation walk
        (if planned) or to training."""
        self._need(LearningState.ASK, "next")
        self.terrain_index += 1
        self.in_round = 0
        if self.terrain_index < len(self.plan.terrains):
            self.state = LearningState.PLACE
            self.message = self._place_message()
        elif not self.validating and self.plan.validate:
            self.phase, self.terrain_index = VALIDATE_PHASE, 0
            self.state = LearningState.PLACE
            self.message = "training rounds done; now the validation walk. " + self._place_message()
        else:
            self.state = LearningState.READY
            self.message = "all terrains collected: press train to train the SVM" + (
                " (the kernel is chosen on the validation walk)" if self.validating else ""
            )

    def train(self) -> None:
        """Start training (from ready, or again after a failure)."""
        if self.state not in (LearningState.READY, LearningState.FAILED):
            raise LearningError(f"train: only when every terrain is collected (state is {self.state.value})")
        self.state = LearningState.TRAINING
        self.message = "training the SVM: wait"

    def trained(
        self, ok: bool, message: str, *, validation_accuracy: float | None = None, min_accuracy: float = 0.0
    ) -> None:
        """Training ended: ``ok`` with a summary, or failed with the error (the data stays). With a
        validation walk the model waits in review for the user's accept()."""
        self._need(LearningState.TRAINING, "trained")
        if not ok:
            self.state, self.message = LearningState.FAILED, message + "; press train to try again, or cancel"
            return
        self.validation_accuracy, self.min_accuracy = validation_accuracy, min_accuracy
        if not self.plan.validate:
            self.state, self.message = LearningState.DONE, message
            return
        self.state = LearningState.REVIEW
        if self.below_minimum:
            self.message = (
                f"{message}; below the minimum {min_accuracy:.0%}: walk more rounds in a new session, "
                "cancel (not loaded), or accept with confirm to load it anyway"
            )
        else:
            self.message = f"{message}; press accept to load it, or cancel (not loaded)"

    def accept(self, confirm: bool = False) -> None:
        """Load the reviewed model; below the minimum validation accuracy only with ``confirm``."""
        self._need(LearningState.REVIEW, "accept")
        if self.below_minimum and not confirm:
            assert self.validation_accuracy is not None
            raise LearningError(
                f"accept: validation accuracy {self.validation_accuracy:.1%} is below "
                f"learning.min_validation_accuracy {self.min_accuracy:.0%}; confirm to load it anyway"
            )
        self.state = LearningState.DONE
        self.message = "model accepted and loaded" + (" (below the minimum, confirmed)" if self.below_minimum else "")

    def interrupt(self, reason: str) -> int:
        """The round being collected cannot go on (the robot faulted: tipped over, left the world):
        its cycles are dropped as by :meth:`repeat` and the user places the robot again; returns the
        cycles dropped."""
        self._need(LearningState.COLLECT, "interrupt")
        dropped = self.in_round
        self._kept()[self.terrain] -= dropped
        self.discarded += dropped
        self.in_round = 0
        self.state = LearningState.PLACE
        self.message = f"round interrupted: {reason}; its {dropped} cycles are set aside. " + self._place_message()
        return dropped

    def cancel(self) -> None:
        """Stop the wizard; everything recorded stays on disk (in review: the model is not loaded)."""
        if self.state in (LearningState.DONE, LearningState.CANCELLED):
            raise LearningError(f"cancel: the wizard has already ended ({self.state.value})")
        if self.state is LearningState.TRAINING:
            raise LearningError("cancel: training is running; wait for it to end")
        reviewed = self.state is LearningState.REVIEW
        self.state = LearningState.CANCELLED
        self.message = "cancelled; the recorded cycles are kept" + (
            " (the model file too; it is not loaded)" if reviewed else ""
        )

    # -- what the recorder did ---------------------------------------------------------------------
    def recorded(self) -> None:
        """One cycle of :attr:`terrain` was written; after the round's cycles ask the user."""
        self._need(LearningState.COLLECT, "recorded")
        self.in_round += 1
        self._kept()[self.terrain] += 1
        self.message = self._walk_message()
        if self.in_round >= self.round_cycles:
            self.state = LearningState.ASK
            last = self.terrain_index == len(self.plan.terrains) - 1
            then = (
                f"go on to {self.plan.terrains[self.terrain_index + 1]}"
                if not last
                else "go on to training"
                if self.validating or not self.plan.validate
                else "go on to the validation walk"
            )
            walk = "validation " if self.validating else ""
            self.message = (
                f"{self.in_round} {walk}cycles of {self.terrain} collected: press repeat (discard the round), "
                f"more (another round here), or next ({then})"
            )

    def to_dict(self) -> dict:
        return {
            "state": self.state.value,
            "phase": self.phase,
            "terrain": self.terrain,
            "terrain_index": self.terrain_index,
            "terrains": list(self.plan.terrains),
            "cycles": self.plan.cycles,
            "validate_cycles": self.plan.validate,
            "round_cycles": self.round_cycles,
            "drive": self.plan.drive,
            "round": self.round,
            "in_round": self.in_round,
            "collected": dict(self.collected),
            "validated": dict(self.validated),
            "discarded": self.discarded,
            "validation_accuracy": self.validation_accuracy,
            "min_validation_accuracy": self.min_accuracy if self.plan.validate else None,
            "below_minimum": self.below_minimum,
            "message": self.message,
        }

    def _kept(self) -> dict[str, int]:
        return self.validated if self.validating else self.collected

    def _walk_message(self) -> str:
        walk = "validation walk on" if self.validating else "walking on"
        return f"{walk} {self.terrain}: {self.in_round} of {self.round_cycles} cycles; wait"

    def _place_message(self) -> str:
        where = " from another place than its training rounds" if self.validating else ""
        return (
            f"place the robot on {self.terrain} ({self.terrain_index + 1} of {len(self.plan.terrains)}){where}, "
            "facing along the road, then press placed"
        )

    def _need(self, state: LearningState, what: str) -> None:
        if self.state is not state:
            raise LearningError(f"{what}: only in state {state.value} (state is {self.state.value})")


def plan_from(terrains: Sequence[str], cycles: int, drive: str = "semi-autonomous", validate: int = 0) -> LearningPlan:
    """A validated plan (LearningError naming the field otherwise)."""
    if isinstance(terrains, str) or not isinstance(terrains, Sequence):
        raise LearningError(f"terrains: expected a list of sub-terrain labels, got {terrains!r}")
    return LearningPlan(tuple(terrains), cycles, drive, validate)
