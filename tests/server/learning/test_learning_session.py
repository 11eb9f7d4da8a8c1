"""The learning wizard in the runtime (§4.4.4), in lockstep with the simulator: placed on each terrain
by the sim's hand, walked, a round repeated, trained, the new model loaded; bad requests refused."""

from __future__ import annotations

import asyncio
import json
import time

import numpy as np
import pytest

from server.config.settings import Settings, without_deadman
from server.runtime.supervisor import Runtime
from server.terrain.dataset import read_dataset


def run(rt: Runtime, seconds: float) -> None:
    asyncio.run(rt.run(seconds=seconds))


def until(rt: Runtime, state: str, sim_s: float = 60.0) -> None:
    t_end = rt.clock.now() + sim_s
    assert rt.learning is not None
    while rt.learning.wizard.state.value != state:
        assert rt.clock.now() < t_end, f"wizard still {rt.learning.wizard.state.value} ({rt.learning.wizard.message})"
        run(rt, 1.0)


@pytest.fixture()
def rt():
    settings = without_deadman(Settings())  # one teleop command per round
    r = Runtime.for_sim("park-straight", settings, lockstep=True, seed=3, camera=False)
    yield r
    r.backend.close()


def test_manual_learning_collects_repeats_trains_and_loads_the_model(rt, tmp_path):
    out = tmp_path / "session"
    old_model = rt.terrain_model
    view = rt.start_learning(["asphalt", "grass"], cycles=6, drive="manual", out=out, validate=0)  # the seed's flow
    assert view["state"] == "place" and view["terrain"] == "asphalt"
    run(rt, 0.1)
    assert rt.mode == "learning" and rt.snapshot().status()["learning"]["state"] == "place"
    rt.teleop(0.03, 0.0)
    for terrain, repeat in (("asphalt", False), ("grass", True)):
        for attempt in range(2 if repeat else 1):
            assert rt.learning.wizard.terrain == terrain
            rt.learning_action("place")
            rt.learning_action("placed")
            until(rt, "ask")
            run(rt, 4.0)  # standing while the user decides: nothing more is recorded
            if attempt == 0 and repeat:
                rt.learning_action("repeat")
        rt.learning_action("next")
    assert rt.learning.wizard.state.value == "ready"
    v = rt.learning.view()
    assert v["collected"] == {"asphalt": 6, "grass": 6} and v["discarded"] == 6

    kept = sorted(out.glob("*.jsonl"))
    aside = sorted(out.glob("*.jsonl.discarded"))
    assert len(kept) == 2 and len(aside) == 1 and "-grass" in aside[0].name
    assert len(aside[0].read_text().splitlines()) == 6  # thrown away, not deleted
    ds = read_dataset(out)
    assert sorted(ds.labels()) == ["asphalt"] * 6 + ["grass"] * 6
    # the sim's hand put the robot where the label says: ground truth agrees for every cycle
    for line in kept[0].read_text().splitlines() + kept[1].read_text().splitlines():
        rec = json.loads(line)
        assert rec["meta"]["true_sub_terrain"] == rec["label"] and rec["turn_rad_s"] == 0.0

    rt.learning_action("train")
    end = time.monotonic() + 120
    while rt.learning.wizard.state.value == "training" and time.monotonic() < end:
        run(rt, 0.2)
    run(rt, 0.1)
    v = rt.learning.view()
    assert v["state"] == "done", v["message"]
    assert (out / "terrain_model.skops").is_file() and (out / "terrain_model.skops.cv.png").is_file()
    assert rt.terrain_model is not old_model
    assert rt.terrain_model.metadata["learning"]["terrains"] == ["asphalt", "grass"]
    assert rt.terrain_model.metadata["cycles_per_label"] == {"asphalt": 6, "grass": 6}
    assert rt.mode == "idle"


