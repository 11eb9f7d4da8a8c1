"""`hexroad bench all`'s README section rendered from stored results files (no runs)."""

import json

import pytest

from server.experiments.roads_table import summarise
from server.results.recipes import BY_NAME
from server.results.render import BEGIN, END, NOT_RUN, render, rewrite, split
from server.results.store import parse_json, parse_pytest, read_record, write_atomic

MACHINE = {"cpu": "Test CPU", "cores": 2, "ram_gib": 24.0, "arch": "x86_64", "python": "3.11.7"}


def record(name, output, commit="abc1234", quick=False, command=None):
    return {
        "recipe": name,
        "command": command or BY_NAME[name].command(quick),
        "quick": quick,
        "commit": commit,
        "dirty": False,
        "machine": MACHINE,
        "load_before": [0.5, 1, 1],
        "load_after": [1.25, 1, 1],
        "output": output,
    }


TERRAIN = {
    "cycles": 200,
    "features_ms": {"median": 0.51, "p95": 4.69},
    "predict_ms": {"median": 0.227, "p95": 0.5},
    "total_ms": {"median": 0.752, "p95": 5.024},
    "target_ms": 2.0,
}
BUS = {
    "baud": 1000000,
    "reads_per_s": 2468.8,
    "front_leg_hz": 380.7,
    "all_servos_hz": 122.7,
    "timeouts": 10,
    "corrupt": 0,
}
PHOTOS = {
    "folder_shown": "../shared/data/roads",
    "summary": {
        "shadowed": {"n": 22, "colour": 0.624, "intrinsic": 0.646},
        "not_shadowed": {"n": 27, "colour": 0.635, "intrinsic": 0.63},
    },
}


def table_rows(section):
    return [ln for ln in section.splitlines() if ln.startswith("| ") and not ln.startswith("| what |")]


def test_rows_quote_the_output_with_command_commit_and_load():
    recipes = [BY_NAME["terrain"], BY_NAME["bus"], BY_NAME["photos"]]
    records = {"terrain": record("terrain", TERRAIN), "bus": record("bus", BUS), "photos": record("photos", PHOTOS)}
    stale = {"bus": "measured at abc1234; the code has changed since"}
    out = render(recipes, records, stale=lambda r: stale.get(r["recipe"]))
    assert table_rows(out) == [
        "| terrain features + prediction per gait cycle (`hexroad bench terrain --json`) | 0.75 ms median, 5.02 ms "
        "p95 (features 0.51, prediction 0.23 ms median; 200 cycles) (abc1234; load 0.5 → 1.25) | ≤ 2 ms |",
        "| bus emulator at 1 Mbaud: front-leg sweeps (`hexroad bench bus --json`) | 381 Hz (2469 reads/s; all 18 "
        "servos 123 Hz; 10 timeouts, 0 corrupt) (**measured at abc1234; the code has changed since**: abc1234; "
        "load 0.5 → 1.25) | ≥ 100 Hz (seed: ~20 Hz) |",
        "| road IoU on the shared real photographs in `../shared/data/roads`, shadowed (lower half): intrinsic / "
        "colour (`hexroad bench photos --json`) | 0.646 / 0.624 (22 images) (abc1234; load 0.5 → 1.25) | "
        "intrinsic > colour |",
        "| road IoU on the shared real photographs in `../shared/data/roads`, not shadowed (lower half): intrinsic "
        "/ colour (`hexroad bench photos --json`) | 0.630 / 0.635 (27 images) (abc1234; load 0.5 → 1.25) |  |",
    ]
    assert "`bench all` measured on: 2-core Test CPU, 24.0 GiB, Python 3.11.7." in out


def test_a_quick_record_says_so_and_names_its_own_command():
    rec = record("bus", BUS, quick=True)
    (row,) = table_rows(render([BY_NAME["bus"]], {"bus": rec}))
    assert "(`hexroad bench bus --seconds 0.3 --json`)" in row
    assert "**quick smoke run, not the figure**" in row


def test_a_record_measured_with_a_settings_file_names_it():
    rec = {**record("bus", BUS), "config": "slow.toml"}
    (row,) = table_rows(render([BY_NAME["bus"]], {"bus": rec}))
    assert "(abc1234; load 0.5 → 1.25; settings from slow.toml, not the defaults)" in row


