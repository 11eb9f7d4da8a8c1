"""`hexroad bench serve`: the live service's gait tick lateness with dashboard clients and REST polling.

The clients run in a child process (websocket viewers of the dashboard, a REST poller), so that
their work competes with the service for the machine as a browser's would.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import subprocess
import sys
import time
from typing import Any

from server.runtime.rows import CycleRow
from server.runtime.snapshot import Mode
from server.service.auth import access_token
from server.service.serve import serve, settings_and_runtime


def _viser_version() -> str:
    try:
        import viser

        return str(viser.__version__)
    except Exception:
        return ""


def child_result(returncode: int | None, out: bytes, err: bytes) -> dict[str, Any]:
    """The last JSON line a bench child printed, or {"error": the end of its stderr}."""
    if returncode == 0 and out.strip():
        return dict(json.loads(out.decode().strip().splitlines()[-1]))
    return {"error": err.decode()[-500:]}


def classification_figures(rows: list[CycleRow]) -> dict[str, Any]:
    """How the live classifier did on the cycles walked on the road: of the classified cycles whose
    ground truth (Eq. 4.1) is On, the fraction predicted On (lockstep: ~1 on a straight road)."""
    on = [r for r in rows if r.classified and r.true_class == "On"]
    return {
        "cycles": len(rows),
        "cycles_classified_on_road": len(on),
        "predicted_on_fraction": round(sum(r.predicted == "On" for r in on) / len(on), 3) if on else None,
    }


def run_bench(args: argparse.Namespace) -> int:
    settings, rt = settings_and_runtime(args)
    host = "127.0.0.1"
    token = access_token(host, settings.service, getattr(args, "token", None))  # with service.require_token
    result: dict[str, Any] = {}

    async def main() -> None:
        ready: asyncio.Future = asyncio.get_running_loop().create_future()

        async def drive() -> None:
            try:
                await measure(await ready)
            finally:
                rt.close()  # the service ends when the measurement does, however long the clients took

        async def measure(links: dict[str, str]) -> None:
            rt.set_mode(Mode.AUTONOMOUS)
            rt.start()
            await asyncio.sleep(settings.gait.stand_s + 2.0)  # standing calibration, first cycles
            base = rt.snapshot().loops["gait"]
            first_row = len(rt.rows)
            proc = await asyncio.create_subprocess_exec(
                sys.executable,
                "-m",
                "server.service.bench_clients",
                links["dashboard"],
                links["rest"],
                str(args.clients),
                str(args.poll_hz),
                str(args.seconds),
                _viser_version(),
                token or "",
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
            )
            browsers = None
            if args.browser:  # dashboard twice, teleop page, rerun viewer, in headless Chromium
                urls = [
                    links["dashboard"],
                    links["dashboard"],
                    links["teleop"],
                    *([links["rerun"]] if "rerun" in links else []),
                ]
                browsers = await asyncio.create_subprocess_exec(
                    sys.executable,
                    "-m",
                    "server.service.bench_browsers",
                    str(args.seconds),
                    args.screenshot,
                    *urls,
                    stdout=subprocess.PIPE,
                    stderr=subprocess.PIPE,
                )
            samples = []
            cpu0 = time.process_time()  # every thread of the service: runtime, REST, proxy, viser, dashboard
            wall0, robot0 = time.monotonic(), rt.snapshot().t
            t_end = wall0 + args.seconds + 1.0
            while time.monotonic() < t_end:
                await asyncio.sleep(1.0)
                samples.append(rt.snapshot().loops["gait"])
            wall = time.monotonic() - wall0
            robot = rt.snapshot().t - robot0
            out, err = await proc.communicate()
            cpu_s = time.process_time() - cpu0
            if browsers is not None:
                b_out, b_err = await browsers.communicate()
                result["browsers"] = child_result(browsers.returncode, b_out, b_err)
            client = child_result(proc.returncode, out, err)
            last = rt.snapshot().loops["gait"]
            n = last.ticks - base.ticks
            meter = rt.meters["gait"]  # per-tick lateness of exactly the measured ticks
            late = list(getattr(meter, "late", []))[-n:] if n > 0 else []
            if late:
                import numpy as np

                p99, p50, worst = (float(np.percentile(late, 99)), float(np.percentile(late, 50)), float(max(late)))
            else:  # the runtime's own rolling-window figures
                p99, p50, worst = last.lateness_p99_ms, float("nan"), last.lateness_max_ms
            result.update(classification_figures(rt.rows[first_row:]))
            result.update(
                {
                    "tick_lateness_p99_ms": round(p99, 3),
                    "tick_lateness_p50_ms": round(p50, 3),
                    "tick_lateness_max_ms": round(worst, 3),
                    "lateness_ticks_measured": len(late),
                    "gait_rate_hz": round(sorted(s.rate_hz for s in samples)[len(samples) // 2], 2),
                    "gait_ticks_per_wall_s": round((samples[-1].ticks - base.ticks) / wall, 2),
                    "real_time_factor": round(robot / wall, 3),
                    "gait_target_hz": last.target_hz,
                    "overruns": last.overruns - base.overruns,
                    "ticks": last.ticks - base.ticks,
                    "seconds": args.seconds,
                    "dashboard_clients": args.clients,
                    "dashboard_proxied": token is not None,  # through the REST port's /dashboard/ (a token)
                    "service_cpu_s": round(cpu_s, 2),  # CPU time of the service process while the clients ran
                    "dashboard_bytes_per_client": client.get("bytes_per_client"),
                    "rest_poll_hz": args.poll_hz,
                    "rest_polls": client.get("polls"),
                    "rest_p50_ms": None
                    if client.get("rest_p50_ms") is None
                    else round(float(client["rest_p50_ms"]), 2),
                    "rest_p99_ms": None
                    if client.get("rest_p99_ms") is None
                    else round(float(client["rest_p99_ms"]), 2),
                    "rerun": not args.no_rerun,
                    "world": args.world or settings.service.world,
                    "running": rt.snapshot().running,
                    "gait_cycles": rt.snapshot().gait_cycle,
                    "clients_error": client.get("error"),
                    "note": (
                        "lateness of each gait tick's start against its deadline (live clock), over the ticks "
                        "while the clients ran"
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
            seconds=None,
            on_ready=lambda links: ready.set_result(links),
            token=token,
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
