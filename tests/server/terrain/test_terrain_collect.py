"""`hexroad terrain collect`: stations, label purity, a small dataset walked in the simulator."""

import json
from types import SimpleNamespace

import numpy as np
import pytest

from perception.terrain.classes import ClassMap
from server.cli.main import main
from server.config.settings import Settings
from server.robot.sim.world import load_world
from server.terrain.collect import _TickRecorder, eq41_sub_terrain
from server.terrain.dataset import read_dataset
from server.terrain.stations import (
    CROSS_HEADING_DEG,
    CROSSINGS,
    FRONT_HALF_SPAN_M,
    MIDDLE_HALF_SPAN_M,
    STATIONS,
    Station,
    draw_station,
    road_point,
    station_pose,
)

PARK = ClassMap(road=frozenset({"asphalt"}))


def tick(sub, cls, lf, rf):
    return SimpleNamespace(sub_terrain=sub, terrain_class=cls, foot_terrain=(lf, "x", "x", rf, "x", "x"))


def judge(ticks, purity=1.0):
    r = _TickRecorder()
    for t in ticks:
        r.add(t)
    return r.judge(PARK, purity)


def test_pure_cycles_are_kept_with_their_label():
    assert judge([tick("grass-asphalt", "Off_left", "grass", "asphalt")] * 20) == ("grass-asphalt", "ok")
    assert judge([tick("asphalt", "On", "asphalt", "asphalt")] * 20) == ("asphalt", "ok")


def test_transitional_and_ambiguous_cycles_are_skipped():
    on = tick("asphalt", "On", "asphalt", "asphalt")
    border = tick("grass-asphalt", "Off_left", "grass", "asphalt")
    assert judge([on] * 15 + [border] * 5) == (None, "transitional")
    assert judge([on] * 19 + [border], purity=0.9) == ("asphalt", "ok")
    # feet majority says asphalt, but the middle left foot is off: Eq. 4.1 says Off_left
    assert judge([tick("asphalt", "Off_left", "asphalt", "asphalt")] * 10) == (None, "class disagrees with label")
    # a border label whose front feet are both on the road: the features would show asphalt
    assert judge([tick("asphalt-dirt", "Off_right", "asphalt", "asphalt")] * 10) == (
        None,
        "front feet not on the labelled terrains",
    )
    assert judge([]) == (None, "no ticks")


def test_a_crossing_keeps_the_class_of_eq_4_1_whatever_the_front_feet_stand_on():
    # crossing a raised verge at an angle: the middle left foot is on the gravel, the front ones not yet
    crossing = [tick("gravel-asphalt", "Off_left", "asphalt", "asphalt")] * 10
    r = _TickRecorder()
    for t in crossing:
        r.add(t)
    assert r.judge(ClassMap(road=frozenset({"asphalt"})), 1.0, crossing=True) == ("gravel-asphalt", "ok")
    assert judge(crossing) == (None, "front feet not on the labelled terrains")  # the default stations' rule


def feet_tick(sub, cls, feet):
    return SimpleNamespace(sub_terrain=sub, terrain_class=cls, foot_terrain=tuple(feet))


def test_eq41_names_a_tick_for_its_class_from_the_feet_on_each_side():
    # the feet's majority says asphalt, the middle left foot on grass makes it Off_left (Eq. 4.1)
    lm_off = ("asphalt", "grass", "asphalt", "asphalt", "asphalt", "asphalt")
    assert eq41_sub_terrain("asphalt", "Off_left", lm_off, PARK) == "grass-asphalt"
    rm_off = ("asphalt",) * 4 + ("dirt", "asphalt")
    assert eq41_sub_terrain("asphalt", "Off_right", rm_off, PARK) == "asphalt-dirt"
    # all off (a middle right foot over): each side named by its own off feet, the most common first
    feet = ("grass", "dirt", "dirt", "grass", "asphalt", "grass")
    assert eq41_sub_terrain("dirt-asphalt", "Off", feet, PARK) == "dirt-grass"
    feet = ("grass", "grass", "asphalt", "grass", "asphalt", "asphalt")
    assert eq41_sub_terrain("grass-asphalt", "Off", feet, PARK) == "grass"
    # a label that already maps to its class is kept; a side with no foot of its kind keeps the label
    assert eq41_sub_terrain("grass-asphalt", "Off_left", lm_off, PARK) == "grass-asphalt"
    assert eq41_sub_terrain("asphalt", "Off_left", ("asphalt",) * 6, PARK) == "asphalt"
    # the lab: wood is the road
    lab = ClassMap(road=frozenset({"wood"}))
    assert eq41_sub_terrain("wood", "Off_right", ("wood",) * 5 + ("carpet",), lab) == "wood-carpet"


