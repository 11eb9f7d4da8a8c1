"""`hexroad sim bus`: the simulated robot's 18 servos on a pseudo-terminal, as AX-12A on Protocol 1.0.

  hexroad sim bus [--world NAME] [--baud B] [--rate R] [--seconds S]

prints the ``/dev/pts/N`` device on its first stdout line and serves it until SIGINT / SIGTERM
(or ``--seconds``). The bus emulator (server/robot/ax12/emulator.py) answers the driver with the
simulated robot's physics: a :class:`~server.robot.sim.realtime.RealtimeSim` steps MuJoCo paced to
the wall clock and :class:`~server.robot.sim.realtime.SimServoBackend` turns goal writes into
servo goals and reads into present position, speed and load. So
``hexroad serve --serial /dev/pts/N`` walks the simulated robot through the real AX-12A driver.

On stop it prints one JSON line: the robot's travel (start and end pose, distance), how many goal
writes and packets it served, and the real-time statistics of the simulation.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import threading


def _sim_verbs(sub: argparse._SubParsersAction) -> argparse._SubParsersAction:
    """The sub-commands of `hexroad sim` (registered by sim_cmd), created if absent."""
    sim = sub.choices.get("sim")
    if sim is None:
        return sub.add_parser("sim", help="the simulated robot").add_subparsers(
            dest="sim", required=True, metavar="WHAT"
        )
    for action in sim._actions:  # argparse keeps the sub-parsers action only here
        if isinstance(action, argparse._SubParsersAction):
            return action
    return sim.add_subparsers(dest="sim", required=True, metavar="WHAT")


def register(sub: argparse._SubParsersAction, bench: argparse._SubParsersAction) -> None:
    q = _sim_verbs(sub).add_parser(
        "bus", help="serve the simulated robot's servos as AX-12A on a pty (prints /dev/pts/N) until stopped"
    )
    q.add_argument("--world", default=None, help="shipped world name or world TOML file (default: service.world)")
    q.add_argument("--baud", type=int, default=None, help="bus baud rate [bit/s] (default: bus.baud, 1000000)")
    q.add_argument("--rate", type=float, default=1.0, help="simulated seconds per wall second (default 1: real time)")
    q.add_argument("--seed", type=int, default=None, help="simulator seed (default: sim.seed)")
    q.add_argument("--start", default=None, help="X,Y,HEADING_DEG start pose (default: the world's)")
    q.add_argument(
        "--seconds", type=float, default=None, help="stop after this many wall seconds (default: until stopped)"
    )
    q.set_defaults(func=run_sim_bus)


def run_sim_bus(args: argparse.Namespace) -> int:
    import os

    import numpy as np

    from server.config.settings import Settings
    from server.robot.sim.realtime import RealtimeSim, sim_bus_emulator
    from server.robot.sim.simulator import SimRobot
    from server.robot.sim.world import load_world

    if not (args.rate > 0 and math.isfinite(args.rate)):
        raise ValueError(f"--rate must be a positive number, got {args.rate}")
    if args.seconds is not None and not (args.seconds > 0 and math.isfinite(args.seconds)):
        raise ValueError(f"--seconds must be a positive number, got {args.seconds}")
    settings = Settings.load(getattr(args, "config", None) or os.environ.get("HEXROAD_CONFIG"))
    baud = args.baud or settings.bus.baud
    world = load_world(args.world or settings.service.world)
    robot = SimRobot(world, settings, seed=args.seed)
    if args.start:
        from server.cli.sim import parse_pose

        robot.place(*parse_pose(args.start))

    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    rt = RealtimeSim(robot, rate=args.rate)
    emu = sim_bus_emulator(rt, baud=baud, servo_ids=settings.bus.servo_ids)
    x0, y0, h0 = robot.pose()
    try:
        rt.start()
        emu.start()
        print(emu.device, flush=True)
        print(
            f"simulated PhantomX in {world.name}: 18 AX-12A (ids {list(settings.bus.servo_ids)}) on {emu.device} at "
            f"{baud} bit/s, {args.rate:g}x real time; Ctrl-C stops",
            file=sys.stderr,
            flush=True,
        )
        while not stop.wait(0.2):
            if args.seconds is not None and rt.stats().wall_s >= args.seconds:
                break
            if rt.error is not None:
                raise RuntimeError(f"the simulation stopped: {rt.error}")
    finally:
        emu.stop()
        rt.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    x1, y1, h1 = robot.pose()
    st = rt.stats()
    print(
        json.dumps(
            {
                "device": emu.device,
                "world": world.name,
                "start": [round(x0, 4), round(y0, 4), round(float(np.rad2deg(h0)), 2)],
                "end": [round(x1, 4), round(y1, 4), round(float(np.rad2deg(h1)), 2)],
                "distance_m": round(float(np.hypot(x1 - x0, y1 - y0)), 4),
                "goal_writes": emu.backend.goals,
                "packets": emu.packets,
                "bad_packets": emu.bad_packets,
                "realtime": st.as_dict(),
            }
        ),
        flush=True,
    )
    return 0
