"""`hexroad bench roads`: scenarios x controllers x seeds (x settings grid) as independent lockstep runs on Ray.

Each run is :func:`server.experiments.follow.follow`, the function `hexroad sim follow` runs, in a
Ray task; its row (every figure of `sim follow`, its per-cycle list included, plus scenario,
controller, seed, grid values, settings hash and git commit) is appended to a JSON-lines file as
one write when the run has finished. A rerun reads the file and skips the runs whose key
(scenario, controller, seed, seconds, settings hash) is there, so an interrupted bench loses only
the runs in progress. Ray is local by default (``num_cpus`` = ``--workers``) or an existing cluster
(``--address`` / ``RAY_ADDRESS``).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import subprocess
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from server.config.settings import Settings

PROJECT_ROOT = Path(__file__).resolve().parents[2]
WAIT_S = 0.5  # the driver's longest wait for a finished run before it looks for Ctrl-C again [s]


@dataclass(frozen=True)
class RunSpec:
    """One run: what to follow, with which settings (a full dump, so a worker rebuilds them exactly)."""

    scenario: str
    controller: str
    seed: int
    grid: dict[str, str] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)
    seconds: float | None = None  # None: the scenario's duration
    config: str = "default"  # the settings file's name (``--config seed.toml``: "seed"), a label only

    @property
    def settings_hash(self) -> str:
        return settings_hash(self.settings)

    @property
    def key(self) -> tuple:
        return run_key(self.scenario, self.controller, self.seed, self.seconds, self.settings_hash)


def run_key(scenario: str, controller: str, seed: int, seconds: float | None, s_hash: str) -> tuple:
    """What makes two runs the same run (a row's key: its fields of the same names)."""
    return (scenario, controller, int(seed), None if seconds is None else float(seconds), s_hash)


def row_key(row: dict) -> tuple:
    return run_key(row["scenario"], row["controller"], row["seed"], row.get("seconds_override"), row["settings_hash"])


def settings_hash(dump: dict[str, Any]) -> str:
    """12 hex digits of SHA-256 over the settings' JSON (sorted keys): equal settings, equal hash."""
    text = json.dumps(dump, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def parse_grid(items: Iterable[str]) -> dict[str, list[str]]:
    """``["fusion.confirm_cycles=1,2", ...]`` -> {dotted key: [values]}; ValueError names a bad item."""
    grid: dict[str, list[str]] = {}
    for item in items:
        key, sep, values = item.partition("=")
        if not sep or "." not in key or not values:
            raise ValueError(f"--grid: expected SECTION.FIELD=V1,V2,..., got {item!r}")
        grid[key.strip()] = [v.strip() for v in values.split(",") if v.strip()]
    return grid


def with_values(base: Settings, values: dict[str, str]) -> Settings:
    """A copy of ``base`` with dotted keys set (validated and converted by the settings model)."""
    s = base.model_copy(deep=True)
    for key, value in values.items():
        section, _, name = key.partition(".")
        sec = getattr(s, section, None)
        if sec is None or name not in type(sec).model_fields:
            raise ValueError(f"--grid: {key}: no such setting (see docs/parameters.md)")
        try:
            setattr(sec, name, None if value.lower() == "none" else value)
        except ValueError as e:
            raise ValueError(f"--grid: {key}={value}: {e.errors()[0]['msg'] if hasattr(e, 'errors') else e}") from None
    return s


def plan(
    scenarios: list[str],
    controllers: list[str],
    seeds: list[int],
    base: Settings,
    grid: dict[str, list[str]] | None = None,
    seconds: float | None = None,
    config: str = "default",
) -> list[RunSpec]:
    """Every run of scenarios x controllers x seeds x the grid's value combinations, in that order."""
    grid = grid or {}
    points = [dict(zip(grid, combo, strict=True)) for combo in itertools.product(*grid.values())] or [{}]
    dumps = [(p, with_values(base, p).model_dump(mode="json")) for p in points]
    return [
        RunSpec(sc, c, seed, point, dump, seconds, config)
        for sc in scenarios
        for c in controllers
        for point, dump in dumps
        for seed in seeds
    ]


def git_commit(root: Path = PROJECT_ROOT) -> str:
    """HEAD's commit, with ``-dirty`` when the work tree has changes; "" outside git."""
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, check=True)
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True
        )
    except (OSError, subprocess.CalledProcessError):
        return ""
    return head.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")


