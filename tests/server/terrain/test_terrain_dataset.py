"""Terrain dataset files: round trip, crash safety (kill -9), bad input, model files."""

import itertools
import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from perception.terrain import classifier as C
from perception.terrain.dataset import RECORD_FORMAT, DatasetError
from perception.terrain.features import FEATURE_VERSION, cycle_features
from perception.terrain.synthetic import synthetic_cycle
from server.terrain.dataset import DatasetWriter, load_features, load_model, read_dataset, save_model

REPO = Path(__file__).resolve().parents[3]


def write_some(d, labels, session="s1", seed=0, world="w"):
    rng = np.random.default_rng(seed)
    with DatasetWriter(d, world=world, session=session) as w:
        cycles = [synthetic_cycle(lab, rng, index=i, turn_rad_s=0.01 * i) for i, lab in enumerate(labels)]
        for c, lab in zip(cycles, labels):
            w.write(c, lab)
    return w.path, cycles


def test_round_trip(tmp_path):
    path, cycles = write_some(tmp_path, ["asphalt", "grass-asphalt", "dirt"])
    assert path == tmp_path / "s1.jsonl"
    ds = read_dataset(tmp_path)
    assert ds.skipped == [] and len(ds.records) == 3 and ds.where[1] == f"{path}:2"
    for rec, c, lab in zip(ds.records, cycles, ["asphalt", "grass-asphalt", "dirt"]):
        t, ph, err = c.arrays()
        assert rec.label == lab and rec.world == "w" and rec.index == c.index
        assert rec.turn_rad_s == pytest.approx(c.turn_rad_s)
        np.testing.assert_array_equal(rec.t, t)
        np.testing.assert_array_equal(rec.phase, ph)
        _rt, _rph, rerr = rec.errors()
        np.testing.assert_array_equal(np.isnan(rerr), np.isnan(err))
        np.testing.assert_allclose(rerr, err, equal_nan=True)
        assert rec.features() == pytest.approx(cycle_features(c))
    # an open format: any JSON reader sees the fields
    first = json.loads(path.read_text().splitlines()[0])
    assert (
        first["format"] == RECORD_FORMAT
        and first["label"] == "asphalt"
        and None in itertools.chain.from_iterable(first["present"])
    )


def test_writer_never_appends_to_an_old_file(tmp_path):
    write_some(tmp_path, ["asphalt"])
    with pytest.raises(FileExistsError, match=r"s1.jsonl"):
        DatasetWriter(tmp_path, world="w", session="s1")
    with pytest.raises(ValueError, match="session name"):
        DatasetWriter(tmp_path, world="w", session="../evil")


def test_bad_label_is_refused_before_writing(tmp_path):
    rng = np.random.default_rng(0)
    with DatasetWriter(tmp_path, world="w", session="s") as w:
        w.write(synthetic_cycle("asphalt", rng), "asphalt")
        with pytest.raises(DatasetError, match="missing label"):
            w.write(synthetic_cycle("asphalt", rng), "")
    assert len(read_dataset(tmp_path).records) == 1 and w.count == 1


def _lines(path):
    return path.read_text().splitlines(keepends=True)


def test_truncated_last_line_is_skipped_and_kept(tmp_path):
    path, _ = write_some(tmp_path, ["asphalt", "grass", "dirt"])
    lines = _lines(path)
    path.write_text("".join(lines[:2]) + lines[2][: len(lines[2]) // 2])
    before = path.read_bytes()
    ds = read_dataset(tmp_path)
    assert len(ds.records) == 2
    assert len(ds.skipped) == 1 and ds.skipped[0].line == 3 and "truncated" in str(ds.skipped[0])
    assert str(path) in str(ds.skipped[0])
    assert path.read_bytes() == before  # never deleted or repaired
    # a complete record that only lost its newline is kept
    path.write_text("".join(lines[:2]) + lines[2].rstrip("\n"))
    assert len(read_dataset(tmp_path).records) == 3


def test_damage_in_the_middle_names_file_and_line(tmp_path):
    path, _ = write_some(tmp_path, ["asphalt", "grass", "dirt"])
    lines = _lines(path)
    path.write_text(lines[0] + lines[1][:50] + "\n" + lines[2])
    with pytest.raises(DatasetError, match=rf"{path.name}:2: not valid JSON"):
        read_dataset(tmp_path)


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda d: d.pop("label"), "missing label"),
        (lambda d: d.update(label=""), "missing label"),
        (lambda d: d["goal"][3].__setitem__(0, float("nan")), "NaN/inf in sample times or goals"),
        (lambda d: d["t"].__setitem__(0, float("nan")), "NaN/inf in sample times or goals"),
        (lambda d: d.pop("phase"), "missing field 'phase'"),
        (lambda d: d["present"].pop(), "inconsistent shapes"),
        (lambda d: d.update(version=99), "record version 99"),
        (lambda d: d.update(format="csv"), "not a hexroad-terrain-cycle record"),
    ],
)
def test_bad_records_name_file_and_line(tmp_path, edit, message):
    path, _ = write_some(tmp_path, ["asphalt", "grass"])
    lines = _lines(path)
    d = json.loads(lines[1])
    edit(d)
    path.write_text(lines[0] + json.dumps(d) + "\n")
    with pytest.raises(DatasetError, match=rf"{path.name}:2: .*{message}"):
        read_dataset(tmp_path)
    assert len(_lines(path)) == 2  # nothing was removed


