"""`hexroad serve` off loopback on the simulated robot: it prints the token in its URLs (the one of
HEXROAD_SERVICE__TOKEN here), refuses POST /api/start without it (the robot stays where it is) and
starts with it."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
TOKEN = "cli-token-from-the-environment-42"


def _req(method: str, url: str, token: str | None = None) -> tuple[int, dict]:
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    req = urllib.request.Request(url, method=method, headers=headers)
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


def test_serve_off_loopback_prints_the_token_and_refuses_commands_without_it():
    env = dict(os.environ, MUJOCO_GL="egl", PYTHONUNBUFFERED="1", HEXROAD_SERVICE__TOKEN=TOKEN)
    cmd = [sys.executable, "-m", "server.cli.main", "serve", "--host", "127.0.0.2", "--port", "0"]
    cmd += ["--no-dashboard", "--no-rerun", "--world", "lab", "--seconds", "120"]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert proc.stdout is not None
    lines: list[str] = []
    try:
        end = time.monotonic() + 180
        while time.monotonic() < end and not any(line.lstrip().startswith("token ") for line in lines):
            line = proc.stdout.readline()
            if not line and proc.poll() is not None:
                break
            lines.append(line)
        out = "".join(lines)
        rest = re.search(r"^\s+REST\s+(http://\S+)", out, re.M)
        assert rest, out
        rest_url = rest.group(1)
        assert rest_url.startswith("http://127.0.0.2:")
        assert re.search(rf"^\s+teleop\s+{re.escape(rest_url)}/teleop\?token={TOKEN}$", out, re.M), out
        assert f"{rest_url}/docs?token={TOKEN}" in out
        assert re.search(rf"^\s+token\s+{TOKEN}\s", out, re.M), out
        code, s0 = _req("GET", f"{rest_url}/api/status")  # open, read-only
        assert code == 200 and not s0["running"]
        code, err = _req("POST", f"{rest_url}/api/start")
        assert code == 401 and "Authorization: Bearer" in err["detail"]
        assert _req("POST", f"{rest_url}/api/start", "wrong-token-0000000000")[0] == 401
        time.sleep(2.0)
        s1 = _req("GET", f"{rest_url}/api/status")[1]
        assert not s1["running"] and s1["mode"] == "idle" and s1["gait_cycle"] == s0["gait_cycle"]
        moved = max(abs(s1["pose"][k] - s0["pose"][k]) for k in ("x", "y"))
        assert moved < 0.005, (s0["pose"], s1["pose"])  # it settles on its legs, it does not walk
        assert _req("POST", f"{rest_url}/api/start", TOKEN)[0] == 200
        end = time.monotonic() + 30
        while not _req("GET", f"{rest_url}/api/status")[1]["running"]:
            assert time.monotonic() < end, "not running after an authorised start"
            time.sleep(0.25)
        assert _req("POST", f"{rest_url}/api/stop", TOKEN)[0] == 200
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0


def test_print_ready_shows_the_token_in_the_page_urls(capsys):
    from server.cli.serve import _print_ready

    t = "printed-token-0123456789"
    _print_ready(
        {
            "rest": "http://10.0.0.5:8000",
            "docs": f"http://10.0.0.5:8000/docs?token={t}",
            "teleop": f"http://10.0.0.5:8000/teleop?token={t}",
            "dashboard": f"http://10.0.0.5:8000/dashboard/?token={t}",
            "home": f"http://10.0.0.5:8000/?token={t}",
            "token": t,
        }
    )
    out = capsys.readouterr().out
    assert f"dashboard  http://10.0.0.5:8000/dashboard/?token={t}" in out
    assert f"home       http://10.0.0.5:8000/?token={t}" in out
    assert f"token      {t}  (REST: send 'Authorization: Bearer <token>'" in out
    _print_ready({"rest": "http://127.0.0.1:8000", "docs": "d", "teleop": "t"})
    assert "token" not in capsys.readouterr().out  # loopback: as before


def test_a_bad_token_option_is_one_line_before_anything_starts():
    cmd = [sys.executable, "-m", "server.cli.main", "serve", "--host", "127.0.0.2", "--token", "too short"]
    r = subprocess.run(
        cmd, cwd=ROOT, capture_output=True, text=True, timeout=120, env=dict(os.environ, MUJOCO_GL="egl")
    )
    assert r.returncode == 2
    assert r.stderr.splitlines() == ["hexroad: error: --token: at least 16 characters, got 9"]