def test_a_recipe_without_results_keeps_the_earlier_figure_marked_or_says_it_was_never_measured():
    soak = BY_NAME["soak"]
    previous = f"| soak, 600 s (`{soak.command().removeprefix('hexroad ')}`, 6eef7bc) | 0 crashes | 0 lost |\n"
    (kept,) = table_rows(render([soak], {}, previous))
    assert kept == f"| soak, 600 s (`bench soak --seconds 600 --json`, 6eef7bc) | {NOT_RUN}0 crashes | 0 lost |"
    (again,) = table_rows(render([soak], {}, kept))  # rendering twice marks once
    assert again == kept
    (never,) = table_rows(render([soak], {}, ""))
    assert "not measured yet: `hexroad bench all --only soak`" in never


def test_the_roads_table_is_a_block_after_the_main_table():
    run = {"scenario": "lid", "controller": "fused", "on_road_fraction": 0.8, "max_lateral_m": 0.97}
    runs = [{**run, "seed": k, "ended_on_road": True, "switches": 2, "final_heading_error_deg": -10.0} for k in (0, 1)]
    rec = record("roads", {"runs": 2, "ran": 2, "skipped": 0, "wall_s": 100.0, "workers": 2, "table": summarise(runs)})
    out = render([BY_NAME["roads"]], {"roads": rec})
    head = f"`{BY_NAME['roads'].command()}` (recipe `roads`; abc1234; load 0.5 → 1.25):"
    assert head in out
    assert "| lid | fused | 2 (0, 1) | 0.80 (0.80) | 0.97 (0.97) | 2/2 | 2, 2 | -10, -10 |" in out
    assert out.index("| what |") < out.index(head)
    # without its results file the block stands as the section had it
    assert render([BY_NAME["roads"]], {}, out).count(head) == 1