def test_learning_requests_that_do_not_fit_are_refused(rt, tmp_path):
    with pytest.raises(ValueError, match="no session"):
        rt.learning_action("placed")
    with pytest.raises(ValueError, match="mode: learning needs a wizard session"):
        rt.set_mode("learning")
    with pytest.raises(ValueError, match="terrains: need at least 2"):
        rt.start_learning(["asphalt"], cycles=6, out=tmp_path / "a")
    with pytest.raises(ValueError, match="cycles: at least 5"):
        rt.start_learning(["asphalt", "grass"], cycles=2, out=tmp_path / "a")
    with pytest.raises(ValueError, match="out: cannot create"):
        rt.start_learning(["asphalt", "grass"], cycles=6, out="/proc/hexroad-cannot")
    rt.start_learning(["asphalt", "sand"], cycles=6, drive="manual", out=tmp_path / "b")
    with pytest.raises(ValueError, match="a session is running"):
        rt.start_learning(["asphalt", "grass"], cycles=6, out=tmp_path / "c")
    with pytest.raises(ValueError, match="next: only in state ask"):
        rt.learning_action("next")
    with pytest.raises(ValueError, match="action: must be one of"):
        rt.learning_action("jump")
    rt.learning_action("placed")  # asphalt: the robot stands on it at the start
    with pytest.raises(ValueError, match="place: only in state place"):
        rt.learning_action("place")
    rt.learning_action("cancel")
    run(rt, 0.1)
    assert rt.mode == "idle" and rt.learning.wizard.state.value == "cancelled"
    # 'sand' is not in park-straight: the sim's hand says which terrains it offers
    rt.start_learning(["sand", "asphalt"], cycles=6, drive="manual", out=tmp_path / "d")
    with pytest.raises(ValueError, match="'sand' is not walked in world park-straight"):
        rt.learning_action("place")


def test_semi_autonomous_learning_walks_the_borders_by_vision(tmp_path):
    """§4.4.4 semi-autonomous: the visual following, in the border search modes of §4.3.3, keeps the
    robot astride each border while it records (ground truth of the simulator judges)."""
    r = Runtime.for_sim("park-straight", lockstep=True, seed=1, camera=True)
    try:
        r.start_learning(
            ["asphalt-dirt", "grass-asphalt"], cycles=6, drive="semi-autonomous", out=tmp_path / "s", validate=4
        )
        run(r, 0.1)
        for _ in range(4):  # the training rounds, then the validation walk
            r.learning_action("place")
            r.learning_action("placed")
            until(r, "ask", sim_s=90.0)
            assert r.learning is not None
            assert "sim ground truth" in r.learning.wizard.message
            on, n = r.learning.truth
            assert n == r.learning.wizard.round_cycles and on >= n - 1, r.learning.wizard.message
            r.learning_action("next")
        recs = read_dataset(tmp_path / "s").records
        assert sorted(rec.label for rec in recs) == ["asphalt-dirt"] * 6 + ["grass-asphalt"] * 6
        # the validation walk is walked as the runtime walks (§4.2.3): a turning step (not recorded)
        # before every recorded cycle, which is itself straight
        val = read_dataset(tmp_path / "s" / "validation").records
        assert sorted(rec.label for rec in val) == ["asphalt-dirt"] * 4 + ["grass-asphalt"] * 4
        threshold = r.settings.tactile.turn_threshold_rad_s
        assert all(abs(rec.turn_rad_s) <= threshold for rec in val)
        after = [abs(rec.meta["after_turn_rad_s"]) for rec in val]
        assert sum(a > threshold for a in after) >= 6, after  # the first of a round follows the standstill
    finally:
        r.backend.close()


def test_a_round_that_cannot_get_its_file_leaves_the_robot_standing(rt, tmp_path):
    out = tmp_path / "s"
    rt.start_learning(["asphalt", "grass"], cycles=5, drive="manual", out=out)
    # a file of that name is already there (a clock set back, a copied session): never appended to
    blocker = out / f"learn-{rt.learning.stamp}-r01-asphalt.jsonl"
    blocker.write_text("earlier data\n")
    with pytest.raises(ValueError, match=r"out: cannot create the round's file .* dataset file exists"):
        rt.learning_action("placed")
    assert rt.learning.wizard.state.value == "place" and not rt.learning.walking
    assert blocker.read_text() == "earlier data\n"
    blocker.rename(out / "earlier.txt")
    rt.learning_action("placed")
    assert rt.learning.wizard.state.value == "collect" and rt.learning.wizard.round == 1


