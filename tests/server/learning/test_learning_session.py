"""The learning wizard in the runtime (§4.4.4), in lockstep with the simulator: placed on each terrain
by the sim's hand, walked, a round repeated, trained, the new model loaded; bad requests refused."""

from __future__ import annotations

import asyncio
import json
import time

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
    view = rt.start_learning(["asphalt", "grass"], cycles=6, drive="manual", out=out)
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
        r.start_learning(["asphalt-dirt", "grass-asphalt"], cycles=6, drive="semi-autonomous", out=tmp_path / "s")
        run(r, 0.1)
        for _ in range(2):
            r.learning_action("place")
            r.learning_action("placed")
            until(r, "ask", sim_s=60.0)
            assert r.learning is not None
            assert "sim ground truth" in r.learning.wizard.message
            on, n = r.learning.truth
            assert n == 6 and on >= 5, r.learning.wizard.message
            r.learning_action("next")
        recs = read_dataset(tmp_path / "s").records
        assert sorted(rec.label for rec in recs) == ["asphalt-dirt"] * 6 + ["grass-asphalt"] * 6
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
            "--out",
            str(out),
            "--json",
        ]
    )
    view = json.loads(capsys.readouterr().out)
    assert rc == 0 and view["state"] == "done", view["message"]
    assert [(r["terrain"], r["round"], r["cycles"]) for r in view["rounds"]] == [
        ("asphalt", 1, 5),
        ("asphalt", 2, 5),
        ("grass", 1, 5),
        ("grass", 2, 5),
    ]
    assert all(r["on_terrain_by_ground_truth"] == 5 for r in view["rounds"])
    assert view["collected"] == {"asphalt": 10, "grass": 10} and (out / "terrain_model.skops").is_file()
    assert len(list(out.glob("*.jsonl"))) == 4
    assert main(["sim", "learn", "--terrains", "asphalt", "--out", str(tmp_path / "t")]) == 2  # one terrain: refused
    assert "terrains: need at least 2" in capsys.readouterr().err


def test_a_reused_directory_keeps_its_model(tmp_path):
    from control.learning import plan_from
    from server.learning.session import LearningSession

    (tmp_path / "terrain_model.skops").write_bytes(b"an earlier model")
    s = LearningSession(plan_from(["asphalt", "grass"], 5, "manual"), tmp_path, world="park-straight")
    assert s.model_path.name.startswith("terrain_model-") and s.model_path.suffix == ".skops"
    assert (tmp_path / "terrain_model.skops").read_bytes() == b"an earlier model"
