"""`hexroad sim ...`: walk the simulated robot headless, record its samples and camera."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from control.fusion import Controller
from server.config.settings import Settings
from server.robot.sim.backend import simulated


def register(sub: argparse._SubParsersAction, bench: argparse._SubParsersAction) -> None:
    sim = sub.add_parser("sim", help="the simulated robot").add_subparsers(dest="sim", required=True, metavar="WHAT")
    w = sim.add_parser("walk", help="walk headless in a world and report distance, heading, attitude")
    w.add_argument("--world", default="park-straight", help="shipped world name or world TOML file")
    w.add_argument("--seconds", type=float, default=60.0, help="simulated time to walk [s]")
    w.add_argument("--speed", type=float, default=None, help="forward speed [m/s] (default: gait.default_speed_m_s)")
    w.add_argument("--turn-rate", type=float, default=0.0, help="turn rate [rad/s], counter-clockwise positive")
    w.add_argument("--start", default=None, help="X,Y,HEADING_DEG start pose (default: the world's)")
    w.add_argument("--seed", type=int, default=None, help="simulator seed (default: sim.seed)")
    w.add_argument("--json", action="store_true", help="print one JSON object")
    w.add_argument(
        "--record",
        type=Path,
        help=(
            "directory to save the servo samples: one JSON line per gait cycle (format: perception/terrain/dataset.py)"
        ),
    )
    w.add_argument("--video", type=Path, help="file to save the camera frames (.mp4 or .avi)")
    w.set_defaults(func=walk)
    register_follow(sim)
    register_learn(sim)


def register_learn(sim: argparse._SubParsersAction) -> None:
    le = sim.add_parser("learn", help="the learning wizard (§4.4.4) headless in lockstep: walk each terrain, train")
    le.add_argument("--world", default="park-straight", help="shipped world name or world TOML file")
    le.add_argument(
        "--terrains",
        required=True,
        help="comma-separated sub-terrains in walking order, e.g. asphalt,grass,grass-asphalt",
    )
    le.add_argument(
        "--cycles", type=int, default=None, help="straight cycles per round (default: learning.cycles_per_terrain)"
    )
    le.add_argument("--rounds", type=int, default=1, help="rounds per terrain, each from another place")
    le.add_argument(
        "--validate",
        type=int,
        default=None,
        help="cycles per terrain of the validation walk (default: learning.validation_cycles; 0: none)",
    )
    le.add_argument(
        "--extend",
        type=Path,
        default=None,
        help="an earlier session directory whose kept rounds count (sessions add up)",
    )
    le.add_argument("--merge", type=Path, action="append", default=[], help="a dataset trained on too (repeatable)")
    le.add_argument(
        "--repeat-below",
        type=float,
        default=None,
        help="repeat a round of which fewer than this fraction of cycles were on the terrain by ground truth",
    )
    le.add_argument("--max-repeats", type=int, default=2, help="repeats per round with --repeat-below")
    le.add_argument(
        "--confirm",
        action="store_true",
        help="accept the model even below learning.min_validation_accuracy (else it stays in review, not loaded)",
    )
    le.add_argument("--drive", choices=["semi-autonomous", "manual"], default=None, help="default: learning.drive")
    le.add_argument("--seed", type=int, default=None, help="simulator seed")
    le.add_argument("--out", type=Path, required=True, help="session directory (round files, model, CV report)")
    le.add_argument("--json", action="store_true", help="print one JSON object")
    le.set_defaults(func=learn_cmd)


def learn_cmd(args: argparse.Namespace) -> int:
    from server.learning.headless import learn_in_sim

    terrains = [t.strip() for t in args.terrains.split(",") if t.strip()]
    view = learn_in_sim(
        args.world,
        terrains,
        args.out,
        cycles=args.cycles,
        rounds=args.rounds,
        drive=args.drive,
        seed=args.seed,
        settings=Settings.load(args.config),
        validate=args.validate,
        confirm=args.confirm,
        extend=args.extend,
        merge=list(args.merge),
        repeat_below=args.repeat_below,
        max_repeats=args.max_repeats,
    )
    if args.json:
        print(json.dumps(view))
    else:
        for r in view["rounds"]:
            walk = "validation walk" if r["phase"] == "validate" else "round"
            print(
                f"{r['terrain']} {walk} {r['round']}: {r['on_terrain_by_ground_truth']} of {r['cycles']} cycles on it "
                "(ground truth)" + (": repeated" if r["repeated"] else "")
            )
        print(view["message"])
    return 0 if view["state"] == "done" else 1


def print_result(result: dict, as_json: bool) -> None:
    """One JSON object, or the figures one per line (without the per-cycle list)."""
    if as_json:
        print(json.dumps(result))
    else:
        for k, v in result.items():
            if k != "cycles":
                print(f"{k}: {v}")
    sys.stdout.flush()


def parse_pose(text: str) -> tuple[float, float, float]:
    try:
        x, y, h = (float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"--start: expected X,Y,HEADING_DEG, got {text!r}") from None
    if not all(math.isfinite(v) for v in (x, y, h)):
        raise ValueError(f"--start: values must be finite, got {text!r}")
    return x, y, h


def walk(args: argparse.Namespace) -> int:
    """The runtime in lockstep on a constant command (server/experiments/walk.py); frames from its camera."""
    from server.experiments.walk import ConstantWalk

    if not (args.seconds > 0 and math.isfinite(args.seconds)):
        raise ValueError(f"--seconds must be a positive number, got {args.seconds}")
    settings = Settings.load(args.config)
    recorder: Any = None
    writer: Any = None  # cv2.VideoWriter
    frames = 0
    last_frame = None

    def record(ev, truth) -> None:
        if recorder is not None:
            recorder.write(ev.cycle, truth.sub_terrain, meta=truth.as_dict())

    def write_frame(_ev=None) -> None:  # the runtime's newest camera frame, once each
        nonlocal frames, last_frame
        frame = w.rt.snapshot().frame
        if frame is not None and frame is not last_frame:
            writer.write(frame.rgb[:, :, ::-1])
            frames += 1
            last_frame = frame

    w = ConstantWalk.start(
        args.world,
        settings,
        speed=args.speed,
        turn=args.turn_rate,
        seed=args.seed,
        start=parse_pose(args.start) if args.start else None,
        camera=args.video is not None,
        on_cycle=record,
    )
    try:
        if args.record:
            from server.terrain.dataset import DatasetWriter

            recorder = DatasetWriter(args.record, world=w.rt.world.name)
        if args.video:
            import cv2

            fourcc = cv2.VideoWriter.fourcc(*("mp4v" if args.video.suffix == ".mp4" else "MJPG"))
            args.video.parent.mkdir(parents=True, exist_ok=True)
            size = (settings.camera.width, settings.camera.height)
            writer = cv2.VideoWriter(str(args.video), fourcc, settings.camera.fps, size)
            if not writer.isOpened():
                raise OSError(f"--video: cannot write {args.video}")
            w.rt.add_tick_hook(write_frame)
        x0, y0, _ = simulated(w.rt.backend).pose()
        wall0 = time.perf_counter()
        w.run(args.seconds)
        wall = time.perf_counter() - wall0
        if writer is not None:
            write_frame()  # a frame rendered after the last gait tick
    finally:
        if recorder is not None:
            recorder.close()
        if writer is not None:
            writer.release()
        w.close()
    x1, y1, _ = simulated(w.rt.backend).pose()
    heading_change = float(np.rad2deg(np.sum(np.diff(np.unwrap(w.headings)))))
    result = {
        "world": w.rt.world.name,
        "seconds": args.seconds,
        "distance_m": round(float(np.hypot(x1 - x0, y1 - y0)), 4),
        "heading_change_deg": round(heading_change, 2),
        "max_roll_deg": round(float(np.rad2deg(w.max_roll)), 2),
        "max_pitch_deg": round(float(np.rad2deg(w.max_pitch)), 2),
        "real_time_factor": round(args.seconds / wall, 2),  # simulated / wall time, camera included when on
        "camera": writer is not None,
        "gait_cycles": len(w.cycles),
        "e_threshold_ticks": w.rt.gait.e_threshold,
        "unreachable_ticks": w.rt.gait.unreachable,
        "cycles": [t.as_dict() for t in w.truths],
    }
    if recorder is not None:
        result["record"] = str(recorder.path)
    if writer is not None:
        result["video"] = str(args.video)
        result["video_frames"] = frames
    print_result(result, args.json)
    return 0


def register_follow(sim: argparse._SubParsersAction) -> None:
    f = sim.add_parser("follow", help="closed-loop road following in lockstep: visual, tactile or fused")
    f.add_argument("--controller", choices=[c.value for c in Controller], required=True)
    f.add_argument("--scenario", help="shipped scenario name (lid, false-positive) or scenario TOML file")
    f.add_argument("--world", help="shipped world name or world TOML file (default: the scenario's)")
    f.add_argument("--seconds", type=float, default=None, help="simulated time [s] (default: the scenario's, else 120)")
    f.add_argument("--start", default=None, help="X,Y,HEADING_DEG start pose")
    f.add_argument("--model", type=Path, default=None, help="terrain model (.skops; default: the shipped one)")
    f.add_argument("--seed", type=int, default=None, help="simulator seed")
    f.add_argument("--json", action="store_true", help="print one JSON object")
    f.add_argument("--plot", type=Path, help="draw the seed's Fig. 5.12 for this run into a PNG")
    f.set_defaults(func=follow_cmd)


def follow_cmd(args: argparse.Namespace) -> int:
    from server.experiments.follow import follow
    from server.experiments.plots import plot_run
    from server.experiments.scenario import load_scenario

    if args.scenario is None and args.world is None:
        raise ValueError("sim follow: give --world or --scenario")
    scenario = load_scenario(args.scenario) if args.scenario else None
    if scenario is not None and args.world:
        raise ValueError("sim follow: --world and --scenario exclude each other (a scenario names its world)")
    from server.experiments.progress import Progress

    start = parse_pose(args.start) if args.start else None
    seconds = args.seconds if args.seconds is not None else (scenario.duration_s if scenario else 120.0)
    progress = Progress(seconds)
    try:
        result, rt = follow(
            args.controller,
            world=args.world,
            scenario=scenario,
            seconds=args.seconds,
            start=start,
            model=args.model,
            seed=args.seed,
            settings=Settings.load(args.config),
            progress=progress,
        )
    finally:
        progress.close()
    if args.plot:
        plot_run(result, rt.world, args.plot, title=f"{result['scenario'] or result['world']}: {args.controller}")
        result["plot"] = str(args.plot)
    print_result(result, args.json)
    return 0