def test_a_crossing_cycle_is_labelled_by_eq41_at_the_purity_asked_and_by_the_feet_without_it():
    on = feet_tick("asphalt", "On", ("asphalt",) * 6)
    lm = feet_tick("asphalt", "Off_left", ("asphalt", "grass", "asphalt", "asphalt", "asphalt", "asphalt"))
    border = feet_tick("grass-asphalt", "Off_left", ("grass",) * 3 + ("asphalt",) * 3)

    def crossing(ticks, purity):
        r = _TickRecorder()
        for t in ticks:
            r.add(t)
        return r.judge(PARK, purity, crossing=True, eq41=True)

    # 7 of 10 ticks Off_left (4 with only the middle foot over, 3 astride): grass-asphalt at 0.6, not at 0.8
    cycle = [on] * 3 + [lm] * 4 + [border] * 3
    assert crossing(cycle, 0.6) == ("grass-asphalt", "ok")
    assert crossing(cycle, 0.8) == (None, "transitional")
    assert crossing([on] * 6 + [lm] * 4, 0.6) == ("asphalt", "ok")
    # the default stations' rule, and the feet's majority at a crossing: the middle-foot ticks disagree
    for at_crossing in (False, True):
        r = _TickRecorder()
        for t in [lm] * 10:
            r.add(t)
        assert r.judge(PARK, 0.6, crossing=at_crossing) == (None, "class disagrees with label")


def test_stations_put_the_feet_where_their_name_says():
    world = load_world("park-straight")
    rng = np.random.default_rng(0)
    hw = world.half_width
    for _ in range(50):
        road = draw_station(world, "road", rng, 1.0)
        assert abs(road.lateral_m) + MIDDLE_HALF_SPAN_M < hw
        left = draw_station(world, "left", rng, 1.0)
        assert left.lateral_m - MIDDLE_HALF_SPAN_M > hw
        right = draw_station(world, "right", rng, 1.0)
        assert right.lateral_m + MIDDLE_HALF_SPAN_M < -hw
        lo = draw_station(world, "left_off", rng, 1.0)
        assert lo.lateral_m + FRONT_HALF_SPAN_M > hw > lo.lateral_m - FRONT_HALF_SPAN_M
        assert 1.0 <= lo.arc_m <= world.length_m - 2.0 and abs(lo.heading_deg) <= 6
    with pytest.raises(ValueError, match="unknown station"):
        draw_station(world, "ditch", rng, 1.0)


def test_crossings_head_over_the_border_from_either_side():
    world = load_world("park-straight")
    rng = np.random.default_rng(1)
    hw = world.half_width
    lo, hi = CROSS_HEADING_DEG
    for name, sign in zip(CROSSINGS, (1.0, -1.0)):
        outs = backs = 0
        for _ in range(60):
            st = draw_station(world, name, rng, 1.0)
            inside = sign * st.lateral_m < hw
            toward_verge = sign * st.heading_deg > 0
            assert lo <= abs(st.heading_deg) <= hi
            assert abs(sign * st.lateral_m - hw) <= 0.35 + 1e-9  # within reach of the border
            # from inside the road it heads out over the border, from the verge back in (or it is astride)
            if sign * st.lateral_m < hw - 0.1:
                assert toward_verge
            if sign * st.lateral_m > hw + 0.1:
                assert not toward_verge
            outs += toward_verge and inside
            backs += (not toward_verge) and not inside
        assert outs > 10 and backs > 10, (name, outs, backs)


def test_station_pose_follows_a_curved_road():
    world = load_world("park-curved")
    for arc in (1.0, 7.5, 15.0):
        _x, _y, h = road_point(world, arc)
        px, py, ph = station_pose(world, Station("left", arc, 0.8, 5.0))
        lateral, _, _heading = world.road_frame(np.array([[px, py]]))
        assert lateral[0] == pytest.approx(0.8, abs=0.02)
        assert ph == pytest.approx(np.rad2deg(h) + 5.0)


@pytest.mark.slow
def test_collect_small_dataset_labels_match_ground_truth(tmp_path, capsys):
    """Two cycles per station on park-straight via the command line (≈ 10-20 s)."""
    out = tmp_path / "ds"
    rc = main(
        [
            "terrain",
            "collect",
            "--world",
            "park-straight",
            "--cycles",
            "10",
            "--out",
            str(out),
            "--seed",
            "3",
            "--episode-cycles",
            "2",
            "--session",
            "t",
            "--json",
            "--no-progress",
        ]
    )
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["kept_total"] == 10 and summary["dataset"] == str(out / "t.jsonl")
    ds = read_dataset(out)
    assert len(ds.records) == 10 and not ds.skipped
    expected = {
        "road": "asphalt",
        "left": "grass",
        "right": "dirt",
        "left_off": "grass-asphalt",
        "right_off": "asphalt-dirt",
    }
    seen = set()
    for rec in ds.records:
        m = rec.meta
        assert rec.world == "park-straight" and rec.speed_m_s > 0
        assert rec.label == m["sub_terrain"]  # the label is the ground truth
        assert m["true_class"] == PARK.generic(rec.label)
        assert rec.label == expected[m["station"]]  # the stations are placed as intended
        assert rec.features().shape == (240,) and np.isfinite(rec.features()).all()
        seen.add(m["station"])
    assert seen == set(STATIONS)
    # round-robin over the stations; a skipped (transitional) cycle hands its slot to the next one
    assert sum(summary["kept"].values()) == 10 and set(summary["kept"]) == set(expected.values())
    # half the episodes alternate turning and straight cycles (§4.2.3, the runtime's StepScheduler);
    # cycles turning above the threshold are not classified by the runtime, so they are never kept
    threshold = Settings().tactile.turn_threshold_rad_s
    after_turn = [rec.meta["after_turn_rad_s"] for rec in ds.records]
    assert any(a != 0 for a in after_turn) and any(a == 0 for a in after_turn)
    assert all(abs(rec.turn_rad_s) <= threshold for rec in ds.records)
    assert summary["skipped"]["turning step"] >= 1


