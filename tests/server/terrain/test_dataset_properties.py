"""Property tests (hypothesis) of dataset files: mutated records, random lines and random bytes give a
Dataset (and features) or one DatasetError naming the file and the line, never another exception."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from toml_data import mutated, one_field

from perception.terrain.dataset import DatasetError
from perception.terrain.synthetic import synthetic_cycle
from server.terrain.dataset import DatasetWriter, load_features, read_dataset

WORDS = ["format", "version", "label", "world", "index", "t_start", "t_end", "speed_m_s", "turn_rad_s"] + [
    "joints",
    "t",
    "phase",
    "goal",
    "present",
    "meta",
    "asphalt",
    "grass-asphalt",
]
SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def _record(tmp: Path) -> dict:
    with DatasetWriter(tmp, world="w", session="base") as w:
        w.write(synthetic_cycle("asphalt", np.random.default_rng(0), index=0), "asphalt")
    rec = json.loads(w.path.read_text())
    w.path.unlink()
    # shorter arrays: each example is quicker and mutations hit the structure more often
    n = 24
    for k in ("t", "phase", "goal", "present"):
        rec[k] = rec[k][:n]
    return rec


BASE = _record(Path(__import__("tempfile").mkdtemp(prefix="hexroad-ds-")))


def _json(v: object) -> str:
    return json.dumps(v, default=str)  # dates of the shared strategies as strings


def _read(path: Path, lines: int) -> None:
    try:
        ds = read_dataset(path)
        if ds.records:
            load_features(path)
    except DatasetError as e:
        msg = str(e)
        assert msg.startswith(f"{path}:"), msg
        if "no complete gait-cycle records" not in msg:
            line = msg[len(str(path)) + 1 :].split(":")[0]
            assert line.isdigit() and 1 <= int(line) <= lines, msg


@SETTINGS
@given(recs=st.lists(mutated(BASE, WORDS) | one_field(BASE, WORDS), min_size=1, max_size=3), newline=st.booleans())
def test_mutated_records_read_or_name_the_line(recs: list[dict], newline: bool, tmp_path: Path) -> None:
    path = tmp_path / "d.jsonl"
    path.write_text("\n".join(_json(r) for r in [BASE, *recs]) + ("\n" if newline else ""))
    _read(path, len(recs) + 1)


@SETTINGS
@given(data=st.binary(max_size=300), cut=st.integers(0, 2000))
def test_random_bytes_and_cut_files_read_or_name_the_line(data: bytes, cut: int, tmp_path: Path) -> None:
    path = tmp_path / "d.jsonl"
    good = (_json(BASE) + "\n").encode()
    for content in (data, good + data, (good * 2)[:cut]):
        path.write_bytes(content)
        _read(path, content.count(b"\n") + 1)
