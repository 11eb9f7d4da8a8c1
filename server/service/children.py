"""Child processes that die with the service.

``spawn`` starts a child in a process group of its own and, on Linux, with
``prctl(PR_SET_PDEATHSIG, SIGKILL)``, so even a ``kill -9`` of the service takes it along; ``stop``
terminates the group and kills it after a timeout. The kernel sends the death signal when the
*thread* that forked the child ends, so each child is forked by a thread of its own that lives until
the child exits (not by a pool thread that might end first).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

PR_SET_PDEATHSIG = 1


def _die_with_parent() -> Callable[[], None] | None:
    """The preexec_fn that asks the kernel to SIGKILL the child when its parent dies (Linux only)."""
    if not sys.platform.startswith("linux"):
        return None
    prctl = ctypes.CDLL(None, use_errno=True).prctl  # looked up before the fork, not in the child
    parent = os.getpid()

    def preexec() -> None:
        prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        if os.getppid() != parent:  # the service died before prctl: nobody will send the signal
            os.kill(os.getpid(), signal.SIGKILL)

    return preexec


def spawn(cmd: list[str], **popen: Any) -> subprocess.Popen:
    """``subprocess.Popen(cmd, **popen)`` in a new process group, dying with this process."""
    out: dict[str, Any] = {}
    ready = threading.Event()

    def run() -> None:
        try:
            out["proc"] = proc = subprocess.Popen(cmd, start_new_session=True, preexec_fn=_die_with_parent(), **popen)
        except BaseException as e:  # handed to the caller
            out["error"] = e
            return
        finally:
            ready.set()
        proc.wait()  # this thread must outlive the child (see the module docstring)

    threading.Thread(target=run, name=f"child {Path(cmd[0]).name}", daemon=True).start()
    ready.wait()
    if "error" in out:
        raise out["error"]
    return out["proc"]


def stop(proc: subprocess.Popen, timeout: float = 3.0) -> None:
    """SIGTERM to ``proc``'s process group, SIGKILL after ``timeout`` s; returns once it is reaped."""
    _signal_group(proc, signal.SIGTERM)
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        _signal_group(proc, signal.SIGKILL)
        proc.wait()
    _signal_group(proc, signal.SIGKILL)  # whatever of the group ignored SIGTERM


def _signal_group(proc: subprocess.Popen, sig: signal.Signals) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, sig)  # spawn made the child the leader of a group with its pid
