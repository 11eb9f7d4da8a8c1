"""server.service.children: a child that ignores SIGTERM is killed after the timeout, and a child
of a process killed with SIGKILL goes with it (Linux: PR_SET_PDEATHSIG)."""

from __future__ import annotations

import subprocess
import sys
import time

import psutil
import pytest

from server.service import children


def test_stop_kills_a_child_that_ignores_sigterm():
    proc = children.spawn(["sh", "-c", "trap '' TERM; sleep 30"])
    time.sleep(0.3)  # the trap installed
    t0 = time.monotonic()
    children.stop(proc, timeout=0.5)
    assert proc.returncode is not None and time.monotonic() - t0 < 5
    assert not psutil.pid_exists(proc.pid)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_the_child_of_a_killed_parent_dies():
    code = (
        "import time; from server.service import children\n"
        "print(children.spawn(['sleep', '30']).pid, flush=True); time.sleep(30)"
    )
    parent = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert parent.stdout is not None
    child = psutil.Process(int(parent.stdout.readline()))
    parent.kill()
    parent.wait()
    _, alive = psutil.wait_procs([child], timeout=5)
    for p in alive:
        p.kill()
    assert not alive
