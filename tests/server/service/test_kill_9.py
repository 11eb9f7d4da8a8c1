"""kill -9 of a running hexroad (a subprocess) in the middle of its writing: a learning round of
`hexroad serve`, a `hexroad terrain collect`, a `serve --record` (rerun .rrd). Afterwards every file
is readable, at most the cycle in progress is lost, the recording verifies up to the kill, and the
service starts again over the same files."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

from live_service import rest as _req
from live_service import wait_for as _wait

from server.terrain.dataset import read_dataset

ROOT = Path(__file__).resolve().parents[3]
ENV = dict(os.environ, MUJOCO_GL="egl", PYTHONUNBUFFERED="1")
RERUN = str(Path(sys.executable).parent / "rerun")


def _serve(tmp_path: Path, *extra: str) -> tuple[subprocess.Popen, str]:
    """`hexroad serve` on the simulator, REST on a free port, no dashboard or rerun viewer; its URL."""
    cfg = tmp_path / "settings.toml"
    cfg.write_text(f'[learning]\nout_root = "{tmp_path / "learning"}"\n')
    cmd = [sys.executable, "-m", "server.cli.main", "--config", str(cfg), "serve", "--port", "0", "--no-dashboard"]
    cmd += ["--no-rerun", "--world", "park-straight", *extra]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert proc.stdout is not None
    lines = []
    for line in proc.stdout:
        lines.append(line)
        m = re.search(r"REST\s+(http://\S+)", line)
        if m:
            return proc, m.group(1)
    raise AssertionError("hexroad serve did not start:\n" + "".join(lines))


def _kill_9(proc: subprocess.Popen) -> None:
    proc.send_signal(signal.SIGKILL)
    assert proc.wait(timeout=20) == -signal.SIGKILL


def _readable(directory: Path) -> tuple[int, int]:
    """(records, skipped) of every dataset file under ``directory``; each file loses at most its last line."""
    records = skipped = 0
    for f in sorted(directory.rglob("*.jsonl")):
        ds = read_dataset(f)
        assert len(ds.skipped) <= 1 and all(s.line == len(f.read_bytes().split(b"\n")) for s in ds.skipped), ds.skipped
        records += len(ds.records)
        skipped += len(ds.skipped)
    for f in directory.rglob("*.json"):
        json.loads(f.read_text())
    return records, skipped


def test_kill_9_during_a_learning_round(tmp_path):
    proc, url = _serve(tmp_path)
    try:
        body = {"terrains": ["asphalt", "grass"], "cycles": 40, "drive": "semi-autonomous", "out": "k"}
        assert _req("POST", f"{url}/api/learning/start", body)[0] == 200
        assert _req("POST", f"{url}/api/learning/place")[0] == 200
        status, view = _req("POST", f"{url}/api/learning/placed")
        assert status == 200 and view["learning"]["state"] == "collect", view

        def recorded() -> int:
            return int(_req("GET", f"{url}/api/learning")[1].get("in_round", 0))

        seen = _wait(lambda: recorded() >= 3 and recorded(), 120, "three recorded cycles")
        _kill_9(proc)
    finally:
        proc.kill()
    records, _ = _readable(tmp_path / "learning")
    assert records >= seen  # every cycle the wizard had counted is on disk

    proc, url = _serve(tmp_path)  # the service starts again over the same files
    try:
        assert _req("GET", f"{url}/api/learning")[1] == {"state": None}
        body = {"terrains": ["asphalt", "grass"], "cycles": 5, "out": "k2"}
        assert _req("POST", f"{url}/api/learning/start", body)[0] == 200
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    assert _readable(tmp_path / "learning")[0] == records


def test_kill_9_during_terrain_collect(tmp_path):
    out = tmp_path / "ds"
    cmd = [sys.executable, "-m", "server.cli.main", "terrain", "collect", "--cycles", "400", "--out", str(out)]
    cmd += ["--session", "s", "--no-progress"]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        f = out / "s.jsonl"
        _wait(lambda: f.exists() and f.read_bytes().count(b"\n") >= 4, 180, "four recorded cycles")
        _kill_9(proc)
    finally:
        proc.kill()
    lines_before = f.read_bytes().count(b"\n")
    records, skipped = _readable(out)
    assert records >= lines_before >= 4 and skipped <= 1


def _rrd_verify(path: Path) -> subprocess.CompletedProcess:
    """`rerun rrd verify` without the footer check: a kill -9 leaves no footer (rerun writes it on
    close); every message up to the cut must load and be interpreted."""
    cmd = [RERUN, "rrd", "verify", "--check-footers", "false", str(path)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def test_kill_9_during_record(tmp_path):
    rec = tmp_path / "run.rrd"
    proc, url = _serve(tmp_path, "--record", str(rec))
    try:
        _req("POST", f"{url}/api/start")
        _wait(lambda: rec.exists() and rec.stat().st_size > 50_000, 120, "a recording under way")
        time.sleep(4.0)
        size = rec.stat().st_size
        _kill_9(proc)
    finally:
        proc.kill()
    r = _rrd_verify(rec)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert rec.stat().st_size >= size  # nothing written before the kill was lost
    cut = tmp_path / "cut.rrd"  # and a recording cut anywhere (mid-message) loads up to the cut
    cut.write_bytes(rec.read_bytes()[: size // 2 + 7])
    assert _rrd_verify(cut).returncode == 0
