"""`hexroad terrain train|eval` and `hexroad bench terrain` (§2.2.3, §4.2.1, Table 5.1).

``terrain train DIR --cv 2 --out MODEL [--json]``: features of every gait cycle of the dataset DIR,
a k-fold cross-validation report (text and PNG beside the model, ``MODEL.cv.txt`` / ``MODEL.cv.png``),
then the model trained on all cycles, saved with skops. ``terrain eval [MODEL] DIR [--json]``: the
model's report on another dataset (MODEL default: ``default_model_path()``, the shipped model).
``terrain info [MODEL] [--json]``: the model's card (server/terrain/card.py: terrains, cycles,
validation accuracy, date, robot, feature version, settings hash; a file without a card: what its
metadata knows). ``terrain collect``: see server/cli/terrain_collect.py. ``--json`` prints
``accuracy``, ``per_class_recall`` (by generic class), ``labels``, ``confusion`` (rows true,
columns predicted), the same per sub-terrain (``sub_*``), and where the files went.

``bench terrain --json``: features + prediction time per gait cycle on synthetic cycles
(target ≤ 2 ms).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from perception.terrain.classes import ClassMap
from perception.terrain.features import FEATURE_VERSION, CycleWindow, cycle_features
from perception.terrain.report import accuracy_by_turn, build_report, confusion_png, turn_table_text
from server.config.settings import Settings
from server.terrain.dataset import default_model_path, load_features, load_model
from server.terrain.training import quantize_result, save_result, train_dataset


def register(sub: argparse._SubParsersAction, bench: argparse._SubParsersAction) -> None:
    p = sub.add_parser("terrain", help="terrain classifier: train, evaluate")
    tsub = p.add_subparsers(dest="terrain_command", required=True, metavar="WHAT")

    tr = tsub.add_parser("train", help="train the SVM on a gait-cycle dataset, with a k-fold CV report")
    tr.add_argument("dataset", help="dataset directory (*.jsonl) or file")
    tr.add_argument("--cv", type=int, default=2, help="folds of the cross-validation (0 = none; seed: 2)")
    tr.add_argument("--out", required=True, help="model file to write (.skops)")
    tr.add_argument("--road", help="comma-separated road terrains (default: asphalt,wood)")
    tr.add_argument("--png", help="confusion-matrix picture (default: MODEL.cv.png)")
    tr.add_argument("--seed", type=int, default=0, help="shuffling of the CV folds")
    tr.add_argument(
        "--quantize-bits",
        type=int,
        default=None,
        help="round the saved model's support vectors to 2**-N (smaller file; see quantize_support_vectors)",
    )
    tr.add_argument("--json", action="store_true", help="print the report as JSON")
    tr.set_defaults(func=run_train)

    ev = tsub.add_parser("eval", help="report of a model on a gait-cycle dataset")
    ev.add_argument(
        "model",
        nargs="?",
        default=None,
        help="model file (.skops; default: the shipped server/models/terrain_default.skops)",
    )
    ev.add_argument("dataset", help="dataset directory (*.jsonl) or file")
    ev.add_argument("--png", help="write the confusion matrices as a PNG picture")
    ev.add_argument("--json", action="store_true", help="print the report as JSON")
    ev.set_defaults(func=run_eval)

    info = tsub.add_parser("info", help="a model's card: what it was trained on, its validation accuracy")
    info.add_argument(
        "model",
        nargs="?",
        default=None,
        help="model file (.skops; default: the shipped server/models/terrain_default.skops)",
    )
    info.add_argument("--json", action="store_true", help="print the card as JSON")
    info.set_defaults(func=run_info)

    kn = tsub.add_parser(
        "kernels", help="the validation walk's kernel grid: every (gamma, C) fitted on DATASET, scored on VALIDATION"
    )
    kn.add_argument("dataset", help="training dataset directory (*.jsonl) or file, e.g. a wizard session")
    kn.add_argument("validation", help="validation dataset, e.g. SESSION/validation")
    kn.add_argument("--also", action="append", default=[], help="another dataset to score each pair on (repeatable)")
    kn.add_argument("--json", action="store_true", help="print JSON")
    kn.set_defaults(func=run_kernels)

    from server.cli.terrain_collect import register_collect

    register_collect(tsub)

    b = bench.add_parser("terrain", help="features + prediction time per gait cycle (target <= 2 ms)")
    b.add_argument("--cycles", type=int, default=200, help="gait cycles to time")
    b.add_argument("--model", help="model to time (default: one trained on synthetic cycles)")
    b.add_argument("--bus-hz", type=float, default=50.0, help="servo sample rate of the synthetic cycles")
    b.add_argument("--json", action="store_true", help="print JSON (the default output is JSON too)")
    b.set_defaults(func=run_bench)


def _warn_skipped(ds) -> list[str]:
    out = [str(s) for s in ds.skipped]
    for s in out:
        print(f"hexroad: warning: {s}", file=sys.stderr)
    return out


def run_train(args: argparse.Namespace) -> int:
    settings = Settings.load(args.config)
    class_map = ClassMap(road=frozenset(r.strip() for r in args.road.split(","))) if args.road else ClassMap()
    if args.cv and args.cv < 2:
        raise ValueError("--cv must be 0 (none) or >= 2 folds")
    res = train_dataset(
        args.dataset,
        settings,
        class_map=class_map,
        cv=args.cv,
        seed=args.seed,
        on_skipped=lambda s: print(f"hexroad: warning: {s}", file=sys.stderr),
    )
    report = res.report
    if args.quantize_bits is not None:
        quantize_result(res, args.quantize_bits)
    save_result(res, args.out, args.png)
    result: dict = {
        "model": str(args.out),
        "feature_version": FEATURE_VERSION,
        "n_cycles": res.n_cycles,
        "skipped": res.skipped,
    }
    if report:
        result.update(report.to_dict())
        result.update({"report_text": res.files["report_text"], "png": res.files["png"]})
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        if report:
            print(report.to_text(), end="")
            print(f"report: {result['report_text']}, {result['png']}")
        print(f"model: {args.out} ({res.n_cycles} gait cycles, feature version {FEATURE_VERSION})")
    return 0


def run_eval(args: argparse.Namespace) -> int:
    settings = Settings.load(args.config)
    if args.model is None:
        args.model = str(default_model_path())
    model = load_model(args.model)
    x, labels, ds = load_features(args.dataset, settings.terrain.resample_hz)
    skipped = _warn_skipped(ds)
    try:
        model.class_map.map(sorted(set(labels)))
    except ValueError as e:
        raise ValueError(f"{args.dataset}: {e}") from None
    pred_sub = model.predict_sub(x).astype(str)  # one prediction per cycle, for both reports
    report = build_report(labels, pred_sub, model.class_map, kind="evaluation")
    result = {"model": str(args.model), **report.to_dict(), "skipped": skipped}
    turns = [r.turn_rad_s for r in ds.records]
    by_turn = None
    if any(abs(t) > 0 for t in turns):  # the dataset holds turning cycles (§4.2.3): how far the model holds
        by_turn = accuracy_by_turn(turns, model.class_map.map(labels), model.class_map.map(pred_sub))
        result["by_turn"] = by_turn
    if args.png:
        Path(args.png).write_bytes(confusion_png(report))
        result["png"] = args.png
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(report.to_text(), end="")
        if by_turn:
            print("\n" + turn_table_text(by_turn), end="")
    return 0


def run_info(args: argparse.Namespace) -> int:
    from server.terrain.card import card_of, card_text

    path = args.model or str(default_model_path())
    card = {"model": path, **card_of(load_model(path))}
    if args.json:
        print(json.dumps(card, indent=2))
    else:
        print(f"model: {path}")
        print(card_text(card), end="")
    return 0


def run_kernels(args: argparse.Namespace) -> int:
    """learning.gamma_grid x learning.c_grid as the wizard scores it (classifier.select_kernel), and
    each pair's accuracy (generic class) on further datasets."""
    from perception.terrain.classifier import fit_pipeline, select_kernel

    settings = Settings.load(args.config)
    ls, hz = settings.learning, settings.terrain.resample_hz
    x, y, _ = load_features(args.dataset, hz)
    xv, yv, _ = load_features(args.validation, hz)
    cm = ClassMap()
    mirror = settings.terrain.mirror_borders
    choice = select_kernel(x, y, xv, yv, gammas=ls.gamma_grid, cs=ls.c_grid, class_map=cm, mirror=mirror)
    others = [(d, *load_features(d, hz)[:2]) for d in args.also]
    for row in choice.grid:
        if others:
            model = fit_pipeline(x, np.asarray(y), row["c"], row["gamma"], mirror)
            row["also"] = {
                d: float(np.mean(np.array(cm.map(model.predict(xo))) == np.array(cm.map(yo)))) for d, xo, yo in others
            }
    out = {"chosen": {"gamma": choice.gamma, "c": choice.c, "accuracy": choice.accuracy}, "grid": choice.grid}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for row in choice.grid:
            also = "".join(f"  {v:6.1%}" for v in row.get("also", {}).values())
            print(f"gamma {row['gamma']!s:>8}  C {row['c']:>6g}  validation {row['accuracy']:6.1%}{also}")
        print(f"chosen: gamma {choice.gamma}, C {choice.c:g}")
    return 0


