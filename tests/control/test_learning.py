"""The learning wizard's flow (§4.4.4, Fig. 4.6) on hand-made sequences of user actions."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from control.learning import LearningError, LearningState, LearningWizard, plan_from, search_mode_for


def _collect(w: LearningWizard, n: int) -> None:
    for _ in range(n):
        w.recorded()


def test_the_whole_flow_with_a_repeated_terrain():
    w = LearningWizard(plan_from(["asphalt", "grass", "grass-asphalt"], cycles=3))
    assert w.state is LearningState.PLACE and w.terrain == "asphalt" and not w.walking
    assert "place the robot on asphalt (1 of 3)" in w.message
    assert w.placed() == 1 and w.walking
    _collect(w, 2)
    assert w.state is LearningState.COLLECT and "2 of 3" in w.message
    w.recorded()
    assert w.state is LearningState.ASK and not w.walking and "go on to grass" in w.message
    w.next()
    assert w.state is LearningState.PLACE and w.terrain == "grass"
    w.placed()
    _collect(w, 3)
    # the grass round was bad: thrown away, the same terrain again
    assert w.repeat() == 3
    assert w.state is LearningState.PLACE and w.terrain == "grass" and w.collected["grass"] == 0 and w.discarded == 3
    assert w.placed() == 3  # a new round
    _collect(w, 3)
    w.next()
    w.placed()
    _collect(w, 3)
    assert "go on to training" in w.message
    w.next()
    assert w.state is LearningState.READY
    assert w.collected == {"asphalt": 3, "grass": 3, "grass-asphalt": 3}
    w.train()
    assert w.state is LearningState.TRAINING
    w.trained(False, "too few cycles")
    assert w.state is LearningState.FAILED and w.message.startswith("too few cycles") and "press train" in w.message
    w.train()  # again, after a failure
    w.trained(True, "model saved")
    assert w.state is LearningState.DONE and w.finished
    d = w.to_dict()
    assert d["state"] == "done" and d["round"] == 4 and d["discarded"] == 3


def test_requests_out_of_turn_are_refused_and_name_the_state():
    w = LearningWizard(plan_from(["asphalt", "grass"], cycles=2))
    with pytest.raises(LearningError, match="recorded: only in state collect"):
        w.recorded()
    with pytest.raises(LearningError, match="next: only in state ask"):
        w.next()
    with pytest.raises(LearningError, match="train: only when every terrain is collected"):
        w.train()
    w.placed()
    with pytest.raises(LearningError, match="placed: only in state place"):
        w.placed()
    w.cancel()
    assert w.state is LearningState.CANCELLED and w.finished
    with pytest.raises(LearningError, match="already ended"):
        w.cancel()


@pytest.mark.parametrize(
    "terrains, cycles, drive, field",
    [
        (["asphalt"], 5, "manual", "terrains: need at least 2"),
        ("asphalt,grass", 5, "manual", "terrains: expected a list"),
        (["asphalt", "a-b-c"], 5, "manual", "'a-b-c' is neither"),
        (["asphalt", ""], 5, "manual", "'' is neither"),
        (["grass", "grass"], 5, "manual", "grass listed twice"),
        (["asphalt", "grass"], 0, "manual", "cycles: must be a whole number"),
        (["asphalt", "grass"], 2.5, "manual", "cycles: must be a whole number"),
        (["asphalt", "grass"], 5, "joystick", "drive: must be one of"),
    ],
)
def test_bad_plans_name_the_field(terrains, cycles, drive, field):
    with pytest.raises(LearningError, match=field):
        plan_from(terrains, cycles, drive)


def test_search_mode_keeps_the_robot_on_the_terrain_being_learnt():
    # Table 5.1 naming: "<left legs>-<right legs>"; asphalt is road by default
    assert search_mode_for("asphalt") == "road"
    assert search_mode_for("grass") == "off_road"
    assert search_mode_for("grass-asphalt") == "left_border"  # left legs on the grass: Off_left
    assert search_mode_for("asphalt-dirt") == "right_border"


def test_more_keeps_the_round_and_collects_the_terrain_again():
    w = LearningWizard(plan_from(["asphalt", "grass"], cycles=2))
    w.placed()
    _collect(w, 2)
    w.more()
    assert w.state is LearningState.PLACE and w.terrain == "asphalt" and w.collected["asphalt"] == 2
    assert "round kept (2 cycles of asphalt)" in w.message
    assert w.placed() == 2
    _collect(w, 2)
    # (mypy keeps w.state narrowed to PLACE from the assert above, across the calls that change it)
    assert w.collected["asphalt"] == 4 and w.state is LearningState.ASK  # type: ignore[comparison-overlap]
    w.next()
    assert w.terrain == "grass"
    with pytest.raises(LearningError, match="more: only in state ask"):
        w.more()


def _in_state(state: LearningState) -> LearningWizard:
    """A wizard brought to ``state`` through the user's steps."""
    if state is LearningState.REVIEW:
        w = LearningWizard(plan_from(["asphalt", "grass"], cycles=1, validate=1))
        for _ in range(2):  # the training rounds, then the validation walk
            for _ in range(2):
                w.placed()
                w.recorded()
                w.next()
        w.train()
        w.trained(True, "x", validation_accuracy=0.95, min_accuracy=0.9)
        assert w.state is state
        return w
    w = LearningWizard(plan_from(["asphalt", "grass"], cycles=1))
    path: dict[LearningState, list[Callable[[], object]]] = {
        LearningState.PLACE: [],
        LearningState.COLLECT: [w.placed],
        LearningState.ASK: [w.placed, w.recorded],
        LearningState.READY: [w.placed, w.recorded, w.next, w.placed, w.recorded, w.next],
        LearningState.TRAINING: [w.placed, w.recorded, w.next, w.placed, w.recorded, w.next, w.train],
        LearningState.CANCELLED: [w.cancel],
    }
    if state in (LearningState.DONE, LearningState.FAILED):
        for step in path[LearningState.TRAINING]:
            step()
        w.trained(state is LearningState.DONE, "x")
    else:
        for step in path[state]:
            step()
    assert w.state is state
    return w


