"""`hexroad terrain train|eval` and `hexroad bench terrain` on synthetic datasets."""

import json

import numpy as np

from perception.terrain.synthetic import synthetic_cycle
from server.cli.main import main
from server.terrain.dataset import DatasetWriter

PARK = ["asphalt", "grass", "asphalt-grass", "grass-asphalt"]


def make(d, counts, seed=0, session="s"):
    rng = np.random.default_rng(seed)
    with DatasetWriter(d, world="synthetic", session=session) as w:
        for lab, n in counts.items():
            for i in range(n):
                w.write(synthetic_cycle(lab, rng, index=i), lab)


def test_train_then_eval_json(tmp_path, capsys):
    make(tmp_path / "train", dict.fromkeys(PARK, 12))
    make(tmp_path / "test", dict.fromkeys(PARK, 6), seed=1)
    model = tmp_path / "m.skops"
    assert main(["terrain", "train", str(tmp_path / "train"), "--cv", "2", "--out", str(model), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["labels"] == ["On", "Off", "Off_left", "Off_right"]
    assert out["accuracy"] >= 0.95 and min(out["per_class_recall"].values()) >= 0.9
    assert np.asarray(out["confusion"]).sum() == 48 and out["n_cycles"] == 48
    assert model.exists() and (tmp_path / "m.skops.cv.png").read_bytes()[:4] == b"\x89PNG"
    assert "per generic class" in (tmp_path / "m.skops.cv.txt").read_text()
    assert main(["terrain", "eval", str(model), str(tmp_path / "test"), "--json"]) == 0
    ev = json.loads(capsys.readouterr().out)
    assert ev["kind"] == "evaluation" and ev["n_cycles"] == 24 and ev["accuracy"] >= 0.9
    assert set(ev["per_class_recall"]) == {"On", "Off", "Off_left", "Off_right"}


def test_eval_reports_accuracy_by_turn_rate_when_the_cycles_turn(tmp_path, capsys):
    make(tmp_path / "train", dict.fromkeys(PARK, 12))
    model = tmp_path / "m.skops"
    assert main(["terrain", "train", str(tmp_path / "train"), "--out", str(model)]) == 0
    capsys.readouterr()
    assert main(["terrain", "eval", str(model), str(tmp_path / "train"), "--json"]) == 0
    assert "by_turn" not in json.loads(capsys.readouterr().out)  # straight cycles only: no table
    rng = np.random.default_rng(3)
    with DatasetWriter(tmp_path / "turn", world="synthetic", session="t") as w:
        for i, rate in enumerate([0.0, 0.0, 0.03, -0.03, 0.03, 0.09, -0.2]):
            w.write(synthetic_cycle("asphalt", rng, index=i, turn_rad_s=rate), "asphalt")
    capsys.readouterr()
    assert main(["terrain", "eval", str(model), str(tmp_path / "turn"), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["by_turn"]
    assert [(r["lo_rad_s"], r["n"]) for r in rows] == [
        (0.0, 2),
        (0.02, 3),
        (0.07, 1),
        (0.13, 1),
    ]  # |turn|, bins [lo, hi)
    assert main(["terrain", "eval", str(model), str(tmp_path / "turn")]) == 0
    assert "accuracy by |turn rate|" in capsys.readouterr().out


def test_too_few_cycles_names_label_and_file(tmp_path, capsys):
    make(tmp_path / "d", {"asphalt": 8, "grass": 3})
    rc = main(["terrain", "train", str(tmp_path / "d"), "--out", str(tmp_path / "m.skops")])
    err = capsys.readouterr().err
    assert rc == 2 and "too few cycles: 'grass' has 3" in err and "s.jsonl" in err
    assert not (tmp_path / "m.skops").exists()


def test_eval_refuses_bad_model_file(tmp_path, capsys):
    make(tmp_path / "d", {"asphalt": 5, "grass": 5})
    bad = tmp_path / "x.skops"
    bad.write_text("not a model")
    assert main(["terrain", "eval", str(bad), str(tmp_path / "d")]) == 2
    assert f"{bad}: not a readable terrain model" in capsys.readouterr().err


def test_train_reports_truncated_record_and_goes_on(tmp_path, capsys):
    make(tmp_path / "d", {"asphalt": 6, "grass": 6})
    f = tmp_path / "d" / "s.jsonl"
    with open(f, "a") as fh:
        fh.write('{"format": "hexroad-terrain-cy')
    assert (
        main(["terrain", "train", str(tmp_path / "d"), "--cv", "0", "--out", str(tmp_path / "m.skops"), "--json"]) == 0
    )
    cap = capsys.readouterr()
    assert "s.jsonl:13: skipped: truncated last record" in cap.err
    assert json.loads(cap.out)["n_cycles"] == 12


def test_bench_terrain(capsys):
    assert main(["bench", "terrain", "--cycles", "10", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["cycles"] == 10 and out["target_ms"] == 2.0
    assert out["features_ms"]["median"] > 0 and out["predict_ms"]["median"] > 0
    assert out["cycles_per_prediction"] == 1  # the runtime's window, as the settings give it


def test_bench_terrain_times_the_seeds_three_cycle_window_under_its_config(capsys, monkeypatch):
    # main() sets HEXROAD_CONFIG for the process (its Ray workers read it): unset again after the test
    monkeypatch.setenv("HEXROAD_CONFIG", "")
    monkeypatch.delenv("HEXROAD_CONFIG")
    assert main(["--config", "seed.toml", "bench", "terrain", "--cycles", "4", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["cycles_per_prediction"] == 3