@pytest.mark.slow
def test_collect_warmup_and_straight_only(tmp_path):
    from server.terrain.collect import collect

    path, stats = collect(load_world("lab"), 4, tmp_path, seed=5, episode_cycles=2, warmup_cycles=1, turn_mix=0.0)
    ds = read_dataset(path)
    assert [r.meta["station"] for r in ds.records] == ["road", "road", "left", "left"]
    assert {r.label for r in ds.records} == {"wood", "pillows"}
    # per episode: the first step after the standstill (the runtime never classifies it), then one warm-up cycle
    assert stats.skipped == {"first step": 2, "warm-up": 2} and all(r.meta["after_turn_rad_s"] == 0 for r in ds.records)


def test_collect_refuses_bad_arguments(tmp_path, capsys):
    assert main(["terrain", "collect", "--world", "nowhere", "--cycles", "3", "--out", str(tmp_path)]) == 2
    assert "unknown world 'nowhere'" in capsys.readouterr().err
    assert main(["terrain", "collect", "--cycles", "0", "--out", str(tmp_path), "--no-progress"]) == 2
    assert "--cycles must be >= 1" in capsys.readouterr().err


def test_collect_refuses_an_unknown_station_before_walking(tmp_path, capsys):
    out = tmp_path / "ds"
    args = ["terrain", "collect", "--cycles", "5", "--out", str(out), "--stations", "left_cross,ditch"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "--stations: unknown ditch" in err and "right_cross" in err
    assert not out.exists()  # nothing recorded, no empty dataset file


def test_collect_itself_refuses_unknown_or_no_stations_before_the_simulator_starts(tmp_path):
    from server.terrain.collect import collect

    world = load_world("lab")
    with pytest.raises(ValueError, match=r"unknown ditch \(known: road, .*right_cross\)"):
        collect(world, 3, tmp_path / "a", stations=("road", "ditch"))
    with pytest.raises(ValueError, match=r"unknown \(none given\)"):
        collect(world, 3, tmp_path / "b", stations=())
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


@pytest.mark.slow
def test_a_crossings_session_walks_the_left_border_and_labels_what_the_feet_stand_on(tmp_path):
    """Left crossings on park-gravel (≈ 10-20 s): every cycle labelled by ground truth, left side only."""
    from server.terrain.collect import collect

    world = load_world("park-gravel")
    path, stats = collect(world, 8, tmp_path, seed=9, stations=("left_cross",), session="x")
    ds = read_dataset(path)
    assert len(ds.records) == 8 == sum(stats.kept.values())
    park = ClassMap(road=frozenset({"asphalt"}))
    for rec in ds.records:
        assert rec.meta["station"] == "left_cross"
        assert rec.label == rec.meta["sub_terrain"] and rec.meta["true_class"] == park.generic(rec.label)
        # the left verge (gravel) or its border or the road: never the right side's grass
        assert rec.label in {"asphalt", "gravel", "gravel-asphalt"}
    assert {rec.label for rec in ds.records} - {"asphalt"}, "the crossings never reached the verge"


def test_an_episode_whose_robot_faults_is_given_up_and_the_collection_goes_on(tmp_path, monkeypatch):
    """A fault latched mid-episode (here: once, 8 s into the walk, as if the robot tipped over)
    halts the gait; the collector puts the robot down at the next station and finishes."""
    import server.robot.sim.backend as backend
    from server.terrain.collect import collect

    real, fired = backend.physics_fault, list[bool]()

    def once(x, y, roll, pitch, **kw):
        if not fired and backend_time[0] > 8.0:
            fired.append(True)
            return "tipped over: roll 84°, pitch 0° (limit 60°); place the robot again"
        return real(x, y, roll, pitch, **kw)

    backend_time = [0.0]
    original_check = backend.SimBackend._check

    def check(self):
        backend_time[0] = self.sim.time
        original_check(self)

    monkeypatch.setattr(backend, "physics_fault", once)
    monkeypatch.setattr(backend.SimBackend, "_check", check)
    path, stats = collect(load_world("park-straight"), 6, tmp_path, seed=1, session="x")
    assert fired and stats.skipped["episode faulted"] == 1
    assert len(read_dataset(path).records) == 6 == sum(stats.kept.values())