@pytest.mark.parametrize("state", list(LearningState))
def test_actions_in_state_are_exactly_the_steps_the_wizard_takes(state):
    """The dashboard enables the steps of ACTIONS_IN_STATE: each must be taken, every other refused."""
    from control.learning import ACTIONS_IN_STATE

    for action in ("placed", "repeat", "more", "next", "train", "accept", "cancel"):
        w = _in_state(state)
        try:
            getattr(w, action)()
            took = True
        except LearningError:
            took = False
        assert took == (action in ACTIONS_IN_STATE[state]), (state, action)
    assert ("place" in ACTIONS_IN_STATE[state]) == (state is LearningState.PLACE)  # the sim's hand, with placed


def test_the_validation_walk_follows_the_training_rounds_and_the_model_waits_for_accept():
    w = LearningWizard(plan_from(["asphalt", "grass"], cycles=2, validate=3))
    for terrain in ("asphalt", "grass"):
        assert w.terrain == terrain and w.phase == "train" and not w.validating
        w.placed()
        _collect(w, 2)
        w.next()
    # the validation walk: the same terrains again, rounds of plan.validate cycles, counted apart
    assert w.state is LearningState.PLACE and w.validating and w.terrain == "asphalt"
    assert "validation walk" in w.message and "another place" in w.message and "press placed" in w.message
    w.placed()
    _collect(w, 2)
    assert w.state is LearningState.COLLECT and "2 of 3" in w.message  # type: ignore[comparison-overlap]
    w.recorded()
    assert w.state is LearningState.ASK and "go on to grass" in w.message
    assert w.repeat() == 3 and w.validated["asphalt"] == 0 and w.discarded == 3
    w.placed()
    _collect(w, 3)
    w.next()
    w.placed()
    _collect(w, 3)
    assert "go on to training" in w.message
    w.next()
    assert w.state is LearningState.READY
    assert w.collected == {"asphalt": 2, "grass": 2} and w.validated == {"asphalt": 3, "grass": 3}
    w.train()
    w.trained(True, "validation 80.0%", validation_accuracy=0.8, min_accuracy=0.9)
    assert w.state is LearningState.REVIEW and w.below_minimum and "below the minimum 90%" in w.message
    with pytest.raises(LearningError, match=r"80\.0% is below learning\.min_validation_accuracy 90%"):
        w.accept()
    assert w.state is LearningState.REVIEW
    w.accept(confirm=True)
    assert w.state is LearningState.DONE and "confirmed" in w.message
    d = w.to_dict()
    assert d["phase"] == "validate" and d["validation_accuracy"] == 0.8 and d["below_minimum"]


def test_a_model_above_the_minimum_is_accepted_without_confirm_and_cancel_in_review_does_not_load():
    def reviewed(acc: float) -> LearningWizard:
        w = LearningWizard(plan_from(["asphalt", "grass"], cycles=1, validate=1))
        for _ in range(4):
            w.placed()
            w.recorded()
            w.next()
        w.train()
        w.trained(True, "ok", validation_accuracy=acc, min_accuracy=0.9)
        return w

    w = reviewed(0.9)  # at the minimum: not below
    assert not w.below_minimum and "press accept" in w.message
    w.accept()
    assert w.state is LearningState.DONE
    w = reviewed(0.5)
    w.cancel()
    assert w.state is LearningState.CANCELLED and "not loaded" in w.message
    with pytest.raises(LearningError, match="validate: must be a whole number >= 0"):
        plan_from(["asphalt", "grass"], 5, validate=-1)


def test_an_interrupted_round_drops_its_cycles_and_asks_to_place_the_robot_again():
    w = LearningWizard(plan_from(["asphalt", "grass"], cycles=4))
    w.placed()
    _collect(w, 2)
    assert w.interrupt("tipped over: roll 84°") == 2
    assert w.state is LearningState.PLACE and w.terrain == "asphalt"
    assert w.collected["asphalt"] == 0 and w.discarded == 2 and w.in_round == 0
    assert w.message.startswith("round interrupted: tipped over: roll 84°; its 2 cycles are set aside. ")
    assert w.placed() == 2  # a new round of the same terrain
    with pytest.raises(LearningError, match="interrupt: only in state collect"):
        _in_state(LearningState.ASK).interrupt("x")  # a finished round is the user's to keep or repeat
