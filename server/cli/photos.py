"""`hexroad bench photos`: both road masks' IoU on the shared real photographs (../shared/data/roads).

See server/vision/photos.py for the ground truth (the folder's MANIFEST.md classes) and the IoU.
"""

from __future__ import annotations

import argparse
import json
import time

from server.config.settings import Settings


def register(sub: argparse._SubParsersAction, bench: argparse._SubParsersAction) -> None:
    b = bench.add_parser(
        "photos", help="road IoU of the colour and intrinsic masks on the shared real photographs (lower half)"
    )
    b.add_argument(
        "--roads", default=None, help="the photographs' folder (default: HEXROAD_ROADS_DIR, else ../shared/data/roads)"
    )
    b.add_argument("--json", action="store_true", help="print one JSON object (summary and per-image rows)")
    b.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from server.vision.photos import SHOWN_ROADS, evaluate, roads_dir, summarise

    d = roads_dir(args.roads)
    t0 = time.perf_counter()
    rows = evaluate(d, Settings.load(args.config))
    summary = summarise(rows)
    result = {
        "folder": str(d),
        "folder_shown": SHOWN_ROADS if args.roads is None else str(args.roads),
        "images": len(rows),
        "summary": summary,
        "thetas_deg": {r["source"]: r["theta_deg"] for r in rows},
        "rows": rows,
        "wall_s": round(time.perf_counter() - t0, 1),
    }
    if args.json:
        print(json.dumps(result))
    else:
        print("| images | n | colour IoU | intrinsic IoU |\n|---|---|---|---|")
        for name, g in summary.items():
            print(f"| {name} | {g['n']} | {g['colour']:.3f} | {g['intrinsic']:.3f} |")
    return 0
