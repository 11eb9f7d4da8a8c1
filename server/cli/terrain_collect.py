"""`hexroad terrain collect`: a labelled gait-cycle dataset walked in the simulator (§5.2).

``terrain collect --world NAME|FILE --cycles N --out DIR [--seed S] [--json]`` puts the simulated
robot on the road, on each verge and astride each border, walks it straight a few cycles at each,
labels every cycle from ground truth and appends it to a new ``DIR/<world>-....jsonl``
(server/terrain/collect.py says which cycles are skipped and why). A progress bar on stderr; a
summary (cycles per label, skipped per reason) on stdout.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from server.config.settings import Settings
from server.terrain.stations import CROSSINGS, STATIONS, check_stations


def register_collect(tsub: argparse._SubParsersAction) -> None:
    c = tsub.add_parser(
        "collect", help="walk the simulated robot straight over every terrain and border, record labelled cycles"
    )
    c.add_argument("--world", default="park-straight", help="shipped world name or world TOML file")
    c.add_argument(
        "--cycles", type=int, required=True, help="labelled gait cycles to record (skipped ones do not count)"
    )
    c.add_argument("--out", type=Path, required=True, help="dataset directory (a new .jsonl file is created in it)")
    c.add_argument(
        "--seed", type=int, default=0, help="seed of the placements and of the simulator (terrain bumps, noise)"
    )
    c.add_argument("--episode-cycles", type=int, default=5, help="labelled cycles walked per placement")
    c.add_argument(
        "--turn-mix",
        type=float,
        default=0.5,
        help="fraction of episodes whose straight cycles each follow a turning cycle (§4.2.3)",
    )
    c.add_argument(
        "--warmup-cycles",
        type=int,
        default=0,
        help="classified cycles of each placement not to record, after its first step (never recorded)",
    )
    c.add_argument(
        "--stations",
        default=",".join(STATIONS),
        help=f"comma-separated stations visited round-robin (default: {','.join(STATIONS)}; also "
        f"{','.join(CROSSINGS)}: border crossings at 15-45 deg)",
    )
    c.add_argument("--purity", type=float, default=1.0, help="fraction of a cycle's ticks that must agree on the label")
    c.add_argument(
        "--crossing-label",
        choices=("feet", "eq41"),
        default="feet",
        help="at the crossing stations, name a tick by the feet's majority (feet) or, where Eq. 4.1's class "
        "differs (a middle foot over the border), by the feet on each side (eq41; server/terrain/collect.py)",
    )
    c.add_argument("--session", help="dataset file name without .jsonl (default: <world>-<UTC time>-<pid>)")
    c.add_argument("--no-progress", action="store_true", help="no progress bar")
    c.add_argument("--json", action="store_true", help="print the summary as JSON")
    c.set_defaults(func=run_collect)


def run_collect(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from server.robot.sim.world import load_world
    from server.terrain.collect import collect

    settings = Settings.load(args.config)
    try:  # before the world is loaded and the simulator started
        stations = check_stations([s.strip() for s in args.stations.split(",") if s.strip()])
    except ValueError as e:
        raise ValueError(f"terrain collect --{e}") from None
    world = load_world(args.world)
    bar = tqdm(total=args.cycles, unit="cycle", desc=f"collect {world.name}", file=sys.stderr, disable=args.no_progress)

    def progress(n_new: int, stats) -> None:
        bar.update(n_new)
        bar.set_postfix(skipped=sum(stats.skipped.values()), episodes=stats.episodes, refresh=False)

    try:
        path, stats = collect(
            world,
            args.cycles,
            args.out,
            seed=args.seed,
            settings=settings,
            episode_cycles=args.episode_cycles,
            warmup_cycles=args.warmup_cycles,
            turn_mix=args.turn_mix,
            purity=args.purity,
            stations=stations,
            crossing_label=args.crossing_label,
            session=args.session,
            progress=progress,
        )
    finally:
        bar.close()
    result = {"world": world.name, "seed": args.seed, "dataset": str(path), **stats.to_dict()}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f"dataset: {path}")
        for label, n in result["kept"].items():
            print(f"  {label}: {n}")
        print(
            f"skipped: {result['skipped'] or 'none'}; {stats.episodes} episodes, {result['sim_s']} s simulated in "
            f"{result['wall_s']} s"
        )
    return 0