def test_rewrite_replaces_only_between_the_markers(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{BEGIN}\nold table\n{END}\nafter\n")
    text = rewrite(readme, "\nnew\n")
    assert text == f"intro\n{BEGIN}\nnew\n{END}\nafter\n"


@pytest.mark.parametrize(
    "text, error",
    [("no markers", "expected one"), (f"{BEGIN}{BEGIN}{END}", "expected one"), (f"{END}x{BEGIN}", "comes before")],
)
def test_bad_markers_are_named(text, error):
    with pytest.raises(ValueError, match=error):
        split(text, "README.md")


def test_read_record_names_a_corrupt_or_foreign_file(tmp_path):
    assert read_record(tmp_path, "bus") is None
    (tmp_path / "bus.json").write_text('{"recipe": "bus", "comm')
    with pytest.raises(ValueError, match=r"bus\.json: corrupt results file"):
        read_record(tmp_path, "bus")
    (tmp_path / "bus.json").write_text(json.dumps(record("terrain", TERRAIN)))
    with pytest.raises(ValueError, match="holds recipe 'terrain', not 'bus'"):
        read_record(tmp_path, "bus")
    (tmp_path / "bus.json").write_text(json.dumps({"recipe": "bus"}))
    with pytest.raises(ValueError, match="no command, output, commit, quick"):
        read_record(tmp_path, "bus")


def test_write_atomic_leaves_the_old_file_whole_when_the_rename_fails(tmp_path, monkeypatch):
    path = tmp_path / "README.md"
    path.write_text("old")

    def fail(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr("server.results.store.os.replace", fail)
    with pytest.raises(OSError, match="disk full"):
        write_atomic(path, "new")
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["README.md"]  # no temporary file left


def test_parse_json_reads_an_indented_object_or_the_last_line():
    assert parse_json('{\n  "a": 1\n}\n') == {"a": 1}
    assert parse_json('progress\n{"a": 2}\n') == {"a": 2}
    assert parse_json('serving at http://x\n{"a": {"b": 1}}\n{\n "c": [1,\n  2]\n}\n') == {"c": [1, 2]}
    with pytest.raises(ValueError, match="no JSON object"):
        parse_json('{"a": 1}\ntrailing words\n')
    with pytest.raises(ValueError, match="no JSON object"):
        parse_json("Traceback ...\n")


def test_parse_pytest_reads_the_summary_and_the_fuzz_count():
    text = "..\nschemathesis: 200 requests\nschemathesis: 124 requests\n2 passed, 1 skipped in 217.3s\n"
    out = parse_pytest(text, {"schemathesis_requests": r"schemathesis: (\d+) requests", "other": r"x (\d)"})
    assert (out["passed"], out["failed"], out["skipped"], out["pytest_s"]) == (2, 0, 1, 217.3)
    assert out["schemathesis_requests"] == 324 and out["other"] is None
    assert parse_pytest("==== 1 failed, 3 passed, 2 errors in 9.01s (0:00:09) ====")["failed"] == 3
    with pytest.raises(ValueError, match="no pytest summary"):
        parse_pytest("collected 0 items\n")


def test_a_browsers_error_is_said_in_the_serve_long_row():
    from server.results.rows import serve_long_rows

    out = {
        "seconds": 300.0,
        "world": "park-straight",
        "rest_poll_hz": 20.0,
        "cycles_classified_on_road": 139,
        "predicted_on_fraction": 1.0,
        "gait_rate_hz": 50.02,
        "gait_ticks_per_wall_s": 42.71,
        "real_time_factor": 0.854,
        "tick_lateness_p50_ms": 1.15,
        "tick_lateness_p99_ms": 20.6,
        "rest_p50_ms": 51.4,
        "rest_p99_ms": 75.5,
    }
    error = (
        "Traceback ...\nplaywright._impl._errors.TimeoutError: Page.screenshot: Timeout 120000ms exceeded.\n"
        "Call log:\n  - taking page screenshot\n"
    )
    ((what, figure, _),) = serve_long_rows({**out, "browsers": {"error": error}})
    assert "headless Chromium" in what
    assert figure.startswith(
        "the browsers' process ended in an error (playwright._impl._errors.TimeoutError: "
        "Page.screenshot: Timeout 120000ms exceeded.); **139 of 139**"
    )
    ((_, clean, _),) = serve_long_rows({**out, "browsers": {"pages": ["u"], "screenshot": "s.png"}})
    assert clean.startswith("**139 of 139** classified on-road cycles predicted On")
    missed = {"pages": ["u"], "screenshot": None, "screenshot_error": "Timeout 120000ms exceeded."}
    ((_, shot, _),) = serve_long_rows({**out, "browsers": missed})
    assert shot.startswith("the rerun viewer's screenshot was not taken (Timeout 120000ms exceeded.); **139 of 139**")


def test_the_learn_row_counts_the_kept_rounds_only():
    """A round repeated (by ground truth) or faulted (the robot tipped over) was set aside: the row
    counts the terrains and cycles the model was trained on, not the tries."""
    from server.results.rows import learn_rows

    def rnd(phase, terrain, cycles, on, **extra):
        return {"phase": phase, "terrain": terrain, "round": 1, "cycles": cycles,
                "on_terrain_by_ground_truth": on, "repeated": False, **extra}  # fmt: skip

    out = {
        "world": "lab", "seed": 6, "wall_s": 262.4, "validation_accuracy": 0.925, "svm_gamma": 0.001,
        "svm_c": 1.0, "result": {"cv_accuracy": 0.95},
        "rounds": [
            rnd("train", "wood", 30, 30),
            rnd("train", "pillows", 8, 8, repeated=True, faulted="round interrupted: world: the robot left"),
            rnd("train", "pillows", 30, 30),
            rnd("train", "pillows-wood", 30, 9, repeated=True),
            rnd("train", "pillows-wood", 30, 27),
            rnd("validate", "wood", 10, 10),
            rnd("validate", "pillows", 10, 2, repeated=True),
            rnd("validate", "pillows", 10, 10),
        ],
    }  # fmt: skip
    ((what, figure, _),) = learn_rows(out)
    assert "3 terrains x 30 cycles (lab, seed 6)" in what
    assert figure.startswith("262 s wall; 87 of 90 cycles on their terrain; CV 95.0 %")
    assert "validation walk (20 cycles with turning steps) 92.5 %" in figure
