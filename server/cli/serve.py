"""`hexroad serve` (the service: REST + dashboard + rerun over the runtime) and `hexroad bench serve`.

The wiring is server/service/serve.py, the benchmark server/service/bench.py; here are their
command lines. Ctrl-C or SIGTERM stops the servers, closes the runtime and finishes the recording. Off loopback
the service needs a token (server/service/auth.py), printed in the URLs it shows.
"""

from __future__ import annotations

import argparse
import asyncio
import sys

from server.config.settings import check_token
from server.service.auth import access_token
from server.service.bench import run_bench
from server.service.serve import serve, settings_and_runtime
from server.service.soak import run_soak


def register(sub: argparse._SubParsersAction, bench: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "serve",
        help="run the service: the robot (default: simulated, park-curved), REST API, dashboard, rerun",
        description=(
            "Run the supervisor with its REST API (/docs), viser dashboard, teleop page (/teleop) and rerun viewer."
        ),
    )
    _common(p)
    p.add_argument("--host", help="address every server binds to (default: service.host, 127.0.0.1)")
    p.add_argument("--port", type=int, help="REST port (default: service.port, 8000; 0 = any free)")
    p.add_argument(
        "--token",
        help="access token needed off loopback (default: service.token, HEXROAD_SERVICE__TOKEN; none: one is "
        "generated and printed in the URLs); not used on 127.0.0.1 unless service.require_token",
    )
    p.add_argument("--dashboard-port", type=int, help="viser dashboard port (default: service.dashboard_port, 8080)")
    p.add_argument(
        "--rerun-port",
        type=int,
        help="rerun gRPC port; the web viewer is on the next one (default: service.rerun_port, 9876)",
    )
    p.add_argument("--record", metavar="FILE.rrd", help="also write the rerun recording to this file")
    p.add_argument("--no-dashboard", action="store_true", help="no viser dashboard")
    p.add_argument("--no-rerun", action="store_true", help="no rerun gRPC server or web viewer (--record still writes)")
    p.add_argument("--seconds", type=float, help="exit after this many seconds (default: run until Ctrl-C / SIGTERM)")
    p.set_defaults(func=run)

    b = bench.add_parser(
        "serve",
        help="gait tick lateness with dashboard clients connected and REST polling",
        description=(
            "Run the live service, connect N websocket clients to the dashboard and poll GET /api/status, "
            "report the gait tick lateness."
        ),
    )
    _common(b)
    b.add_argument("--seconds", type=float, default=30.0, help="measured time [s] (default 30)")
    b.add_argument(
        "--clients",
        type=int,
        default=3,
        help="dashboard (viser websocket) clients (default 3; 0 with --poll-hz 0 --no-rerun: the baseline)",
    )
    b.add_argument(
        "--poll-hz", type=float, default=20.0, help="REST polling rate of GET /api/status [Hz] (default 20; 0 = none)"
    )
    b.add_argument("--walk", action="store_true", default=True, help=argparse.SUPPRESS)
    b.add_argument("--no-rerun", action="store_true", help="without the rerun logger and its gRPC server")
    b.add_argument(
        "--browser",
        action="store_true",
        help="also open the dashboard twice, the teleop page and the rerun viewer in headless Chromium",
    )
    b.add_argument(
        "--screenshot",
        default="bench-rerun-viewer.png",
        help="with --browser: where to save the rerun viewer's screenshot at the end (its latency in the top bar)",
    )
    b.add_argument("--json", action="store_true", help="print JSON")
    b.set_defaults(func=run_bench)

    k = bench.add_parser(
        "soak",
        help="the live service under load and faults for a stated time: crashes, lost commands, RSS, stop time",
        description=(
            "Run the live service (half the time simulated, half behind the emulated AX-12A bus) with dashboard "
            "clients, REST polling and commands, camera faults, pushes and bus faults; report crashes, commands "
            "sent/refused/lost, RSS growth, tick lateness p99, stop time and the safe state after each bus fault."
        ),
    )
    k.add_argument("--world", help="shipped world name or a world TOML file (default: service.world)")
    k.add_argument("--seed", type=int, help="simulator seed (default: sim.seed)")
    k.add_argument("--seconds", type=float, default=600.0, help="soak time [s], both phases (default 600)")
    k.add_argument("--clients", type=int, default=3, help="dashboard (viser websocket) clients (default 3)")
    k.add_argument("--hz", type=float, default=20.0, help="REST polling and command rate [Hz] (default 20)")
    k.add_argument("--json", action="store_true", help="print JSON")
    k.set_defaults(func=run_soak)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--world", help="shipped world name or a world TOML file (default: service.world, park-curved)")
    p.add_argument("--seed", type=int, help="simulator seed (default: sim.seed)")
    p.add_argument(
        "--serial",
        metavar="DEV",
        help="drive the real robot's AX-12A bus on DEV (e.g. /dev/ttyUSB0, or the /dev/pts/N "
        "of `hexroad sim bus`) instead of the simulator (default: bus.port; none = the simulator)",
    )
    p.add_argument(
        "--camera",
        metavar="SRC",
        default="auto",
        help="with --serial: USB camera index or path, e.g. 0 or /dev/video0; 'none' = no camera, tactile steers "
        "(default: /dev/video0 when it exists, else none)",
    )


def _print_ready(links: dict[str, str]) -> None:
    lines = [
        "hexroad serve: ready (Ctrl-C to stop)",
        f"  REST       {links['rest']}  (OpenAPI: {links['docs']})",
        f"  teleop     {links['teleop']}",
    ]
    if "dashboard" in links:
        lines.append(f"  dashboard  {links['dashboard']}")
    if "rerun" in links:
        lines.append(f"  rerun      {links['rerun']}  (read-only, no token)")
    if "token" in links:
        lines += [
            f"  home       {links['home']}",
            f"  token      {links['token']}  (REST: send 'Authorization: Bearer <token>'; pages: the URLs above "
            "set a cookie; GET /api/status is open)",
        ]
    print("\n".join(lines), flush=True)


def _check_ports(args: argparse.Namespace) -> None:
    """Every port option in range, before anything starts (ValueError naming the option)."""
    for option, value, top in (
        ("--port", args.port, 65535),
        ("--dashboard-port", args.dashboard_port, 65535),
        ("--rerun-port", args.rerun_port, 65534),  # the web viewer takes the next port
    ):
        if value is not None and not 0 <= value <= top:
            raise ValueError(f"{option}: must be a port in 0..{top}, got {value}")


def run(args: argparse.Namespace) -> int:
    _check_ports(args)
    if args.token is not None:  # before the runtime is built
        try:
            check_token(args.token)
        except ValueError as e:
            raise ValueError(f"--{e}") from None  # "--token: ..."
    settings, rt = settings_and_runtime(args)
    s = settings.service
    host = args.host or s.host
    port = s.port if args.port is None else args.port
    dport = None if args.no_dashboard else (s.dashboard_port if args.dashboard_port is None else args.dashboard_port)
    rport = None if args.no_rerun else (s.rerun_port if args.rerun_port is None else args.rerun_port)
    token = access_token(host, s, args.token)
    if token is None and args.token:
        note = f"hexroad serve: {host} is loopback, open without a token (service.require_token to need it)"
        print(note, file=sys.stderr)
    asyncio.run(
        serve(
            rt,
            host=host,
            port=port,
            dashboard_port=dport,
            rerun_port=rport,
            record=args.record,
            seconds=args.seconds,
            on_ready=_print_ready,
            token=token,
        )
    )
    print("hexroad serve: stopped", flush=True)
    return 0