def test_sim_learn_command_runs_a_whole_session(tmp_path, capsys):
    from server.cli.main import main

    out = tmp_path / "s"
    rc = main(
        [
            "sim",
            "learn",
            "--world",
            "park-straight",
            "--terrains",
            "asphalt,grass",
            "--cycles",
            "5",
            "--rounds",
            "2",
            "--drive",
            "manual",
            "--seed",
            "2",
            "--validate",
            "5",
            "--out",
            str(out),
            "--json",
        ]
    )
    view = json.loads(capsys.readouterr().out)
    assert rc == 0 and view["state"] == "done", view["message"]
    assert [(r["phase"], r["terrain"], r["round"], r["cycles"]) for r in view["rounds"]] == [
        ("train", "asphalt", 1, 5),
        ("train", "asphalt", 2, 5),
        ("train", "grass", 1, 5),
        ("train", "grass", 2, 5),
        ("validate", "asphalt", 1, 5),
        ("validate", "grass", 1, 5),
    ]
    assert all(r["on_terrain_by_ground_truth"] == 5 for r in view["rounds"])
    assert view["collected"] == {"asphalt": 10, "grass": 10} and (out / "terrain_model.skops").is_file()
    assert view["validated"] == {"asphalt": 5, "grass": 5}
    # asphalt and grass are far apart: the validation walk holds, and the kernel chosen on it is reported
    assert view["validation_accuracy"] == 1.0 and view["svm_c"] in (1.0, 10.0, 100.0) and view["svm_gamma"]
    # a walk that holds is data too: the model is fitted on the rounds and the walk (its card counts both)
    card = view["result"]["card"]
    assert card["fitted_on"] == "training rounds and validation walk"
    assert card["cycles_per_terrain"] == {"asphalt": 15, "grass": 15} and card["n_cycles"] == 30
    assert len(list(out.glob("*.jsonl"))) == 4 and len(list((out / "validation").glob("*.jsonl"))) == 2
    assert main(["sim", "learn", "--terrains", "asphalt", "--out", str(tmp_path / "t")]) == 2  # one terrain: refused
    assert "terrains: need at least 2" in capsys.readouterr().err


def test_a_reused_directory_keeps_its_model(tmp_path):
    from control.learning import plan_from
    from server.learning.session import LearningSession

    (tmp_path / "terrain_model.skops").write_bytes(b"an earlier model")
    s = LearningSession(plan_from(["asphalt", "grass"], 5, "manual"), tmp_path, world="park-straight")
    assert s.model_path.name.startswith("terrain_model-") and s.model_path.suffix == ".skops"
    assert (tmp_path / "terrain_model.skops").read_bytes() == b"an earlier model"


def test_a_validation_walk_below_the_minimum_loads_the_model_only_when_confirmed(rt, tmp_path):
    """The validation walk chooses the kernel and judges the model; the model waits in review. Here
    the user put the robot on the grass for the asphalt's validation round: the walk disagrees with
    the training rounds, the accuracy falls below learning.min_validation_accuracy and accept is
    refused until confirmed. The card in the model file says what it was trained and validated on."""
    from server.learning.session import pose_for
    from server.terrain.card import card_of
    from server.terrain.dataset import load_model

    out = tmp_path / "session"
    old_model = rt.terrain_model
    rt.start_learning(["asphalt", "grass"], cycles=6, drive="manual", out=out, validate=5)
    run(rt, 0.1)
    rt.teleop(0.03, 0.0)
    rng = np.random.default_rng(0)
    for phase, terrain, stand_on in (
        ("train", "asphalt", "asphalt"),
        ("train", "grass", "grass"),
        ("validate", "asphalt", "grass"),  # the user's mistake
        ("validate", "grass", "grass"),
    ):
        assert (rt.learning.wizard.phase, rt.learning.wizard.terrain) == (phase, terrain)
        rt.place(*pose_for(rt.world, stand_on, 8, rng))
        rt.learning_action("placed")
        until(rt, "ask")
        rt.learning_action("next")
    val_files = sorted((out / "validation").glob("*.jsonl"))
    assert [f.name.rsplit("-", 1)[-1] for f in val_files] == ["asphalt.jsonl", "grass.jsonl"]
    assert all(
        json.loads(line)["meta"]["phase"] == "validate" for f in val_files for line in f.read_text().splitlines()
    )
    rt.learning_action("train")
    end = time.monotonic() + 120
    while rt.learning.wizard.state.value == "training" and time.monotonic() < end:
        run(rt, 0.2)
    run(rt, 0.1)
    v = rt.learning.view()
    assert v["state"] == "review", v["message"]
    assert rt.terrain_model is old_model  # not loaded before the user accepts
    acc = v["result"]["validation_accuracy"]
    assert acc <= 0.6 and v["below_minimum"] and "below the minimum 90%" in v["message"]  # 5 of 10 cycles mislabelled
    assert (out / "terrain_model.skops.validation.png").is_file()
    assert len(v["result"]["kernel_grid"]) == 15
    with pytest.raises(ValueError, match=r"below learning\.min_validation_accuracy 90%; confirm"):
        rt.learning_action("accept")
    assert rt.learning.wizard.state.value == "review"
    rt.learning_action("accept", confirm=True)
    run(rt, 0.1)
    assert rt.learning.wizard.state.value == "done" and rt.terrain_model is not old_model
    card = rt.snapshot().terrain_model["card"]
    assert card["card"] == "stored" and card["validation_accuracy"] == acc
    stored = card_of(load_model(out / "terrain_model.skops"))
    assert stored["cycles_per_terrain"] == {"asphalt": 6, "grass": 6}  # a walk below the minimum is not data
    assert stored["fitted_on"] == "training rounds"
    assert stored["validation_cycles_per_terrain"] == {"asphalt": 5, "grass": 5}
    assert (
        stored["robot"] == "sim:park-straight"
        and stored["drive"] == "manual"
        and stored["chosen_on"] == "validation walk"
    )
    assert (stored["svm_gamma"], stored["svm_c"]) == (v["result"]["svm_gamma"], v["result"]["svm_c"])


