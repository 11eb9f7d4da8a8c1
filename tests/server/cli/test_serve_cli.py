"""`hexroad serve` with a port it cannot use: one line naming the problem, exit 2, no traceback."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]


def _serve(*args: str) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k != "HEXROAD_DEBUG"}
    cmd = [sys.executable, "-m", "server.cli.main", "serve", "--no-dashboard", "--no-rerun", "--seconds", "5", *args]
    return subprocess.run(cmd, cwd=ROOT, env=dict(env, MUJOCO_GL="egl"), capture_output=True, text=True, timeout=180)


@pytest.mark.parametrize("option, value", [("--port", "99999"), ("--dashboard-port", "-1"), ("--rerun-port", "70000")])
def test_a_port_out_of_range_is_one_line_naming_the_option(option, value):
    r = _serve(option, value)
    assert r.returncode == 2, r.stderr
    assert r.stderr.splitlines() == [
        f"hexroad: error: {option}: must be a port in 0..{65534 if 'rerun' in option else 65535}, got {value}"
    ]


def test_a_port_in_use_is_one_line_naming_it():
    with socket.create_server(("127.0.0.1", 0)) as held:
        port = held.getsockname()[1]
        r = _serve("--port", str(port))
    assert r.returncode == 2, r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"hexroad: error: REST: cannot listen on 127.0.0.1:{port}: "), lines


def test_the_rest_socket_refuses_a_bad_port_as_one_oserror():
    from server.service.serve import _listen

    with pytest.raises(OSError, match=r"^REST: cannot listen on 127.0.0.1:99999: "):
        _listen("127.0.0.1", 99999)  # socket's OverflowError, which uvicorn let through as a traceback
