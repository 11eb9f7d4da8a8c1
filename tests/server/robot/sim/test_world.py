"""World files: the shipped ones load; bad ones get one line naming the file and the field; Eq. 4.1."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from server.robot.sim.world import WorldError, generic_class, load_world, shipped_worlds, world_from_dict

REPO = Path(__file__).resolve().parents[4]

GOOD = """
[world]
name = "t"
[road]
terrain = "asphalt"
width_m = 1.0
points = [[-2.0, 0.0], [6.0, 0.0]]
[verge]
left = "grass"
right = "dirt"
[start]
pose = [0.0, 0.0, 0.0]
"""


def test_the_shipped_worlds_load():
    names = shipped_worlds()
    assert {"park-straight", "park-curved", "lab", "park-gravel"} <= set(names)
    for name in names:
        w = load_world(name)
        assert w.length_m > 5 and w.contains(*w.spec.start.pose[:2])
        assert w.road_terrain in w.terrain_names


def test_ground_truth_queries_on_park_straight():
    w = load_world("park-straight")  # road y in [-1, 1], grass left, dirt right
    assert w.terrain_at(np.array([[1.0, 0.0], [1.0, 0.9], [1.0, 1.1], [1.0, -1.1]])) == [
        "asphalt",
        "asphalt",
        "grass",
        "dirt",
    ]
    lateral, arc, heading = w.road_frame(np.array([[2.0, 0.3]]))
    assert lateral[0] == pytest.approx(0.3) and arc[0] == pytest.approx(5.0) and heading[0] == pytest.approx(0.0)
    gravel = load_world("park-gravel")
    assert gravel.terrain_at(np.array([[0.0, 1.3]])) == ["gravel"]


@pytest.mark.parametrize(
    "on, cls",
    [
        ([1, 1, 1, 1, 1, 1], "On"),
        ([0, 0, 0, 0, 0, 0], "Off"),
        ([0, 1, 1, 1, 1, 1], "Off_left"),
        ([0, 0, 0, 1, 1, 1], "Off_left"),
        ([1, 1, 1, 1, 0, 1], "Off_right"),
        ([1, 1, 1, 0, 0, 0], "Off_right"),
        ([0, 1, 1, 1, 0, 1], "Off"),  # feet off on both sides
        ([1, 0, 1, 0, 1, 1], "Off"),
    ],
)
def test_generic_class_truth_table_eq_4_1(on, cls):
    """Legs LF, LM, LR, RF, RM, RR: left feet off and right on = Off_left, and the mirror."""
    assert generic_class(np.array(on, dtype=bool)) == cls


def _bad(tmp_path, old, new):
    assert old in GOOD
    p = tmp_path / "bad.toml"
    p.write_text(GOOD.replace(old, new))
    return p


BAD = [
    ('left = "grass"', 'left = "lava"', "verge.left", "unknown terrain 'lava'"),
    ('terrain = "asphalt"', 'terrain = "ice"', "road.terrain", "unknown terrain 'ice'"),
    ("width_m = 1.0", "width_m = -0.5", "road.width_m", "greater than 0"),
    ("points = [[-2.0, 0.0], [6.0, 0.0]]", "points = []", "road.points", "at least 2 points"),
    ("pose = [0.0, 0.0, 0.0]", "pose = [50.0, 0.0, 0.0]", "start.pose", "off the map"),
    ('name = "t"', 'name = "t', "malformed TOML", "line"),
]


@pytest.mark.parametrize("old, new, field, msg", BAD, ids=[b[2] for b in BAD])
def test_bad_world_files_name_the_field_and_the_file(tmp_path, old, new, field, msg):
    p = _bad(tmp_path, old, new)
    with pytest.raises(WorldError) as e:
        load_world(p)
    text = str(e.value)
    assert str(p) in text and field in text and msg in text and "\n" not in text


@pytest.mark.parametrize("old, new, field, msg", BAD, ids=[b[2] for b in BAD])
def test_hexroad_sim_walk_with_a_bad_world_prints_one_line_and_exits_2(
    tmp_path, capsys, monkeypatch, old, new, field, msg
):
    from server.cli.main import main

    monkeypatch.delenv("HEXROAD_DEBUG", raising=False)
    p = _bad(tmp_path, old, new)
    assert main(["sim", "walk", "--world", str(p), "--seconds", "1"]) == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hexroad: error: ")
    assert str(p) in lines[0] and field in lines[0] and msg in lines[0]
    assert out == ""


def test_the_console_script_shows_no_traceback(tmp_path):
    p = _bad(tmp_path, "width_m = 1.0", "width_m = -0.5")
    env = {k: v for k, v in os.environ.items() if k != "HEXROAD_DEBUG"}
    r = subprocess.run(
        [sys.executable, "-m", "server.cli.main", "sim", "walk", "--world", str(p), "--seconds", "1"],
        capture_output=True,
        text=True,
        cwd=REPO,
        env=env,
        timeout=120,
    )
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip() == f"hexroad: error: {p}: road.width_m: Input should be greater than 0"


def test_unknown_world_name_lists_the_shipped_ones():
    with pytest.raises(WorldError, match="park-straight"):
        load_world("no-such-world")


def test_unknown_keys_are_refused():
    with pytest.raises(WorldError, match=r"road.colour"):
        world_from_dict({"road": {"points": [[0, 0], [1, 0]], "colour": "red"}})


def test_missing_points_names_the_field():
    with pytest.raises(WorldError, match=r"road.points: Field required"):
        world_from_dict({"road": {"width_m": 1.0}}, "x.toml")