def test_a_session_extends_an_earlier_one_and_its_kept_rounds_count(rt, tmp_path):
    """Sessions add up: a second session names the first's directory; its model is trained on the
    first's kept rounds (not the discarded one) and the second's, and the first's model file stays."""
    out = tmp_path / "first"

    def walk(terrains, repeat_first=False):
        rt.teleop(0.03, 0.0)
        for k, _ in enumerate(terrains):
            for attempt in range(2 if repeat_first and k == 0 else 1):
                rt.learning_action("place")
                rt.learning_action("placed")
                until(rt, "ask")
                if repeat_first and k == 0 and attempt == 0:
                    rt.learning_action("repeat")
            rt.learning_action("next")
        rt.learning_action("train")
        end = time.monotonic() + 120
        while rt.learning.wizard.state.value == "training" and time.monotonic() < end:
            run(rt, 0.2)
        run(rt, 0.1)
        assert rt.learning.wizard.state.value == "done", rt.learning.wizard.message

    rt.start_learning(["asphalt", "grass"], cycles=6, drive="manual", out=out, validate=0)
    run(rt, 0.1)
    walk(["asphalt", "grass"], repeat_first=True)  # one asphalt round thrown away: 6 kept, 6 aside
    first_model = (out / "terrain_model.skops").read_bytes()
    with pytest.raises(ValueError, match=r"extend: .* is not a session directory"):
        rt.start_learning(["grass", "dirt"], cycles=5, drive="manual", extend=tmp_path / "none", validate=0)
    with pytest.raises(ValueError, match=r"merge: .*: no \.jsonl dataset files there"):
        rt.start_learning(["grass", "dirt"], cycles=5, drive="manual", extend=out, merge=[tmp_path], validate=0)
    view = rt.start_learning(["grass", "dirt"], cycles=5, drive="manual", extend=out, validate=0)
    assert view["out"] == str(out) and view["earlier"]["cycles"] == {"asphalt": 6, "grass": 6}
    run(rt, 0.1)
    walk(["grass", "dirt"])
    meta = rt.terrain_model.metadata
    assert meta["cycles_per_label"] == {"asphalt": 6, "dirt": 5, "grass": 11}
    assert meta["learning"]["earlier"]["train_files"] == 2
    assert rt.learning.model_path.name.startswith("terrain_model-")  # the first's model is not overwritten
    assert (out / "terrain_model.skops").read_bytes() == first_model


def test_sim_learn_refuses_a_repeat_fraction_outside_0_1(tmp_path, capsys):
    from server.cli.main import main

    args = ["sim", "learn", "--terrains", "asphalt,grass", "--out", str(tmp_path / "s"), "--repeat-below", "1.5"]
    assert main(args) == 2
    assert "repeat_below: must be in (0, 1], got 1.5" in capsys.readouterr().err
    assert not (tmp_path / "s").exists()  # refused before the simulator starts


