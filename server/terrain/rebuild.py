"""`hexroad bench terrain-model`: the shipped terrain model rebuilt from nothing (§5.2, Table 5.1).

The recipe (docs/touch.md "The shipped model"): every shipped world walked by the collector with
four seeds (1, 2, 3, 5) for 50, 100, 60 and 40 labelled cycles, and its border crossings at
15-45° (server/terrain/collect.py) with seed 7 for 60 — 1240 gait cycles — then the SVM
trained on all of them with a two-fold cross-validation (the seed's protocol) and its support
vectors quantised to 6 bits. Each collection session is an independent lockstep run, so the
sessions run as Ray tasks (local by default, a cluster by address, as `bench roads`); a task returns
its dataset file's bytes and the driver writes it into the data folder, atomically (temp file,
fsync, rename), so an interrupted rebuild keeps every finished session and a rerun collects only
the missing ones.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from server.atomic import write_atomically
from server.config.settings import Settings

#: (seed, labelled cycles) of each world's sessions: 250 cycles a world.
RECIPE: tuple[tuple[int, int], ...] = ((1, 50), (2, 100), (3, 60), (5, 40))
#: (seed, labelled cycles) of each world's border-crossing session (stations.CROSSINGS).
CROSSING_RECIPE: tuple[tuple[int, int], ...] = ((7, 60),)
#: The worlds of the shipped model (every shipped world).
WORLDS: tuple[str, ...] = ("park-straight", "park-curved", "park-gravel", "lab")
QUANTIZE_BITS = 6


@dataclass(frozen=True)
class Session:
    world: str
    seed: int
    cycles: int
    crossings: bool = False  # walk the border crossings (stations.CROSSINGS), not the default stations

    @property
    def name(self) -> str:
        return f"{self.world}-{'crossings-' if self.crossings else ''}seed{self.seed}"


def sessions(
    worlds: tuple[str, ...] = WORLDS,
    recipe: tuple[tuple[int, int], ...] = RECIPE,
    crossing_recipe: tuple[tuple[int, int], ...] = CROSSING_RECIPE,
) -> list[Session]:
    """Every collection session of the recipe, world by world."""
    plain = [Session(w, seed, n) for w in worlds for seed, n in recipe]
    return plain + [Session(w, seed, n, crossings=True) for w in worlds for seed, n in crossing_recipe]


def collect_session(session: Session, settings_dump: dict[str, Any]) -> tuple[str, bytes, dict[str, Any]]:
    """One session in this process (a Ray worker): (name, the dataset file's bytes, its statistics)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from server.robot.sim.world import load_world
    from server.terrain.collect import collect
    from server.terrain.stations import CROSSINGS, STATIONS

    with tempfile.TemporaryDirectory(prefix="hexroad-collect-") as tmp:
        path, stats = collect(
            load_world(session.world),
            session.cycles,
            tmp,
            seed=session.seed,
            settings=Settings(**settings_dump),
            session=session.name,
            stations=CROSSINGS if session.crossings else STATIONS,
        )
        return session.name, Path(path).read_bytes(), stats.to_dict()


def collect_all(
    todo: list[Session],
    data: Path,
    settings: Settings,
    *,
    workers: int | None = None,
    address: str | None = None,
    on_done: Callable[[str, dict[str, Any]], None] | None = None,
) -> None:
    """Collect the sessions on Ray, each written to ``data/<name>.jsonl`` as it finishes."""
    import ray

    from server.experiments.roads import WAIT_S, ray_init

    started_here = not ray.is_initialized()
    if started_here:
        ray_init(address, workers)
    task = ray.remote(num_cpus=1, max_retries=0)(collect_session)
    dump = settings.model_dump(mode="json")
    pending = [task.remote(s, dump) for s in todo]
    try:
        while pending:
            ready, pending = ray.wait(pending, num_returns=1, timeout=WAIT_S)
            for ref in ready:
                name, blob, stats = ray.get(ref)
                write_atomically(data / f"{name}.jsonl", blob)
                if on_done is not None:
                    on_done(name, stats)
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)
        if started_here:
            ray.shutdown()


def missing(all_sessions: list[Session], data: Path) -> list[Session]:
    """The sessions whose dataset file is not in ``data`` yet."""
    return [s for s in all_sessions if not (data / f"{s.name}.jsonl").exists()]


def train_model(data: Path, out: Path, settings: Settings, *, bits: int = QUANTIZE_BITS) -> dict[str, Any]:
    """Train on every file of ``data`` with the two-fold report, quantise, save to ``out``; the figures."""
    from server.terrain.training import quantize_result, save_result, train_dataset

    res = quantize_result(train_dataset(data, settings, cv=2, seed=0), bits)
    res.model.metadata["recipe"] = "hexroad bench terrain-model"
    save_result(res, out)
    figures: dict[str, Any] = {"model": str(out), "n_cycles": res.n_cycles, **res.files}
    if res.report is not None:
        figures.update(res.report.to_dict())
    figures["quantized_training_agreement"] = res.model.metadata["quantized_training_agreement"]
    return figures
