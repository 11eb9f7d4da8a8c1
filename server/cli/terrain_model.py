"""`hexroad bench terrain-model`: rebuild the shipped terrain model from nothing and print its figures.

``bench terrain-model [--data DIR] [--out MODEL] [--workers N] [--address ray://...] [--json]``
collects the recipe's sessions (server/terrain/rebuild.py: the four shipped worlds x seeds 1, 2, 3,
5 and a border-crossings session each, 1240 cycles) into DIR on Ray, skipping the sessions already
there, then trains with the two-fold CV and writes MODEL (default results/terrain_default.skops;
``--out server/models/terrain_default.skops`` ships it). Prints the CV accuracy and per-class recall
the README quotes.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from server.config.settings import Settings


def register(sub: argparse._SubParsersAction, bench: argparse._SubParsersAction) -> None:
    b = bench.add_parser(
        "terrain-model",
        help="rebuild the shipped terrain model from nothing (collect on Ray, train, two-fold CV)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    b.add_argument("--data", type=Path, default=Path("results/terrain-data"), help="dataset folder (resumed)")
    b.add_argument("--out", type=Path, default=Path("results/terrain_default.skops"), help="model file to write")
    b.add_argument("--workers", type=int, help="local Ray CPUs (default: all)")
    b.add_argument("--address", help="an existing Ray cluster (default: RAY_ADDRESS, else a local Ray)")
    b.add_argument("--json", action="store_true", help="print JSON")
    b.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from server.terrain.rebuild import collect_all, missing, sessions, train_model

    settings = Settings.load(args.config)
    every = sessions()
    todo = missing(every, args.data)
    bar = tqdm(total=len(every), initial=len(every) - len(todo), unit="session", desc="collect", file=sys.stderr)
    kept: dict[str, dict] = {}

    def done(name: str, stats: dict) -> None:
        kept[name] = stats.get("kept", {})
        bar.update(1)

    try:
        if todo:
            collect_all(todo, args.data, settings, workers=args.workers, address=args.address, on_done=done)
    finally:
        bar.close()
    figures = train_model(args.data, args.out, settings)
    figures["sessions"] = [s.name for s in every]
    figures["collected_now"] = sorted(kept)
    if args.json:
        print(json.dumps(figures, indent=2))
    else:
        recall = figures.get("per_class_recall", {})
        print(f"model: {figures['model']} ({figures['n_cycles']} gait cycles from {args.data})")
        print(
            f"two-fold CV: accuracy {figures['accuracy']:.1%}; recall "
            + ", ".join(f"{k} {v:.1%}" for k, v in recall.items())
        )
        print(f"report: {figures.get('report_text')}, {figures.get('png')}")
    return 0
