"""The wiring of `hexroad serve`: the runtime, the REST API, the dashboard and rerun in one process.

One process, one asyncio loop for uvicorn (every REST handler is non-blocking); the runtime's loops
run on an event loop and thread of their own, so a request or a viewer never delays a gait tick;
viser runs its own thread and loop, the dashboard and the rerun logger one thread each, and the rerun
web viewer's static files a child process (``rerun --serve-web``), all bound to ``host``. A signal
stops the servers, closes the runtime and finishes the recording.

With a ``token`` (server.service.auth: any host but loopback, or ``service.require_token``) the REST
app is gated by it, and viser binds 127.0.0.1 only: the dashboard is reached through the REST port's
``/dashboard/`` proxy (server.service.dashboard_proxy), behind the same gate. rerun (read-only
telemetry) stays bound to ``host`` without a token. ``on_ready`` gets the links with ``?token=`` on
the pages and the token itself under ``"token"``; ``/api/info`` and ``GET /`` show them without.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import os
import signal
import socket
import sys
from collections.abc import Callable
from typing import Any

from server.config.settings import Settings
from server.runtime.interface import RuntimeInterface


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


def _listen(host: str, port: int) -> socket.socket:
    """The REST socket, bound here: a bad port or address is one OSError naming it (uvicorn would log and exit)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    try:
        return socket.create_server((host, port), family=family)
    except (OSError, OverflowError) as e:
        raise OSError(f"REST: cannot listen on {host}:{port}: {e}") from None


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
    runtime: RuntimeInterface,
    *,
    host: str,
    port: int,
    dashboard_port: int | None,
    rerun_port: int | None,
    record: str | None = None,
    seconds: float | None = None,
    on_ready: Callable[[dict[str, str]], None] | None = None,
    install_signals: bool = True,
    token: str | None = None,
) -> dict[str, Any]:
    """Run runtime + REST + dashboard + rerun until a signal, ``seconds``, or the runtime ends;
    ``token``: the access token every request but ``GET /api/status`` needs (None: open)."""
    import uvicorn

    from server.service.api import create_app
    from server.service.auth import with_token
    from web.dashboard import Dashboard
    from web.telemetry import Telemetry

    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    if install_signals:
        for sig in (signal.SIGINT, signal.SIGTERM):
            with contextlib.suppress(NotImplementedError, RuntimeError):
                loop.add_signal_handler(sig, stop.set)

    links: dict[str, str] = {}
    upstream: dict[str, str] = {}
    app = create_app(runtime, links=links, token=token, upstream=upstream)
    # No permessage-deflate: the proxied dashboard's traffic is mostly JPEG and packed arrays, which
    # do not shrink, and deflating it would cost the REST loop's CPU (viser does not compress either).
    config = uvicorn.Config(
        app,
        host=host,
        port=port,
        log_level="warning",
        lifespan="on",
        ws="websockets-sansio",
        ws_per_message_deflate=False,
    )
    sock = _listen(host, port)
    server = _Server(config)
    # The runtime's loops get an event loop (and a thread) of their own: a REST request, a status
    # stream or a dashboard callback on this loop never delays a gait tick.
    rt_task = asyncio.create_task(asyncio.to_thread(_run_runtime, runtime), name="runtime")
    srv_task = asyncio.create_task(server.serve(sockets=[sock]), name="rest")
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
            proxied = token is not None  # viser on 127.0.0.1 only, reached through /dashboard/ behind the gate
            dash = Dashboard(
                runtime,
                host="127.0.0.1" if proxied else host,
                port=dashboard_port,
                teleop_url="/teleop" if proxied else f"{rest}/teleop",
            )
            got = await asyncio.to_thread(dash.start)
            viser_host = "127.0.0.1" if proxied else (f"[{host}]" if ":" in host else host)
            upstream["dashboard"] = f"{viser_host}:{got}"
            links["dashboard"] = f"{rest}/dashboard/" if proxied else dash.url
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
            shown = dict(links)
            if token is not None:
                pages = ("teleop", "docs", "dashboard")
                shown.update({k: with_token(v, token) for k, v in links.items() if k in pages})
                shown.update(home=with_token(f"{rest}/", token), token=token)
            on_ready(shown)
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


def _run_runtime(runtime: RuntimeInterface) -> None:
    """The runtime on a new event loop in the calling thread, until ``runtime.close()``."""
    asyncio.run(runtime.run())


def settings_and_runtime(args: argparse.Namespace) -> tuple[Settings, Any]:
    """The settings and the runtime the CLI's arguments ask for: the real robot on ``--serial`` (or
    ``bus.port``), else the simulator in ``--world``."""
    from server.runtime.supervisor import Runtime

    settings = Settings.load(getattr(args, "config", None) or os.environ.get("HEXROAD_CONFIG"))
    port = getattr(args, "serial", None) or settings.bus.port
    if port:  # the real robot (or `hexroad sim bus`): server/robot/hardware.py
        from server.robot.interfaces import ServoBusError
        from server.runtime.supervisor import Runtime

        try:
            return settings, Runtime.for_serial(port, settings, _camera_source(getattr(args, "camera", "auto")))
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
