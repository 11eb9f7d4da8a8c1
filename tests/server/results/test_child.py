"""A recipe's child process is told to stop when `bench all` is (SIGTERM), not left running."""

import os
import signal
import subprocess
import sys
import textwrap
import time

CHILD = textwrap.dedent(
    """
    import pathlib, signal, sys, time
    out = pathlib.Path(sys.argv[1])
    signal.signal(signal.SIGTERM, lambda *a: (out.joinpath("child-terminated").write_text("1"), sys.exit(0)))
    out.joinpath("child-started").write_text("1")
    time.sleep(120)
    """
)
PARENT = textwrap.dedent(
    """
    import sys
    from server.results.store import run_child
    try:
        run_child([sys.executable, "-c", sys.argv[1], sys.argv[2]], {}, grace_s=30)
    except KeyboardInterrupt:
        sys.exit(130)
    """
)


def wait_for(path, proc):
    deadline = time.monotonic() + 60
    while not path.exists():
        assert proc.poll() is None and time.monotonic() < deadline, "the child never started"
        time.sleep(0.05)


def test_sigterm_is_passed_on_to_the_child_and_waited_for(tmp_path, repo_root):
    env = {**os.environ, "PYTHONPATH": str(repo_root)}
    parent = subprocess.Popen([sys.executable, "-c", PARENT, CHILD, str(tmp_path)], env=env, cwd=repo_root)
    wait_for(tmp_path / "child-started", parent)
    parent.send_signal(signal.SIGTERM)
    assert parent.wait(timeout=60) == 130
    assert (tmp_path / "child-terminated").read_text() == "1"
