"""`hexroad serve` (the service: REST + dashboard + rerun over the runtime) and `hexroad bench serve`.

One process, one asyncio loop: the runtime's loops and uvicorn share it (every REST handler is
non-blocking); viser runs its own thread and loop, the dashboard and the rerun logger one thread
each, and the rerun web viewer's static files a child process (``rerun --serve-web``), all bound to
``--host``. Ctrl-C or SIGTERM stops the servers, closes the runtime and finishes the recording.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable
from typing import Any

from server.config.settings import Settings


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
    b.add_argument("--json", action="store_true", help="print JSON")
    b.set_defaults(func=run_bench)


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


def free_port(host: str = "127.0.0.1") -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def _port_free(host: str, port: int) -> bool:
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


class _Server:
    """uvicorn.Server without its own signal handling (the service installs one for everything)."""

    def __new__(cls, config: Any) -> Any:
        import uvicorn

        class S(uvicorn.Server):
            @contextlib.contextmanager
            def capture_signals(self):
                yield

        return S(config)


async def serve(
    runtime: Any,
    *,
    host: str,
    port: int,
    dashboard_port: int | None,
    rerun_port: int | None,
    record: str | None = None,
    seconds: float | None = None,
    on_ready: Callable[[dict[str, str]], None] | None = None,
    install_signals: bool = True,
) -> dict[str, Any]:
    """Run runtime + REST + dashboard + rerun until a signal, ``seconds``, or the runtime ends."""
    import uvicorn

    from server.service.api import create_app
    from web.dashboard import Dashboard
    from web.telemetry import Telemetry

    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    if install_signals:
        for sig in (signal.SIGINT, signal.SIGTERM):
            with contextlib.suppress(NotImplementedError, RuntimeError):
                loop.add_signal_handler(sig, stop.set)

    links: dict[str, str] = {}
    app = create_app(runtime, links=links)
    config = uvicorn.Config(app, host=host, port=port, log_level="warning", lifespan="on", ws="websockets-sansio")
    server = _Server(config)
    # The runtime's loops get an event loop (and a thread) of their own: a REST request, a status
    # stream or a dashboard callback on this loop never delays a gait tick.
    rt_task = asyncio.create_task(asyncio.to_thread(_run_runtime, runtime), name="runtime")
    srv_task = asyncio.create_task(server.serve(), name="rest")
    dash = tele = None
    info: dict[str, Any] = {}
    try:
        while not server.started:
            if srv_task.done():
                exc = srv_task.exception()
                if isinstance(exc, SystemExit) or exc is None:
                    raise OSError(f"REST: cannot listen on {host}:{port} (address in use or not available)")
                raise exc
            if rt_task.done():
                rt_task.result()
                raise RuntimeError("runtime ended before the service started")
            await asyncio.sleep(0.02)
        rest_port = server.servers[0].sockets[0].getsockname()[1]
        rest = f"http://{host}:{rest_port}"
        links.update({"rest": rest, "teleop": f"{rest}/teleop", "docs": f"{rest}/docs"})
        if dashboard_port is not None:
            dash = Dashboard(runtime, host=host, port=dashboard_port, teleop_url=f"{rest}/teleop")
            got = await asyncio.to_thread(dash.start)
            links["dashboard"] = dash.url
            if dashboard_port and got != dashboard_port:
                print(f"hexroad serve: dashboard port {dashboard_port} was taken; serving on {got}", file=sys.stderr)
        if rerun_port is not None or record:
            web_port = None
            grpc_port = None
            if rerun_port is not None:
                grpc_port = rerun_port or free_port(host)
                web_port = grpc_port + 1 if rerun_port else free_port(host)
                for what, pt in (("rerun gRPC", grpc_port), ("rerun web viewer", web_port)):
                    if not _port_free(host, pt):
                        raise OSError(f"{what}: port {pt} on {host} is in use (choose --rerun-port)")
            tele = Telemetry(runtime, host=host, grpc_port=grpc_port, web_port=web_port, record=record)
            await asyncio.to_thread(tele.start)
            if tele.viewer_url:
                links["rerun"] = tele.viewer_url
            if tele.grpc_uri:
                links["rerun_grpc"] = tele.grpc_uri
        info.update(links)
        if on_ready:
            on_ready(dict(links))
        waits = [asyncio.create_task(stop.wait(), name="signal"), rt_task, srv_task]
        if seconds is not None:
            waits.append(asyncio.create_task(asyncio.sleep(seconds), name="timer"))
        done, _ = await asyncio.wait(waits, return_when=asyncio.FIRST_COMPLETED)
        for t in done:
            if t is rt_task and t.exception():
                raise t.exception()  # type: ignore[misc]
        for t in waits:
            if t not in (rt_task, srv_task):
                t.cancel()
        return info
    finally:
        server.should_exit = True
        runtime.close()
        with contextlib.suppress(asyncio.TimeoutError, Exception, SystemExit):
            await asyncio.wait_for(asyncio.gather(rt_task, return_exceptions=True), 5.0)
        with contextlib.suppress(asyncio.TimeoutError, Exception, SystemExit):
            await asyncio.wait_for(asyncio.gather(srv_task, return_exceptions=True), 5.0)
        if dash is not None:
            await asyncio.to_thread(dash.stop)
        if tele is not None:
            await asyncio.to_thread(tele.close)
        if install_signals:
            for sig in (signal.SIGINT, signal.SIGTERM):
                with contextlib.suppress(Exception):
                    loop.remove_signal_handler(sig)


def _run_runtime(runtime: Any) -> None:
    """The runtime on a new event loop in the calling thread, until ``runtime.close()``."""
    asyncio.run(runtime.run())


def _settings_and_runtime(args: argparse.Namespace) -> tuple[Settings, Any]:
    from server.runtime.supervisor import Runtime

    settings = Settings.load(getattr(args, "config", None) or os.environ.get("HEXROAD_CONFIG"))
    port = getattr(args, "serial", None) or settings.bus.port
    if port:  # the real robot (or `hexroad sim bus`): server/robot/hardware.py
        from server.robot.hardware import runtime_for_serial
        from server.robot.interfaces import ServoBusError

        try:
            return settings, runtime_for_serial(port, settings, _camera_source(getattr(args, "camera", "auto")))
        except ServoBusError as e:
            raise OSError(str(e)) from None  # one line for the user, as for any device error
    world = args.world or settings.service.world
    rt = Runtime.for_sim(world, settings, lockstep=False, seed=args.seed)
    return settings, rt


def _camera_source(arg: str | None) -> str | None:
    """--camera: 'auto' = /dev/video0 if present, 'none' = no camera, else the index or path given."""
    if arg is None or arg.lower() in ("none", "off", ""):
        return None
    if arg == "auto":
        return "/dev/video0" if os.path.exists("/dev/video0") else None
    return arg


def _print_ready(links: dict[str, str]) -> None:
    lines = [
        "hexroad serve: ready (Ctrl-C to stop)",
        f"  REST       {links['rest']}  (OpenAPI: {links['docs']})",
        f"  teleop     {links['teleop']}",
    ]
    if "dashboard" in links:
        lines.append(f"  dashboard  {links['dashboard']}")
    if "rerun" in links:
        lines.append(f"  rerun      {links['rerun']}")
    print("\n".join(lines), flush=True)


def run(args: argparse.Namespace) -> int:
    settings, rt = _settings_and_runtime(args)
    s = settings.service
    host = args.host or s.host
    port = s.port if args.port is None else args.port
    dport = None if args.no_dashboard else (s.dashboard_port if args.dashboard_port is None else args.dashboard_port)
    rport = None if args.no_rerun else (s.rerun_port if args.rerun_port is None else args.rerun_port)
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
        )
    )
    print("hexroad serve: stopped", flush=True)
    return 0


# -- benchmark ---------------------------------------------------------------------------------

_CLIENTS = textwrap.dedent(
    """
    import asyncio, json, sys, time
    import httpx2, websockets

    dash, rest, n, hz, seconds = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4]), float(sys.argv[5])

    async def viewer(i, out):
        protocols = ["viser-v" + sys.argv[6]] if sys.argv[6] else None
        async with websockets.connect(dash.replace("http", "ws"), max_size=None, subprotocols=protocols) as ws:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                try:
                    m = await asyncio.wait_for(ws.recv(), timeout=max(0.05, end - time.monotonic()))
                except asyncio.TimeoutError:
                    break
                out[i] += len(m)

    async def poller(lat):
        async with httpx2.AsyncClient(base_url=rest, timeout=5.0) as c:
            period = 1.0 / hz
            nxt = time.monotonic()
            end = nxt + seconds
            while nxt < end:
                t0 = time.perf_counter()
                r = await c.get("/api/status")
                r.raise_for_status()
                lat.append((time.perf_counter() - t0) * 1000.0)
                nxt += period
                await asyncio.sleep(max(0.0, nxt - time.monotonic()))

    async def main():
        out = [0] * n
        lat = []
        await asyncio.gather(
            *(viewer(i, out) for i in range(n)), *([poller(lat)] if hz > 0 else [asyncio.sleep(seconds)])
        )
        lat.sort()
        p = lambda q: lat[min(len(lat) - 1, int(q * len(lat)))] if lat else None
        print(json.dumps({"bytes_per_client": out, "polls": len(lat), "rest_p50_ms": p(0.5), "rest_p99_ms": p(0.99)}))

    asyncio.run(main())
    """
)


def _viser_version() -> str:
    try:
        import viser

        return str(viser.__version__)
    except Exception:
        return ""


def run_bench(args: argparse.Namespace) -> int:
    settings, rt = _settings_and_runtime(args)
    host = "127.0.0.1"
    result: dict[str, Any] = {}

    async def main() -> None:
        ready: asyncio.Future = asyncio.get_running_loop().create_future()

        async def drive() -> None:
            links = await ready
            rt.set_mode("autonomous")
            rt.start()
            await asyncio.sleep(settings.gait.stand_s + 2.0)  # standing calibration, first cycles
            base = rt.snapshot().loops["gait"]
            proc = await asyncio.create_subprocess_exec(
                sys.executable,
                "-c",
                _CLIENTS,
                links["dashboard"],
                links["rest"],
                str(args.clients),
                str(args.poll_hz),
                str(args.seconds),
                _viser_version(),
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
            )
            samples = []
            t_end = time.monotonic() + args.seconds + 1.0
            while time.monotonic() < t_end:
                await asyncio.sleep(1.0)
                samples.append(rt.snapshot().loops["gait"])
            out, err = await proc.communicate()
            client: dict[str, Any] = (
                json.loads(out.decode().strip().splitlines()[-1])
                if proc.returncode == 0 and out.strip()
                else {"error": err.decode()[-500:]}
            )
            last = rt.snapshot().loops["gait"]
            n = last.ticks - base.ticks
            meter = getattr(rt, "_meters", {}).get("gait")  # per-tick lateness of exactly the measured ticks
            late = list(getattr(meter, "late", []))[-n:] if n > 0 else []
            if late:
                import numpy as np

                p99, p50, worst = (float(np.percentile(late, 99)), float(np.percentile(late, 50)), float(max(late)))
            else:  # the runtime's own rolling-window figures
                p99, p50, worst = last.lateness_p99_ms, float("nan"), last.lateness_max_ms
            result.update(
                {
                    "tick_lateness_p99_ms": round(p99, 3),
                    "tick_lateness_p50_ms": round(p50, 3),
                    "tick_lateness_max_ms": round(worst, 3),
                    "lateness_ticks_measured": len(late),
                    "gait_rate_hz": round(sorted(s.rate_hz for s in samples)[len(samples) // 2], 2),
                    "gait_target_hz": last.target_hz,
                    "overruns": last.overruns - base.overruns,
                    "ticks": last.ticks - base.ticks,
                    "seconds": args.seconds,
                    "dashboard_clients": args.clients,
                    "dashboard_bytes_per_client": client.get("bytes_per_client"),
                    "rest_poll_hz": args.poll_hz,
                    "rest_polls": client.get("polls"),
                    "rest_p50_ms": None if client.get("rest_p50_ms") is None else round(client["rest_p50_ms"], 2),
                    "rest_p99_ms": None if client.get("rest_p99_ms") is None else round(client["rest_p99_ms"], 2),
                    "rerun": not args.no_rerun,
                    "world": args.world or settings.service.world,
                    "running": rt.snapshot().running,
                    "gait_cycles": rt.snapshot().gait_cycle,
                    "clients_error": client.get("error"),
                    "note": (
                        "lateness of each gait tick's start against its deadline (live clock), "
                        "over the ticks while the clients ran"
                    ),
                }
            )

        d = asyncio.create_task(drive())
        await serve(
            rt,
            host=host,
            port=0,
            dashboard_port=0,
            rerun_port=None if args.no_rerun else 0,
            seconds=args.seconds + settings.gait.stand_s + 6.0,
            on_ready=lambda links: ready.set_result(links),
        )
        if not d.done():
            d.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await d

    asyncio.run(main())
    result = {k: v for k, v in result.items() if v is not None}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for k, v in result.items():
            print(f"{k:36s} {v}")
    return 0
