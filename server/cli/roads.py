"""`hexroad bench roads`: road keeping over scenarios x controllers x seeds (x a settings grid) on Ray.

See server/experiments/roads.py for the runs, the results file and its resume; the table is
server/experiments/roads_table.py; the pictures are the seed's Fig. 5.12 (server/experiments/plots.py).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from control.fusion import Controller
from server.config.settings import Settings


def _csv(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def parse_seeds(text: str) -> list[int]:
    """``0,1,2`` or ``0-4`` (inclusive) or a mix: ``0-2,7``."""
    seeds: list[int] = []
    try:
        for part in _csv(text):
            lo, sep, hi = part.partition("-")
            seeds.extend(range(int(lo), int(hi) + 1) if sep else [int(lo)])
    except ValueError:
        raise ValueError(f"--seeds: expected e.g. 0,1,2 or 0-4, got {text!r}") from None
    if not seeds:
        raise ValueError("--seeds: no seed given")
    return seeds


def register(sub: argparse._SubParsersAction, bench: argparse._SubParsersAction) -> None:
    b = bench.add_parser("roads", help="road keeping: scenarios x controllers x seeds as lockstep runs on Ray")
    b.add_argument("--scenarios", default=None, help="shipped names or TOML files, comma-separated (default: all)")
    b.add_argument("--controllers", default="visual,tactile,fused", help="comma-separated: visual, tactile, fused")
    b.add_argument("--seeds", default="0-4", help="simulator seeds, e.g. 0,1,2 or 0-4 (default 0-4)")
    b.add_argument(
        "--grid",
        nargs="+",
        default=[],
        metavar="KEY=V1,V2",
        help="settings values to cross, dotted keys, e.g. vision.forward_speed=constant,path",
    )
    b.add_argument("--seconds", type=float, default=None, help="simulated time per run (default: the scenario's)")
    b.add_argument("--workers", type=int, default=None, help="runs at once (local Ray's num_cpus; default: all cores)")
    b.add_argument("--address", default=None, help="an existing Ray cluster, e.g. ray://head:10001 (or RAY_ADDRESS)")
    b.add_argument("--out", type=Path, default=Path("results/roads.jsonl"), help="JSON-lines results, resumed")
    b.add_argument("--plots", type=Path, default=Path("results/roads"), help="folder for one Fig. 5.12 per scenario")
    b.add_argument("--no-plots", action="store_true", help="draw no pictures")
    b.add_argument("--no-run", action="store_true", help="run nothing: the table of the runs already in --out")
    b.add_argument("--json", action="store_true", help="print one JSON object (table, counts, wall time)")
    b.set_defaults(func=run_roads)


def _pick_for_plot(rows: list[dict]) -> dict[str, dict]:
    """One run per scenario: fused if there is one, else the first controller; the lowest seed."""
    pick: dict[str, dict] = {}
    for r in rows:
        best = pick.get(r["scenario"])
        rank = (r["controller"] != Controller.FUSED, r["seed"])
        if best is None or rank < (best["controller"] != Controller.FUSED, best["seed"]):
            pick[r["scenario"]] = r
    return pick


def draw(rows: list[dict], folder: Path) -> list[str]:
    from server.experiments.plots import plot_run
    from server.experiments.scenario import load_scenario

    paths = []
    for scenario, r in _pick_for_plot(rows).items():
        name = f"{Path(scenario).stem}_{r['controller']}_seed{r['seed']}.png"
        title = f"{r['scenario']}: {r['controller']}, seed {r['seed']}"
        paths.append(str(plot_run(r, load_scenario(scenario).world, folder / name, title=title)))
    return paths


def run_roads(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from server.experiments.roads import parse_grid, plan, read_rows, row_key, run_all
    from server.experiments.roads_table import markdown, summarise
    from server.experiments.scenario import load_scenario, shipped_scenarios

    scenarios = _csv(args.scenarios) if args.scenarios else shipped_scenarios()
    for sc in scenarios:
        load_scenario(sc)  # a bad name fails here, not in a worker
    controllers = _csv(args.controllers)
    bad = [c for c in controllers if c not in tuple(Controller)]
    if bad or not controllers:
        raise ValueError(f"--controllers: expected visual, tactile, fused; got {args.controllers!r}")
    if args.workers is not None and args.workers < 1:
        raise ValueError("--workers must be >= 1")
    if args.seconds is not None and not args.seconds > 0:
        raise ValueError("--seconds must be > 0")
    config = Path(args.config).stem if args.config else "default"
    specs = plan(
        scenarios,
        controllers,
        parse_seeds(args.seeds),
        Settings.load(args.config),
        parse_grid(args.grid),
        args.seconds,
        config,
    )
    wall0 = time.perf_counter()
    done_before = {row_key(r) for r in read_rows(args.out)}
    initial = sum(s.key in done_before for s in specs)
    bar = tqdm(total=len(specs), initial=initial, unit="run", file=sys.stderr, desc="bench roads")
    ran, skipped = 0, 0

    def done(row: dict) -> None:
        bar.update(1)
        bar.set_postfix_str(f"{row['scenario']} {row['controller']} seed {row['seed']}: on {row['on_road_fraction']}")

    try:
        if args.no_run:
            skipped = initial
        else:
            ran, skipped = run_all(specs, args.out, workers=args.workers, address=args.address, on_done=done)
    finally:
        bar.close()
    wall = time.perf_counter() - wall0
    by_key: dict[tuple, dict] = {}
    for r in read_rows(args.out):  # the first row of each requested run
        by_key.setdefault(row_key(r), r)
    rows = [{**by_key[s.key], "grid": s.grid, "config": s.config} for s in specs if s.key in by_key]  # as asked
    summary = summarise(rows)
    plots = [] if args.no_plots else draw(rows, args.plots)
    result = {
        "runs": len(specs),
        "missing": len(specs) - len(rows),
        "ran": ran,
        "skipped": skipped,
        "wall_s": round(wall, 1),
        "workers": args.workers,
        "out": str(args.out),
        "table": summary,
        "plots": plots,
    }
    if args.json:
        print(json.dumps(result))
    else:
        print(markdown(summary))
        print(f"\n{ran} runs ran, {skipped} were in {args.out} already; {wall:.0f} s wall")
        print(f"pictures: {', '.join(plots)}")
    return 0
