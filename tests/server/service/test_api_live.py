"""`hexroad serve` on the real runtime (simulated robot), from another process: start, status
changing over time, stop halting the gait, bad input refused while the service keeps running, and
SIGTERM exiting cleanly with a recording that `rerun rrd verify` accepts; no child process (the rerun
web viewer) outliving the service, on SIGTERM or kill -9."""

from __future__ import annotations

import contextlib
import os
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import psutil
import pytest
from live_service import rest as _req
from live_service import wait_for as _wait

ROOT = Path(__file__).resolve().parents[3]


def test_serve_start_status_stop_bad_input_sigterm(tmp_path):
    rec = tmp_path / "run.rrd"
    env = dict(os.environ, MUJOCO_GL="egl", PYTHONUNBUFFERED="1")
    cmd = [
        sys.executable,
        "-m",
        "server.cli.main",
        "serve",
        "--port",
        "0",
        "--no-dashboard",
        "--rerun-port",
        "0",
        "--record",
        str(rec),
    ]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert proc.stdout is not None
    rest = None
    lines = []
    try:
        end = time.monotonic() + 180
        while rest is None and time.monotonic() < end:
            line = proc.stdout.readline()
            if not line and proc.poll() is not None:
                break
            lines.append(line)
            m = re.match(r"\s+REST\s+(http://\S+)", line)
            rest = m.group(1) if m else None
        assert rest, "".join(lines)
        code, s0 = _req("GET", f"{rest}/api/status")
        assert code == 200 and not s0["running"] and s0["true_terrain"] in ("On", None)
        assert _req("POST", f"{rest}/api/start")[0] == 200
        _wait(lambda: _req("GET", f"{rest}/api/status")[1]["running"], 30, "running")
        p0 = _req("GET", f"{rest}/api/status")[1]
        _wait(lambda: _req("GET", f"{rest}/api/status")[1]["t"] > p0["t"] + 2.0, 60, "time to pass")
        # bad input: 422 naming the field, service unchanged and still serving
        code, err = _req("POST", f"{rest}/api/teleop", {"speed": 3.0, "turn_rate": 0.0})
        assert code == 422 and err["detail"].startswith("speed:")
        code, err = _req("PUT", f"{rest}/api/mode", {"mode": "warp"})
        assert code == 422 and err["detail"].startswith("mode:")
        bad = tmp_path / "corrupt.skops"
        bad.write_bytes(b"\x00not a model")
        code, err = _req("POST", f"{rest}/api/terrain-model", {"path": str(bad)})
        assert code == 422 and "corrupt.skops" in err["detail"]
        assert _req("GET", f"{rest}/api/status")[1]["mode"] == "autonomous"
        # stop halts the gait: joint goals and pose freeze
        assert _req("POST", f"{rest}/api/stop")[0] == 200
        _wait(lambda: not _req("GET", f"{rest}/api/status")[1]["running"], 5, "halted")
        a = _req("GET", f"{rest}/api/status")[1]
        time.sleep(1.5)
        b = _req("GET", f"{rest}/api/status")[1]
        assert b["t"] > a["t"] and b["gait_cycle"] == a["gait_cycle"] and b["phase"] == a["phase"]
        assert abs(b["pose"]["x"] - a["pose"]["x"]) < 0.01
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            out, _ = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
    assert proc.returncode == 0, out[-2000:]
    r = subprocess.run(
        [str(Path(sys.executable).parent / "rerun"), "rrd", "verify", str(rec)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr


def _free_port_pair() -> int:
    """A port p with p and p + 1 free (rerun's gRPC port and its web viewer's)."""
    for _ in range(50):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            p = int(s.getsockname()[1])
        with socket.socket() as s:
            try:
                s.bind(("127.0.0.1", p + 1))
            except OSError:
                continue
        return p
    raise AssertionError("no free port pair")


def _viewer_up(port: int) -> bool:
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2) as r:
            return r.status == 200
    except OSError:
        return False


def _start_serve(rest_port: int, rerun_port: int) -> subprocess.Popen:
    """`hexroad serve` with the rerun viewer on fixed ports (the small lab world: quick to build),
    returned once the web viewer answers."""
    env = dict(os.environ, MUJOCO_GL="egl", PYTHONUNBUFFERED="1")
    cmd = [sys.executable, "-m", "server.cli.main", "serve", "--world", "lab", "--no-dashboard"]
    cmd += ["--port", str(rest_port), "--rerun-port", str(rerun_port)]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert proc.stdout is not None
    lines: list[str] = []
    end = time.monotonic() + 40
    while time.monotonic() < end:
        line = proc.stdout.readline()
        lines.append(line)
        if line.lstrip().startswith("rerun "):
            _wait(lambda: _viewer_up(rerun_port + 1), 15, "the rerun web viewer")
            return proc
        if not line and proc.poll() is not None:
            break
    proc.kill()
    proc.communicate()
    raise AssertionError("hexroad serve did not start:\n" + "".join(lines))


def _reap(procs: list[psutil.Process]) -> list[psutil.Process]:
    """The processes of ``procs`` still alive after a short grace; those are killed (no leak)."""
    _, alive = psutil.wait_procs(procs, timeout=3.0)
    for p in alive:
        with contextlib.suppress(psutil.Error):
            p.kill()
    return alive


@pytest.mark.timeout(150)
def test_sigterm_leaves_no_child_and_the_next_start_gets_the_ports():
    """The issue: start, SIGTERM, start again, three times: no process left, second start works."""
    rest_port, rerun_port = _free_port_pair(), _free_port_pair()
    for _ in range(3):
        proc = _start_serve(rest_port, rerun_port)
        tree = psutil.Process(proc.pid).children(recursive=True)
        assert tree, "the rerun web viewer runs as a child"
        proc.send_signal(signal.SIGTERM)
        try:
            out, _ = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
        left = _reap(tree)
        assert proc.returncode == 0, out[-2000:]
        assert not left, f"left running: {[p.pid for p in left]}"


@pytest.mark.timeout(90)
def test_kill_9_takes_the_children_along():
    proc = _start_serve(_free_port_pair(), _free_port_pair())
    tree = psutil.Process(proc.pid).children(recursive=True)
    assert tree
    proc.kill()
    proc.communicate()
    assert not _reap(tree)