def run_one(spec: RunSpec, commit: str = "") -> dict:
    """The run in this process: `sim follow`'s result plus the row's identity."""
    from server.experiments.follow import follow
    from server.experiments.scenario import load_scenario

    os.environ.setdefault("MUJOCO_GL", "egl")
    settings = Settings(**spec.settings)
    result, _ = follow(
        spec.controller, scenario=load_scenario(spec.scenario), seconds=spec.seconds, seed=spec.seed, settings=settings
    )
    row = dict(result)
    row.update(
        {
            "scenario": spec.scenario,
            "seed": spec.seed,
            "seconds_override": spec.seconds,
            "grid": spec.grid,
            "config": spec.config,
            "settings_hash": spec.settings_hash,
            "commit": commit,
        }
    )
    return row


# -- the results file --------------------------------------------------------------------------------
def read_rows(path: Path) -> list[dict]:
    """The rows of a JSON-lines file; a torn last line (a killed write) is skipped."""
    if not path.exists():
        return []
    rows = []
    for line in path.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return rows


def append_row(path: Path, row: dict) -> None:
    """One row, one ``write`` on an O_APPEND descriptor, fsynced: a kill leaves whole rows only."""
    path.parent.mkdir(parents=True, exist_ok=True)
    data = (json.dumps(row) + "\n").encode()
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        if os.lseek(fd, 0, os.SEEK_END) > 0 and not _ends_with_newline(path):
            data = b"\n" + data  # after a torn line, start a fresh one
        os.write(fd, data)
        os.fsync(fd)
    finally:
        os.close(fd)


def _ends_with_newline(path: Path) -> bool:
    with path.open("rb") as f:
        f.seek(-1, os.SEEK_END)
        return f.read(1) == b"\n"


# -- Ray -----------------------------------------------------------------------------------------------
def ray_init(address: str | None, workers: int | None) -> None:
    """Join ``address`` (or RAY_ADDRESS), else start a local Ray with ``workers`` CPUs (None: all).

    Workers import this project from the driver's PYTHONPATH and this checkout (env_vars); a remote
    cluster also gets this checkout as its working_dir."""
    import ray

    pythonpath = os.pathsep.join(p for p in (str(PROJECT_ROOT), os.environ.get("PYTHONPATH", "")) if p)
    env = {"PYTHONPATH": pythonpath, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    address = address or os.environ.get("RAY_ADDRESS")
    if address:
        runtime_env: dict[str, Any] = {
            "env_vars": env,
            "working_dir": str(PROJECT_ROOT),
            "excludes": [".git", ".venv", "results", "*.jsonl"],
        }
        ray.init(address=address, runtime_env=runtime_env, log_to_driver=False)
    else:
        ray.init(
            num_cpus=workers,
            include_dashboard=False,
            runtime_env={"env_vars": env},
            log_to_driver=False,
            object_store_memory=200 * 1024**2,
        )


def run_all(
    specs: list[RunSpec],
    out: Path,
    *,
    workers: int | None = None,
    address: str | None = None,
    on_done: Callable[[dict], None] | None = None,
) -> tuple[int, int]:
    """Run the specs whose key is not in ``out`` yet, appending each row as it finishes.

    Returns (ran, skipped). With ``address`` (a cluster), ``workers`` caps the runs in flight."""
    done = {row_key(r) for r in read_rows(out)}
    todo = [s for s in specs if s.key not in done]
    skipped = len(specs) - len(todo)
    if not todo:
        return 0, skipped
    import ray

    commit = git_commit()
    started_here = not ray.is_initialized()
    if started_here:
        ray_init(address, workers)
    task = ray.remote(num_cpus=1, max_retries=0)(run_one)
    cap = workers if (workers and (address or os.environ.get("RAY_ADDRESS"))) else len(todo)
    queue: Iterator[RunSpec] = iter(todo)
    pending: list[Any] = []
    ran = 0
    try:
        for spec in itertools.islice(queue, cap):
            pending.append(task.remote(spec, commit))
        while pending:
            # a timeout, so that Ctrl-C is seen at once (a blocking wait defers it to the next finished run)
            ready, pending = ray.wait(pending, num_returns=1, timeout=WAIT_S)
            for ref in ready:
                row = ray.get(ref)
                append_row(out, row)
                ran += 1
                if on_done is not None:
                    on_done(row)
                nxt = next(queue, None)
                if nxt is not None:
                    pending.append(task.remote(nxt, commit))
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)
        if started_here:
            ray.shutdown()
    return ran, skipped