def test_a_verge_offered_on_both_sides_is_walked_on_either():
    """park-curved has grass on both verges: the wizard's placements draw either (a model taught on
    one verge's cycles alone recalled 71 % of the other's, docs/learning.md); the borders and a world
    with two different verges keep one station each."""
    from control.learning import LearningError
    from server.learning.session import pose_for, stations_for, world_terrains
    from server.robot.sim.world import load_world

    curved = load_world("park-curved")
    assert stations_for(curved, "grass") == ("left", "right")
    assert stations_for(curved, "grass-asphalt") == ("left_off",)
    assert world_terrains(curved) == {
        "asphalt": "road",
        "grass": "left",
        "grass-asphalt": "left_off",
        "asphalt-grass": "right_off",
    }
    assert stations_for(load_world("park-straight"), "grass") == ("left",)
    with pytest.raises(LearningError, match="'gravel' is not walked in world park-curved"):
        stations_for(curved, "gravel")
    rng = np.random.default_rng(3)
    sides = []
    for _ in range(20):
        x, y, _h = pose_for(curved, "grass", 30, rng)
        # left of the centre line's nearest point: the sign of the cross product with its direction
        d = np.hypot(curved.polyline[:, 0] - x, curved.polyline[:, 1] - y)
        k = int(np.argmin(d[:-1]))
        (x0, y0), (x1, y1) = curved.polyline[k], curved.polyline[k + 1]
        sides.append(np.sign((x1 - x0) * (y - y0) - (y1 - y0) * (x - x0)))
    assert 5 <= sides.count(1.0) <= 15 and sides.count(1.0) + sides.count(-1.0) == 20


def test_a_fault_while_a_round_walks_sets_the_round_aside_and_asks_to_place_the_robot_again(rt, tmp_path):
    """The robot tips over (or leaves the world) mid-round: the gait halts, the round's cycles are set
    aside (not deleted), the wizard asks to place it again; placed again, the round starts afresh."""
    out = tmp_path / "session"
    rt.start_learning(["asphalt", "grass"], cycles=6, drive="manual", out=out, validate=0)
    rt.teleop(0.03, 0.0)
    rt.learning_action("place")
    rt.learning_action("placed")
    t_end = rt.clock.now() + 60
    while rt.learning.wizard.in_round < 2:
        assert rt.clock.now() < t_end
        run(rt, 0.5)
    rt.backend.fault = "tipped over: roll 84°, pitch -5° (limit 60°); place the robot again"  # as _check latches it
    run(rt, 0.2)
    v = rt.learning.view()
    assert v["state"] == "place" and v["collected"] == {"asphalt": 0, "grass": 0} and v["discarded"] >= 2
    assert v["message"].startswith("round interrupted: tipped over: roll 84°") and "place" in v["message"]
    assert rt.gait.stage.value == "halt"
    aside = sorted(out.glob("*.jsonl.discarded"))
    assert len(aside) == 1 and not list(out.glob("*.jsonl"))
    assert len(aside[0].read_text().splitlines()) == v["discarded"]  # every cycle written is kept aside
    rt.learning_action("place")  # the sim's hand: clears the fault
    rt.learning_action("placed")
    until(rt, "ask")
    assert rt.learning.view()["collected"] == {"asphalt": 6, "grass": 0}
    assert len(list(out.glob("*.jsonl"))) == 1


def test_sim_learn_walks_a_faulted_round_again_from_another_place(tmp_path, monkeypatch):
    """A round the robot faults in (here: a tip-over reported once, mid-round) is interrupted by
    the wizard, set aside, listed as faulted, and walked again; the session still ends with every
    terrain's cycles, none of them from the faulted walk."""
    import server.robot.sim.backend as backend
    from server.learning.headless import learn_in_sim
    from server.learning.session import DISCARDED_SUFFIX

    real, calls = backend.physics_fault, {"n": 0}

    def once(*args, **kwargs):  # the 500th physics check (two cycles into the first round) is a fault
        calls["n"] += 1
        if calls["n"] == 500:
            return "tipped over: roll 90°, pitch 0° (limit 60°); place the robot again"
        return real(*args, **kwargs)

    monkeypatch.setattr(backend, "physics_fault", once)
    out = tmp_path / "s"
    view = learn_in_sim("park-straight", ["asphalt", "grass"], out, cycles=5, drive="manual", seed=2, validate=0)
    faulted = [r for r in view["rounds"] if "faulted" in r]
    assert len(faulted) == 1 and faulted[0]["terrain"] == "asphalt", view["rounds"]
    assert faulted[0]["faulted"].startswith("round interrupted: tipped over: roll 90°")
    assert faulted[0]["repeated"] and 0 < faulted[0]["cycles"] < 5  # it had walked, then was set aside
    walked = [(r["terrain"], r["cycles"]) for r in view["rounds"] if "faulted" not in r]
    assert walked == [("asphalt", 5), ("grass", 5)]
    assert view["state"] == "done" and view["collected"] == {"asphalt": 5, "grass": 5}, view["message"]
    assert len(list(out.glob(f"*{DISCARDED_SUFFIX}"))) == 1  # the faulted round's file, set aside
