"""The runs file of a resumed recipe keeps only the rows of the commit it is measured at."""

import json

from server.results.store import ROOT, keep_rows_of, out_file


def test_out_file_is_the_runs_file_the_command_resumes():
    argv = ["python", "-m", "server.cli.main", "bench", "roads", "--out", "results/roads.jsonl", "--json"]
    assert out_file(argv) == ROOT / "results" / "roads.jsonl"
    assert out_file(["pytest", "-q"]) is None
    assert out_file(["bench", "terrain-model", "--out", "results/terrain-data"]) is None  # not a runs file


def test_rows_of_another_commit_dirty_ones_and_a_torn_line_are_dropped(tmp_path):
    head = "a" * 40
    rows = [
        {"scenario": "lid", "seed": 0, "commit": head},
        {"scenario": "lid", "seed": 1, "commit": "b" * 40},  # older code: would be resumed as if current
        {"scenario": "lid", "seed": 2, "commit": head + "-dirty"},  # uncommitted code
        {"scenario": "lid", "seed": 3, "commit": head},
    ]
    path = tmp_path / "runs.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in rows) + '{"scenario": "lid", "se')  # a killed write
    assert keep_rows_of(path, head) == 3
    assert [json.loads(ln)["seed"] for ln in path.read_text().splitlines()] == [0, 3]
    assert keep_rows_of(path, head) == 0  # nothing more to drop: the file is left as it is
    assert keep_rows_of(tmp_path / "absent.jsonl", head) == 0
