"""web/control_state.py: which dashboard buttons can act, and what is busy, as pure functions of the
status (issue 17: the wizard's step buttons were enabled in every state, Start and Stop always)."""

from __future__ import annotations

import pytest

from control.learning import ACTIONS_IN_STATE, LearningState
from web.control_state import busy, enabled, model_markdown

SHIPPED = {"source": "shipped", "path": "x.skops", "terrains": ["asphalt", "grass", "grass-asphalt", "asphalt-grass"]}


def _status(mode="idle", running=False, learning=None, model=SHIPPED, faults=()):
    return {
        "mode": mode,
        "running": running,
        "learning": learning,
        "terrain_model": model,
        "faults": list(faults),
        "phase": None,
        "gait_cycle": 0,
    }


def _learning(state, drive="semi-autonomous", collected=None):
    return {"state": state, "drive": drive, "collected": collected or {"asphalt": 5, "grass": 5}}


@pytest.mark.parametrize(
    "mode, running, start, stop",
    [
        ("idle", False, True, False),  # nothing moves: Stop cannot act
        ("autonomous", True, False, True),  # already following: Start cannot act
        ("autonomous", False, True, True),  # standing up or halted in autonomous
        ("teleop", True, True, True),  # Start takes autonomous mode from teleop
        ("learning", True, False, True),  # the wizard walks the robot
    ],
)
def test_start_and_stop(mode, running, start, stop):
    e = enabled(_status(mode, running), sim=True)
    assert (e.start, e.stop) == (start, stop)


def test_the_wizards_steps_follow_its_state():
    assert enabled(_status(), sim=True).steps == frozenset()  # no session: no step
    for state in LearningState:
        e = enabled(_status("learning", learning=_learning(state.value)), sim=True)
        assert e.steps == frozenset(ACTIONS_IN_STATE[state]), state
    assert enabled(_status("learning", learning=_learning("place")), sim=True).steps == {"place", "placed", "cancel"}
    assert enabled(_status("learning", learning=_learning("collect")), sim=True).steps == {"cancel"}
    assert enabled(_status("learning", learning=_learning("training")), sim=True).steps == frozenset()
    assert "place" not in enabled(_status("learning", learning=_learning("place")), sim=False).steps  # real robot


def test_a_new_session_only_when_none_runs():
    assert enabled(_status(), sim=True).learn_start
    assert not enabled(_status("learning", learning=_learning("collect")), sim=True).learn_start
    assert not enabled(_status("learning", learning=_learning("failed")), sim=True).learn_start  # train again or cancel
    assert enabled(_status(learning=_learning("done")), sim=True).learn_start
    assert enabled(_status(learning=_learning("cancelled")), sim=True).learn_start


def test_teleop_only_where_it_drives():
    assert enabled(_status(), sim=True).teleop
    assert not enabled(_status("learning", learning=_learning("collect")), sim=True).teleop
    assert enabled(_status("learning", learning=_learning("collect", drive="manual")), sim=True).teleop


def test_revert_to_the_shipped_model_only_when_another_classifies():
    learnt = {"source": "learned", "path": "m.skops", "terrains": ["asphalt", "grass"]}
    assert not enabled(_status(), sim=True).revert_model
    assert enabled(_status(model=learnt), sim=True).revert_model
    assert not enabled(_status(model=learnt), sim=True, loading_model=True).revert_model  # busy
    assert not enabled(_status("learning", learning=_learning("training"), model=learnt), sim=True).revert_model
    assert not enabled(_status(model=None), sim=True).revert_model


def test_clear_faults_only_with_a_fault():
    assert not enabled(_status(), sim=True).clear_faults
    assert enabled(_status(faults=["camera: lens_covered"]), sim=True).clear_faults


def test_busy_names_what_takes_time():
    assert busy(_status()) == ""
    assert "training" in busy(_status("learning", learning=_learning("training")))
    assert "10 cycles" in busy(_status("learning", learning=_learning("training")))
    assert "loading" in busy(_status(), loading_model=True)


def test_model_markdown():
    assert "**shipped** (4 sub-terrains" in model_markdown(_status())
    assert "none" in model_markdown(_status(model=None))


def test_model_markdown_shows_the_card():
    card = {
        "card": "stored", "n_cycles": 150, "cycles_per_terrain": {"asphalt": 75, "grass": 75},
        "validation_accuracy": 0.92, "svm_gamma": 3e-05, "svm_c": 100.0, "robot": "sim:park-straight",
        "created_utc": "2026-12-16T21:05:00Z", "feature_version": 1, "settings_sha256": "bb7f55d88c092577",
    }  # fmt: skip
    text = model_markdown(_status(model={**SHIPPED, "source": "learned", "card": card}))
    assert "150 training cycles (asphalt 75, grass 75)" in text
    assert "validation walk: **92.0%**, gamma 3e-05, C 100.0" in text
    assert "sim:park-straight, 2026-12-16T21:05:00Z, feature version 1, settings bb7f55d88c092577" in text
    derived = {**card, "card": "derived", "validation_accuracy": None, "settings_sha256": None}
    text = model_markdown(_status(model={**SHIPPED, "card": derived}))
    assert "validation walk: none" in text and "(no card in the file: from its metadata)" in text