def test_cycle_without_enough_reads_names_file_and_line(tmp_path):
    path, _ = write_some(tmp_path, ["asphalt", "grass"])
    lines = _lines(path)
    d = json.loads(lines[0])
    for row in d["present"]:
        row[4] = None  # RF femur never read
    path.write_text(json.dumps(d) + "\n" + lines[1])
    with pytest.raises(DatasetError, match=rf"{path.name}:1: servo 4 \(RF.femur\) has 0 valid reads"):
        load_features(tmp_path)


def test_empty_or_missing_dataset(tmp_path):
    with pytest.raises(DatasetError, match=r"no .jsonl dataset files"):
        read_dataset(tmp_path)
    with pytest.raises(DatasetError, match="no such dataset"):
        read_dataset(tmp_path / "nope")


WRITER = textwrap.dedent(
    """
    import sys, numpy as np
    from perception.terrain.synthetic import synthetic_cycle
    from server.terrain.dataset import DatasetWriter
    rng = np.random.default_rng(0)
    w = DatasetWriter(sys.argv[1], world="w", session="crash")
    i = 0
    while True:
        label = "asphalt" if i % 2 else "grass"
        w.write(synthetic_cycle(label, rng, index=i, bus_hz=400), label)
        i += 1
        print(i, flush=True)
    """
)

PARTIAL = textwrap.dedent(
    """
    import os, sys, time, numpy as np
    from perception.terrain.synthetic import synthetic_cycle
    from perception.terrain.dataset import encode_cycle
    from server.terrain.dataset import DatasetWriter
    rng = np.random.default_rng(0)
    w = DatasetWriter(sys.argv[1], world="w", session="partial")
    for i in range(3):
        w.write(synthetic_cycle("grass", rng, index=i), "grass")
    line = encode_cycle(synthetic_cycle("grass", rng, index=3), "grass", "w") + "\\n"
    os.write(w._fd, line[: len(line) // 3].encode())  # the writer is interrupted mid-line
    print("ready", flush=True)
    time.sleep(60)
    """
)


def _child(script, d):
    return subprocess.Popen(
        [sys.executable, "-c", script, str(d)],
        cwd=REPO,
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )


def test_kill_9_while_recording_keeps_every_finished_cycle(tmp_path):
    p = _child(WRITER, tmp_path)
    try:
        reported = 0
        while reported < 8:
            reported = int(p.stdout.readline())
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait()
    ds = read_dataset(tmp_path)
    # every cycle whose write() returned is on disk and readable; at most one partial line
    assert len(ds.records) >= reported
    assert len(ds.skipped) <= 1
    assert [r.index for r in ds.records] == list(range(len(ds.records)))
    assert all(np.isfinite(r.features()).all() for r in ds.records[:reported])


def test_kill_9_mid_line_loses_only_that_cycle(tmp_path):
    p = _child(PARTIAL, tmp_path)
    try:
        assert p.stdout.readline().strip() == "ready"
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait()
    ds = read_dataset(tmp_path)
    assert [r.index for r in ds.records] == [0, 1, 2]
    assert len(ds.skipped) == 1 and ds.skipped[0].line == 4


def _model(labels=("asphalt", "grass"), n=6):
    rng = np.random.default_rng(1)
    x = np.array([cycle_features(synthetic_cycle(lab, rng)) for lab in labels for _ in range(n)])
    return C.train(x, [lab for lab in labels for _ in range(n)])


def test_model_file_round_trip_and_errors(tmp_path):
    m = _model()
    path = save_model(m, tmp_path / "sub" / "m.skops")
    assert load_model(path).sub_labels == m.sub_labels
    assert [p.name for p in path.parent.iterdir()] == ["m.skops"]  # no temporary left behind
    bad = tmp_path / "bad.skops"
    bad.write_bytes(path.read_bytes()[:1000])
    with pytest.raises(C.TerrainModelError, match=r"bad.skops: not a readable terrain model"):
        load_model(bad)
    with pytest.raises(C.TerrainModelError, match=r"missing.skops: cannot read model file"):
        load_model(tmp_path / "missing.skops")
    m.feature_version = FEATURE_VERSION + 1
    old = save_model(m, tmp_path / "old.skops")
    with pytest.raises(C.TerrainModelError, match=rf"{old}: model was trained on feature version"):
        load_model(old)
