"""Run a recipe as a child process and keep its output as ``<out>/<recipe>.json`` (atomically).

A stored record: the recipe's name and command, the command's output, the commit and settings it
ran at, the machine, the load average before and after, the wall time. A failed run leaves the
previous record in place (shown stale) and says why.

A ``bench roads`` recipe resumes its runs file (``--out results/NAME.jsonl``: a row whose scenario,
controller, seed and settings are there is not run again), so before it runs, the rows of another
commit are dropped from that file: a resumed figure is measured on the code it is shown for.
"""

from __future__ import annotations

import datetime
import itertools
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from server.atomic import write_atomically as write_atomic
from server.results.machine import commit, git, load, machine, settings_hash
from server.results.recipe import Recipe

ROOT = Path(__file__).resolve().parents[2]
RECORD_KEYS = ("recipe", "command", "output", "commit", "quick")


def child_argv(recipe: Recipe, quick: bool, config: str | None) -> list[str]:
    argv = list(recipe.quick_argv if quick and recipe.quick_argv is not None else recipe.argv)
    if recipe.program == ("hexroad",):
        return [sys.executable, "-m", "server.cli.main", *(["--config", config] if config else []), *argv]
    if recipe.program == ("pytest",):
        return [sys.executable, "-m", "pytest", *argv]
    return [*recipe.program, *argv]


def out_file(argv: list[str]) -> Path | None:
    """The runs file a command resumes (``--out FILE.jsonl``), relative to the repository."""
    for flag, value in itertools.pairwise(argv):
        if flag == "--out" and value.endswith(".jsonl"):
            return ROOT / value
    return None


def keep_rows_of(path: Path, head: str) -> int:
    """Keep the rows of ``path`` (JSON lines) run at commit ``head`` exactly (not ``-dirty``), drop
    the others and any torn line, atomically; returns how many were dropped."""
    if not path.is_file():
        return 0
    kept, dropped = [], 0
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            row = None
        if isinstance(row, dict) and row.get("commit") == head:
            kept.append(line)
        elif line.strip():
            dropped += 1
    if dropped:
        write_atomic(path, "".join(f"{ln}\n" for ln in kept))
    return dropped


def head_commit() -> str:
    """The full commit of HEAD ("" outside git)."""
    rc, head = git(ROOT, "rev-parse", "HEAD")
    return head if rc == 0 else ""


def parse_json(stdout: str) -> dict[str, Any]:
    """The command's JSON object: the last one that ends the output, on one line or indented,
    whatever the command printed before it."""
    text = stdout.rstrip()
    starts = [0] if text.startswith("{") else []
    starts += [k + 1 for k in range(len(text)) if text.startswith("\n{", k)]
    decoder = json.JSONDecoder()
    for k in reversed(starts):
        try:
            out, end = decoder.raw_decode(text, k)
        except json.JSONDecodeError:
            continue
        if end == len(text) and isinstance(out, dict):
            return out
    raise ValueError(f"no JSON object at the end of the output (it ends: {text[-200:]!r})")


def parse_pytest(stdout: str, captures: dict[str, str] | None = None) -> dict[str, Any]:
    """Counts and time of pytest's summary line (``778 passed, 2 skipped in 502.1s``), plus the
    numbers the tests print that a figure needs: ``captures`` names a regex with one group each
    (summed when it matches more than once, None when not at all)."""
    summary = [ln for ln in stdout.splitlines() if re.search(r"\b(passed|failed|error)\b.* in [\d.]+s", ln)]
    if not summary:
        raise ValueError(f"no pytest summary line in the output (it ends: {stdout.strip()[-200:]!r})")
    last = summary[-1]
    out: dict[str, Any] = {"summary": last.strip("= ").strip()}
    for kind in ("passed", "failed", "skipped", "errors", "error", "xfailed", "deselected"):
        m = re.search(rf"(\d+) {kind}\b", last)
        out[kind] = int(m.group(1)) if m else 0
    out["failed"] += out.pop("errors") + out.pop("error")
    out["pytest_s"] = float(re.search(r" in ([\d.]+)s", last).group(1))  # type: ignore[union-attr]
    for name, pattern in (captures or {}).items():
        found = [float(x) for x in re.findall(pattern, stdout)]
        out[name] = sum(found) if found else None
    return out


def run_child(argv: list[str], env: dict[str, str], grace_s: float = 30.0) -> tuple[int, str]:
    """Run a command, its stdout captured (its stderr on ours); on Ctrl-C (which the child got too)
    or SIGTERM (passed on to it) give it ``grace_s`` to clean up (Ray, servers) before a kill."""
    proc = subprocess.Popen(argv, cwd=ROOT, env=env, stdout=subprocess.PIPE, text=True)

    def terminate(signum: int, frame: object) -> None:
        proc.terminate()
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, terminate)
    try:
        stdout, _ = proc.communicate()
    except BaseException:
        try:
            proc.wait(grace_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)
    return proc.returncode, stdout


def run_recipe(recipe: Recipe, out_dir: Path, *, quick: bool = False, config: str | None = None) -> dict[str, Any]:
    """Run the recipe's command (its progress on our stderr), store and return its record.

    Raises RuntimeError naming the recipe when the command fails or prints no output to parse; the
    previous record, if any, stays."""
    argv = child_argv(recipe, quick, config)
    runs = out_file(argv)
    if runs is not None and (dropped := keep_rows_of(runs, head_commit())):
        print(f"bench all: {recipe.name}: {dropped} runs of another commit dropped from {runs}", file=sys.stderr)
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH", "")) if p)
    at = commit(ROOT)  # the code that runs: a commit made while it runs is not its figure's
    before, t0 = load(), time.perf_counter()
    started = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    returncode, stdout = run_child(argv, env)
    wall = time.perf_counter() - t0
    if returncode != 0 and recipe.parse == "json":
        raise RuntimeError(f"{recipe.name}: `{recipe.command(quick)}` exited {returncode} (its stderr above)")
    try:
        output = parse_pytest(stdout, recipe.captures) if recipe.parse == "pytest" else parse_json(stdout)
    except ValueError as e:
        raise RuntimeError(f"{recipe.name}: `{recipe.command(quick)}`: {e}") from None
    record = {
        "recipe": recipe.name,
        "command": recipe.command(quick),
        "quick": quick and recipe.quick_argv is not None,
        **at,
        "settings_hash": settings_hash(config),
        "config": config,
        "machine": machine(),
        "load_before": before,
        "load_after": load(),
        "started_utc": started,
        "wall_s": round(wall, 1),
        "returncode": returncode,
        "output": output,
    }
    write_atomic(out_dir / f"{recipe.name}.json", json.dumps(record, indent=1) + "\n")
    return record


def read_record(out_dir: Path, name: str) -> dict[str, Any] | None:
    """The stored record of recipe ``name``; None when there is none; ValueError naming the file
    when it is not a record (corrupt, another recipe's, keys missing)."""
    path = out_dir / f"{name}.json"
    try:
        text = path.read_text()
    except FileNotFoundError:
        return None
    try:
        record = json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: corrupt results file: {e}") from None
    if not isinstance(record, dict):
        raise ValueError(f"{path}: not a results record (a JSON object expected)")
    missing = [k for k in RECORD_KEYS if k not in record]
    if missing:
        raise ValueError(f"{path}: not a results record: no {', '.join(missing)}")
    if record["recipe"] != name:
        raise ValueError(f"{path}: holds recipe {record['recipe']!r}, not {name!r}")
    return record