def run_bench(args: argparse.Namespace) -> int:
    from perception.terrain.classifier import train as fit
    from perception.terrain.synthetic import synthetic_cycle

    rng = np.random.default_rng(0)
    labels = ["asphalt", "grass", "dirt", "asphalt-grass", "grass-asphalt", "asphalt-dirt", "dirt-asphalt"]
    if args.model:
        model = load_model(args.model)
    else:
        x = [cycle_features(synthetic_cycle(lab, rng, bus_hz=args.bus_hz)) for lab in labels for _ in range(40)]
        model = fit(np.array(x), [lab for lab in labels for _ in range(40)])
    cycles = [synthetic_cycle(labels[i % len(labels)], rng, index=i, bus_hz=args.bus_hz) for i in range(args.cycles)]
    k = Settings.load(args.config).terrain.cycles_per_prediction
    window = CycleWindow(k, min_cycles=1)  # as the runtime's gait loop (server/runtime/loops.py)
    feat, pred, total = [], [], []
    for c in cycles:
        t0 = time.perf_counter()
        window.push(cycle_features(c))
        t1 = time.perf_counter()
        model.predict_one(window.combined())
        t2 = time.perf_counter()
        feat.append(t1 - t0)
        pred.append(t2 - t1)
        total.append(t2 - t0)

    def ms(v: list[float]) -> dict:
        a = np.asarray(v) * 1e3
        return {
            "median": round(float(np.median(a)), 4),
            "p95": round(float(np.percentile(a, 95)), 4),
            "max": round(float(a.max()), 4),
        }

    samples = float(np.mean([len(c.samples) for c in cycles]))
    out = {
        "cycles": args.cycles,
        "samples_per_cycle": round(samples, 1),
        "bus_hz": args.bus_hz,
        "cycles_per_prediction": k,
        "support_vectors": int(model.pipeline.named_steps["svm"].support_vectors_.shape[0]),
        "features_ms": ms(feat),
        "predict_ms": ms(pred),
        "total_ms": ms(total),
        "target_ms": 2.0,
        "meets_target": bool(np.median(np.asarray(total) * 1e3) <= 2.0),  # median: p95 shows machine load
    }
    print(json.dumps(out, indent=2))
    return 0
