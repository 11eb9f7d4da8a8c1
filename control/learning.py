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
    LearningState.DONE: (),
    LearningState.FAILED: ("train", "cancel"),
    LearningState.CANCELLED: (),
}


@dataclass(frozen=True)
class LearningPlan:
    """What to learn: sub-terrain labels in the order they are walked, cycles per terrain, drive."""

    terrains: tuple[str, ...]
    cycles: int
    drive: str = "semi-autonomous"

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


@dataclass
class LearningWizard:
    """Fig. 4.6 as a state machine; see the module docstring."""

    plan: LearningPlan
    state: LearningState = LearningState.PLACE
    terrain_index: int = 0
    round: int = 0  # rounds started so far (a repeated terrain starts a new round)
    in_round: int = 0  # cycles recorded in the current round
    collected: dict[str, int] = field(default_factory=dict)  # kept cycles per terrain
    discarded: int = 0  # cycles thrown away by repeat()
    message: str = ""

    def __post_init__(self) -> None:
        self.collected = dict.fromkeys(self.plan.terrains, 0)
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
    def finished(self) -> bool:
        return self.state in (LearningState.DONE, LearningState.CANCELLED)

    # -- what the user does ------------------------------------------------------------------------
    def placed(self) -> int:
        """The robot stands on :attr:`terrain`: start a round of collection; returns its number."""
        self._need(LearningState.PLACE, "placed")
        self.round += 1
        self.in_round = 0
        self.state = LearningState.COLLECT
        self.message = f"walking on {self.terrain}: 0 of {self.plan.cycles} cycles"
        return self.round

    def repeat(self) -> int:
        """Throw the round just collected away and collect this terrain again; returns the cycles dropped."""
        self._need(LearningState.ASK, "repeat")
        dropped = self.in_round
        self.collected[self.terrain] -= dropped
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
        self.message = f"round kept ({self.collected[self.terrain]} cycles of {self.terrain}); " + self._place_message()

    def next(self) -> None:
        """Keep the round and go on with the next terrain (or to training after the last)."""
        self._need(LearningState.ASK, "next")
        self.terrain_index += 1
        if self.terrain_index >= len(self.plan.terrains):
            self.state = LearningState.READY
            self.message = "all terrains collected: train the model"
        else:
            self.state = LearningState.PLACE
            self.message = self._place_message()

    def train(self) -> None:
        """Start training (from ready, or again after a failure)."""
        if self.state not in (LearningState.READY, LearningState.FAILED):
            raise LearningError(f"train: only when every terrain is collected (state is {self.state.value})")
        self.state = LearningState.TRAINING
        self.message = "training the SVM"

    def trained(self, ok: bool, message: str) -> None:
        """Training ended: ``ok`` with a summary, or failed with the error (the data stays)."""
        self._need(LearningState.TRAINING, "trained")
        self.state = LearningState.DONE if ok else LearningState.FAILED
        self.message = message

    def cancel(self) -> None:
        """Stop the wizard; everything recorded stays on disk."""
        if self.state in (LearningState.DONE, LearningState.CANCELLED):
            raise LearningError(f"cancel: the wizard has already ended ({self.state.value})")
        if self.state is LearningState.TRAINING:
            raise LearningError("cancel: training is running; wait for it to end")
        self.state = LearningState.CANCELLED
        self.message = "cancelled; the recorded cycles are kept"

    # -- what the recorder did ---------------------------------------------------------------------
    def recorded(self) -> None:
        """One straight gait cycle of :attr:`terrain` was written; after ``plan.cycles`` ask the user."""
        self._need(LearningState.COLLECT, "recorded")
        self.in_round += 1
        self.collected[self.terrain] += 1
        self.message = f"walking on {self.terrain}: {self.in_round} of {self.plan.cycles} cycles"
        if self.in_round >= self.plan.cycles:
            self.state = LearningState.ASK
            last = self.terrain_index == len(self.plan.terrains) - 1
            self.message = f"{self.in_round} cycles of {self.terrain} collected: repeat, more, or " + (
                "go on to training" if last else f"go on to {self.plan.terrains[self.terrain_index + 1]}"
            )

    def to_dict(self) -> dict:
        return {
            "state": self.state.value,
            "terrain": self.terrain,
            "terrain_index": self.terrain_index,
            "terrains": list(self.plan.terrains),
            "cycles": self.plan.cycles,
            "drive": self.plan.drive,
            "round": self.round,
            "in_round": self.in_round,
            "collected": dict(self.collected),
            "discarded": self.discarded,
            "message": self.message,
        }

    def _place_message(self) -> str:
        return (
            f"place the robot on {self.terrain} ({self.terrain_index + 1} of {len(self.plan.terrains)}), then confirm"
        )

    def _need(self, state: LearningState, what: str) -> None:
        if self.state is not state:
            raise LearningError(f"{what}: only in state {state.value} (state is {self.state.value})")


def plan_from(terrains: Sequence[str], cycles: int, drive: str = "semi-autonomous") -> LearningPlan:
    """A validated plan (LearningError naming the field otherwise)."""
    if isinstance(terrains, str) or not isinstance(terrains, Sequence):
        raise LearningError(f"terrains: expected a list of sub-terrain labels, got {terrains!r}")
    return LearningPlan(tuple(terrains), cycles, drive)
