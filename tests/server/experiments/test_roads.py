"""`hexroad bench roads`: rows equal `sim follow`'s, a rerun resumes, the table from given rows."""

import json

import pytest

from server.cli.main import main
from server.config.settings import Settings
from server.experiments.follow import follow
from server.experiments.roads import append_row, parse_grid, plan, read_rows, row_key, with_values
from server.experiments.roads_table import markdown, summarise
from server.experiments.scenario import load_scenario

IDENTITY = {"seconds_override", "grid", "config", "settings_hash", "commit"}


def _row(scenario, controller, seed, on, lat, ended, switches, heading, grid=None):
    return {
        "scenario": scenario,
        "controller": controller,
        "seed": seed,
        "on_road_fraction": on,
        "max_lateral_m": lat,
        "ended_on_road": ended,
        "switches": switches,
        "final_heading_error_deg": heading,
        "grid": grid or {},
    }


def test_the_table_is_computed_from_the_given_rows():
    rows = [
        _row("lid", "fused", 1, 0.8, 1.0, True, 2, -12.4),
        _row("lid", "fused", 0, 0.6, 1.5, False, 1, 3.0),
        _row("lid", "visual", 0, 0.5, 2.0, False, 0, 20.0),
        _row("lid", "fused", 2, 0.7, 0.5, True, 3, 0.6),
    ]
    fused, visual = summarise(rows)
    assert (fused["scenario"], fused["controller"], fused["runs"], fused["seeds"]) == ("lid", "fused", 3, [0, 1, 2])
    assert fused["on_road_mean"] == pytest.approx(0.7)  # (0.6 + 0.8 + 0.7) / 3
    assert fused["on_road_worst"] == 0.6
    assert fused["max_lateral_mean_m"] == pytest.approx(1.0)  # (1.5 + 1.0 + 0.5) / 3
    assert fused["max_lateral_worst_m"] == 1.5
    assert fused["ended_on_road"] == 2
    assert fused["switches"] == [1, 2, 3] and fused["final_heading_error_deg"] == [3.0, -12.4, 0.6]
    assert visual["runs"] == 1 and visual["on_road_worst"] == 0.5 and visual["ended_on_road"] == 0
    table = markdown([fused, visual])
    assert "| lid | fused | 3 (0, 1, 2) | 0.70 (0.60) | 1.00 (1.50) | 2/3 | 1, 2, 3 | +3, -12, +1 |" in table
    assert "grid" not in table.splitlines()[0]


def test_grid_points_are_lines_of_their_own():
    rows = [_row("lid", "fused", 0, 0.8, 1.0, True, 2, 0.0, {"vision.forward_speed": v}) for v in ("constant", "path")]
    lines = summarise(rows)
    assert [g["grid"] for g in lines] == ["vision.forward_speed=constant", "vision.forward_speed=path"]
    assert "| grid |" in markdown(lines)


def test_settings_files_are_lines_of_their_own_with_a_config_column():
    rows = [{**_row("lid", "fused", 0, 0.9, 1.0, True, 2, 0.0), "config": "default"}]
    rows.append({**_row("lid", "fused", 0, 0.7, 1.2, True, 2, 5.0), "config": "seed"})
    lines = summarise(rows)
    assert [(g["config"], g["on_road_mean"]) for g in lines] == [("default", 0.9), ("seed", 0.7)]
    table = markdown(lines)
    assert table.splitlines()[0].startswith("| scenario | controller | config |")
    assert "| lid | fused | seed | 1 (0) | 0.70 (0.70) |" in table
    assert "config" not in markdown(summarise(rows[:1])).splitlines()[0]  # the default alone: no column


def test_grid_values_set_dotted_settings_and_equal_settings_hash_alike():
    grid = parse_grid(["fusion.confirm_cycles=1,2", "vision.forward_speed=path"])
    assert grid == {"fusion.confirm_cycles": ["1", "2"], "vision.forward_speed": ["path"]}
    specs = plan(["lid"], ["fused"], [0, 1], Settings(), grid)
    assert len(specs) == 4
    assert {s.settings["fusion"]["confirm_cycles"] for s in specs} == {1, 2}
    default = plan(["lid"], ["fused"], [0], Settings())[0]
    explicit = plan(["lid"], ["fused"], [0], Settings(), parse_grid(["fusion.confirm_cycles=2"]))[0]
    assert default.settings_hash == explicit.settings_hash  # the default value, set or not: the same run
    assert default.settings_hash != specs[0].settings_hash
    with pytest.raises(ValueError, match=r"fusion\.nope"):
        with_values(Settings(), {"fusion.nope": "1"})
    with pytest.raises(ValueError, match="confirm_cycles"):
        with_values(Settings(), {"fusion.confirm_cycles": "zero"})
    with pytest.raises(ValueError, match="--grid"):
        parse_grid(["confirm_cycles=1"])


def test_a_torn_last_line_is_skipped_and_the_next_row_starts_a_line_of_its_own(tmp_path):
    out = tmp_path / "r.jsonl"
    append_row(out, {"a": 1})
    with out.open("a") as f:
        f.write('{"a": 2, "cyc')  # killed in the middle of a write
    assert read_rows(out) == [{"a": 1}]
    append_row(out, {"a": 3})
    assert read_rows(out) == [{"a": 1}, {"a": 3}]


@pytest.mark.slow
@pytest.mark.xdist_group("ray")  # one local Ray at a time (tests/server/terrain/test_rebuild.py)
def test_rows_equal_sim_follow_and_a_rerun_skips_the_finished_runs(tmp_path, capsys):
    out = tmp_path / "roads.jsonl"
    argv = ["bench", "roads", "--scenarios", "lid", "--controllers", "tactile,visual", "--seeds", "3"]
    argv += ["--seconds", "8", "--workers", "1", "--out", str(out), "--plots", str(tmp_path / "fig"), "--json"]
    assert main(argv) == 0
    first = json.loads(capsys.readouterr().out)
    assert (first["runs"], first["ran"], first["skipped"]) == (2, 2, 0)
    rows = read_rows(out)
    assert sorted(r["controller"] for r in rows) == ["tactile", "visual"]
    for row in rows:  # lockstep runs are deterministic by seed: the row is `sim follow`'s result
        ref, _ = follow(row["controller"], scenario=load_scenario("lid"), seconds=8, seed=3, settings=Settings())
        assert {k: v for k, v in row.items() if k not in IDENTITY | {"real_time_factor"}} == {
            k: v for k, v in ref.items() if k != "real_time_factor"
        }
        assert row["seconds_override"] == 8 and len(row["settings_hash"]) == 12
    assert [g["controller"] for g in first["table"]] == ["tactile", "visual"]
    assert first["plots"] and (tmp_path / "fig" / "lid_tactile_seed3.png").exists()

    assert main(argv) == 0  # a rerun: every key is in the file, nothing runs (Ray is not even started)
    again = json.loads(capsys.readouterr().out)
    assert (again["ran"], again["skipped"]) == (0, 2) and again["table"] == first["table"]
    assert [row_key(r) for r in read_rows(out)] == [row_key(r) for r in rows]

    # the default value asked for by --grid is the same run, labelled as asked; --no-run runs nothing
    assert main([*argv, "--seeds", "3,4", "--grid", "fusion.confirm_cycles=2", "--no-run"]) == 0
    grid = json.loads(capsys.readouterr().out)
    assert (grid["runs"], grid["ran"], grid["missing"]) == (4, 0, 2)
    assert [g["grid"] for g in grid["table"]] == ["fusion.confirm_cycles=2"] * 2
