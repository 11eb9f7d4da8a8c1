"""What a measurement ran on and at which code: machine, load, commit, settings."""

from __future__ import annotations

import hashlib
import os
import platform
import subprocess
from pathlib import Path
from typing import Any

from server.config.settings import Settings


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def ram_gib() -> float | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                return round(int(line.split()[1]) / 2**20, 1)
    except OSError:
        pass
    return None


def machine() -> dict[str, Any]:
    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "ram_gib": ram_gib(),
        "arch": platform.machine(),
        "python": platform.python_version(),
    }


def load() -> list[float]:
    """The 1, 5 and 15 minute load averages."""
    return [round(x, 2) for x in os.getloadavg()]


def commit(root: Path) -> dict[str, Any]:
    """The checkout's short commit and whether its code differs from it (``dirty``: uncommitted
    changes of CODE_PATHS)."""
    rc, head = git(root, "rev-parse", "--short", "HEAD")
    _, changes = git(root, "status", "--porcelain", "--untracked-files=no", "--", *CODE_PATHS)
    return {"commit": head if rc == 0 else None, "dirty": bool(changes)}


def settings_hash(config: str | None) -> str:
    """A short hash of every setting in effect (the TOML file, the environment, the defaults)."""
    text = Settings.load(config).model_dump_json()
    return hashlib.sha256(text.encode()).hexdigest()[:12]


# what a figure depends on: the code and its pins (not the docs, the README, the results files or
# the results command itself)
CODE_PATHS = (
    "perception",
    "control",
    "server",
    "web",
    "pyproject.toml",
    "requirements.lock",
    ":!server/results",
    ":!server/cli/results.py",
)


def git(root: Path, *args: str) -> tuple[int, str]:
    r = subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, check=False)
    return r.returncode, r.stdout.strip()


def code_changed_since(root: Path, rev: str, paths: tuple[str, ...] = CODE_PATHS) -> bool | None:
    """Whether the committed code differs between ``rev`` and HEAD; None when git cannot tell
    (no repository, an unknown commit)."""
    changed = changed_since(root, rev, paths)
    return None if changed is None else bool(changed)


def changed_since(root: Path, rev: str, paths: tuple[str, ...] = CODE_PATHS) -> list[str] | None:
    """The files of ``paths`` that differ between the commits ``rev`` and HEAD (renamed ones under
    both names); None when git cannot tell (no repository, an unknown commit)."""
    rc, out = git(root, "diff", "--name-only", "--no-renames", rev, "HEAD", "--", *paths)
    return out.splitlines() if rc == 0 else None
