"""bench terrain-model: the recipe's sessions on Ray equal `terrain collect`'s, a rerun skips them."""

from pathlib import Path

import pytest

from server.config.settings import Settings
from server.terrain.rebuild import (
    CROSSING_RECIPE,
    RECIPE,
    WORLDS,
    Session,
    collect_all,
    collect_session,
    missing,
    sessions,
    write_atomically,
)

pytestmark = pytest.mark.xdist_group("ray")  # one local Ray at a time


def test_the_recipe_is_the_shipped_models_1240_cycles_over_its_four_training_worlds():
    from server.robot.sim.world import WORLDS_DIR
    from server.terrain.dataset import default_model_path, load_model

    assert sum(n for _, n in RECIPE + CROSSING_RECIPE) * len(WORLDS) == 1240
    # the shipped model's worlds; the suite's later worlds (park-bend-left, ...) are held out of it
    assert set(WORLDS) == {"lab", "park-straight", "park-curved", "park-gravel"}
    assert set(WORLDS) <= {p.stem for p in WORLDS_DIR.glob("*.toml")}
    names = [s.name for s in sessions()]
    assert len(set(names)) == len(WORLDS) * (len(RECIPE) + len(CROSSING_RECIPE))
    assert sum(s.crossings for s in sessions()) == len(WORLDS) * len(CROSSING_RECIPE)
    assert "park-gravel-crossings-seed7" in names and "park-gravel-seed7" not in names
    assert load_model(default_model_path()).metadata["n_cycles"] == 1240  # the shipped model is this recipe's


def test_a_session_collected_on_ray_equals_the_same_session_collected_here_and_is_not_collected_again(
    tmp_path: Path,
):
    todo = [Session("park-straight", 1, 6)]
    assert missing(todo, tmp_path) == todo
    seen: list[str] = []
    collect_all(todo, tmp_path, Settings(), workers=1, on_done=lambda name, stats: seen.append(name))
    assert seen == ["park-straight-seed1"] and missing(todo, tmp_path) == []
    assert [p.name for p in tmp_path.iterdir()] == ["park-straight-seed1.jsonl"]  # no temp file left
    _, blob, stats = collect_session(todo[0], Settings().model_dump(mode="json"))
    assert (tmp_path / "park-straight-seed1.jsonl").read_bytes() == blob  # deterministic by seed
    assert sum(stats["kept"].values()) == 6


def test_an_interrupted_write_leaves_the_old_file_and_no_temp_file(tmp_path: Path, monkeypatch):
    target = tmp_path / "s.jsonl"
    write_atomically(target, b"old\n")

    def killed(fd: int) -> None:
        raise KeyboardInterrupt  # Ctrl-C between the write and the rename

    monkeypatch.setattr("server.terrain.rebuild.os.fsync", killed)
    with pytest.raises(KeyboardInterrupt):
        write_atomically(target, b"new\n")
    assert target.read_bytes() == b"old\n" and [p.name for p in tmp_path.iterdir()] == ["s.jsonl"]
