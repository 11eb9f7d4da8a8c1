"""`hexroad bench soak`: the live service for a stated time under load and faults.

Two phases of half the time each, both with N dashboard (viser websocket) viewers and GET /api/status
polled at ``--hz`` (server/service/bench_clients.py, in a child process) and REST commands at ``--hz``
(teleop, mode, start, stop):

1. the simulated robot, with camera faults (every kind in turn) and pushes;
2. the simulated robot behind the emulated AX-12A bus (``hexroad sim bus``'s emulator, the real
   driver on its pty), with bus faults: timeouts, checksum errors, a servo that stops answering,
   overload bits. After each the safe state the runtime reached (bus health, gait halted) is
   recorded; then the fault is removed, the latched faults cleared, and the gait started again.

Reported: crashes (the runtime or a server raising), commands sent / accepted / refused (4xx) / lost
(no answer or 5xx), RSS growth, gait tick lateness p99, how long each stop took to halt the gait
(against one gait tick) and the safe state after each bus fault.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import subprocess
import sys
import time
from dataclasses import dataclass, field
from typing import Any

import httpx2
import numpy as np

from server.config.settings import Settings
from server.robot.ax12 import protocol as ax
from server.robot.interfaces import CameraFault
from server.runtime.snapshot import Mode
from server.service.bench import _viser_version
from server.service.serve import serve

WARMUP_S = 3.0
#: How long a stop may take to show in the snapshot before it counts as not halted.
STOP_WAIT_S = 5.0
BUS_FAULTS = ("timeouts", "checksum_errors", "servo_stops_answering", "overload")


@dataclass
class Tally:
    """What one soak counted."""

    crashes: int = 0
    sent: int = 0
    accepted: int = 0
    refused: int = 0
    lost: int = 0
    stops_ms: list[float] = field(default_factory=list)
    stops_ticks: list[int] = field(default_factory=list)
    stops_halted: int = 0
    late_ms: list[float] = field(default_factory=list)
    rss_mb: list[float] = field(default_factory=list)
    bus_faults: list[dict[str, Any]] = field(default_factory=list)
    camera_faults: int = 0
    pushes: int = 0
    clients: list[dict[str, Any]] = field(default_factory=list)
    tick_ms: float = 0.0
    errors: list[str] = field(default_factory=list)
    phases: dict[str, dict[str, Any]] = field(default_factory=dict)

    def mark(self) -> tuple[int, int, int, int]:
        return len(self.late_ms), len(self.stops_ms), len(self.rss_mb), self.sent

    def summarise(self, name: str, since: tuple[int, int, int, int]) -> None:
        """The figures of one phase: the lists' entries since ``since`` (a ``mark()``)."""
        late = np.asarray(self.late_ms[since[0] :] or [0.0])
        stops = self.stops_ms[since[1] :]
        rss = self.rss_mb[since[2] :] or [0.0]
        self.phases[name] = {
            "tick_lateness_p50_ms": round(float(np.percentile(late, 50)), 3),
            "tick_lateness_p99_ms": round(float(np.percentile(late, 99)), 3),
            "stops": len(stops),
            "stops_halted": sum(bool(np.isfinite(x)) for x in stops),
            "rss_start_mb": round(rss[0], 1),
            "rss_end_mb": round(rss[-1], 1),
            "commands_sent": self.sent - since[3],
        }


async def _command(http: httpx2.AsyncClient, tally: Tally, method: str, url: str, body: dict | None = None) -> int:
    tally.sent += 1
    try:
        r = await http.request(method, url, json=body)
    except Exception as e:  # no answer: lost
        tally.lost += 1
        tally.errors.append(f"{method} {url}: {type(e).__name__}")
        return 0
    if r.status_code < 400:
        tally.accepted += 1
    elif r.status_code < 500:
        tally.refused += 1
    else:
        tally.lost += 1
        tally.errors.append(f"{method} {url}: {r.status_code} {r.text[:200]}")
    return r.status_code


async def _stop_and_time(http: httpx2.AsyncClient, rt: Any, tally: Tally) -> None:
    """POST /api/stop; the time (and the gait ticks after its answer) until the snapshot says the gait
    no longer runs. A stop is queued for the next gait tick: one tick after the answer at most."""
    t0 = time.perf_counter()
    await _command(http, tally, "POST", "/api/stop")
    ticks0 = rt.snapshot().loops["gait"].ticks
    end = t0 + STOP_WAIT_S
    while time.perf_counter() < end:
        snap = rt.snapshot()
        if not snap.running:
            tally.stops_ms.append((time.perf_counter() - t0) * 1000.0)
            tally.stops_ticks.append(snap.loops["gait"].ticks - ticks0)
            tally.stops_halted += 1
            return
        await asyncio.sleep(0.001)
    tally.stops_ms.append(float("inf"))


async def _bus_fault(kind: str, emu: Any, rt: Any, http: httpx2.AsyncClient, tally: Tally, sid: int) -> None:
    """Inject one bus fault, wait for the runtime's answer, record it, undo the fault, start again."""
    if kind == "timeouts":
        emu.silence(sid, 3)
    elif kind == "checksum_errors":
        emu.corrupt_next(sid, 3)
    elif kind == "servo_stops_answering":
        emu.vanish(sid)
    else:
        emu.set_error_bits(sid, ax.ERR_OVERLOAD)
    t0 = time.monotonic()
    snap = rt.snapshot()
    while time.monotonic() - t0 < 1.5:
        snap = rt.snapshot()
        if snap.bus_health != "ok" and not snap.running:
            break
        await asyncio.sleep(0.01)
    tally.bus_faults.append(
        {
            "fault": kind,
            "servo": sid,
            "bus_health": snap.bus_health,
            "gait_halted": not snap.running,
            "after_ms": round((time.monotonic() - t0) * 1000.0, 1),
        }
    )
    emu.reappear(sid)
    emu.set_error_bits(sid, 0)
    await asyncio.sleep(0.3)
    rt.backend.clear_faults()
    await asyncio.sleep(0.2)
    await _command(http, tally, "POST", "/api/start")


async def _drive(rt: Any, links: dict[str, str], seconds: float, hz: float, tally: Tally, emu: Any) -> None:
    """The commands at ``hz`` for ``seconds``, with the phase's faults at fixed intervals."""
    import psutil

    proc = psutil.Process()
    settings: Settings = rt.settings
    lim = settings.gait.params().limits()
    tally.tick_ms = 1000.0 / rt.snapshot().loops["gait"].target_hz
    async with httpx2.AsyncClient(base_url=links["rest"], timeout=5.0) as http:
        if emu is not None:  # servos a loaded machine's emulator answered late at the start: probe again
            rt.backend.clear_faults()
        await _command(http, tally, "PUT", "/api/mode", {"mode": Mode.TELEOP.value})
        t_start = time.monotonic()
        period = 1.0 / hz
        k = 0
        ticks0 = None
        next_sample = t_start + WARMUP_S  # lateness of the ticks after the warm-up (standing calibration)
        n_bus = 0
        while (now := time.monotonic()) < t_start + seconds:
            el = now - t_start
            k += 1
            if k % int(5 * hz) == 0:  # every 5 s: stop, then a few seconds autonomous
                await _stop_and_time(http, rt, tally)
                await _command(http, tally, "POST", "/api/start")
            elif k % int(5 * hz) == int(2.5 * hz):
                await _command(http, tally, "PUT", "/api/mode", {"mode": Mode.TELEOP.value})
            elif emu is None and k % int(4 * hz) == int(hz):
                kind = list(CameraFault)[tally.camera_faults % len(CameraFault)].value
                await _command(http, tally, "POST", "/api/sim/fault", {"kind": kind, "seconds": 1.5})
                tally.camera_faults += 1
            elif emu is None and k % int(3 * hz) == int(2 * hz):
                await _command(http, tally, "POST", "/api/sim/push", {"yaw_deg": 15.0 * (-1) ** tally.pushes})
                tally.pushes += 1
            elif emu is not None and el > (n_bus + 1) * seconds / (len(BUS_FAULTS) + 1) and n_bus < len(BUS_FAULTS):
                sid = list(settings.bus.servo_ids)[(3 + 5 * n_bus) % len(settings.bus.servo_ids)]
                await _bus_fault(BUS_FAULTS[n_bus], emu, rt, http, tally, sid)
                n_bus += 1
            else:
                v = 0.6 * lim[0] * np.sin(0.3 * el)
                await _command(http, tally, "POST", "/api/teleop", {"speed": float(v), "turn_rate": 0.2 * lim[1]})
            if now >= next_sample:
                next_sample += 1.0
                tally.rss_mb.append(proc.memory_info().rss / 2**20)
                g = rt.snapshot().loops["gait"]
                if ticks0 is not None:
                    n = g.ticks - ticks0
                    late = list(rt.meters["gait"].late)
                    tally.late_ms += late[-n:] if 0 < n <= len(late) else late
                ticks0 = g.ticks
            await asyncio.sleep(max(0.0, t_start + k * period - time.monotonic()))
        await _stop_and_time(http, rt, tally)


async def _phase(rt: Any, seconds: float, args: argparse.Namespace, tally: Tally, emu: Any = None) -> None:
    ready: asyncio.Future = asyncio.get_running_loop().create_future()

    async def drive() -> None:
        links = await ready
        clients = await asyncio.create_subprocess_exec(
            sys.executable,
            "-m",
            "server.service.bench_clients",
            links["dashboard"],
            links["rest"],
            str(args.clients),
            str(args.hz),
            str(seconds),
            _viser_version(),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        try:
            await _drive(rt, links, seconds, args.hz, tally, emu)
        finally:
            try:
                out, err = await asyncio.wait_for(clients.communicate(), 30.0)
            except TimeoutError:
                clients.kill()
                out, err = await clients.communicate()
                tally.errors.append("clients: still running 30 s after the phase; killed")
            finally:
                rt.close()  # the runtime ends, and with it serve()
        if clients.returncode == 0 and out.strip():
            tally.clients.append(json.loads(out.decode().strip().splitlines()[-1]))
        else:
            tally.errors.append(f"clients: {err.decode()[-300:]}")

    since = tally.mark()
    task = asyncio.create_task(drive())
    try:
        await serve(
            rt,
            host="127.0.0.1",
            port=0,
            dashboard_port=0,
            rerun_port=None,
            seconds=None,
            on_ready=ready.set_result,
            install_signals=False,
        )
    except Exception as e:  # the runtime or a server raised: a crash
        tally.crashes += 1
        tally.errors.append(f"crash: {type(e).__name__}: {e}")
    if not task.done():
        tally.errors.append("the service ended before the phase's commands did")
        task.cancel()
    with contextlib.suppress(asyncio.CancelledError):
        await task
    if task.done() and not task.cancelled() and task.exception():
        tally.crashes += 1
        tally.errors.append(f"driver: {task.exception()!r}")
    tally.summarise("sim" if emu is None else "emulated_bus", since)


def _phases(args: argparse.Namespace, tally: Tally) -> None:
    from server.robot.sim.realtime import RealtimeSim, sim_bus_emulator
    from server.robot.sim.simulator import SimRobot
    from server.robot.sim.world import load_world
    from server.runtime.supervisor import Runtime

    settings = Settings.load(getattr(args, "config", None))
    half = args.seconds / 2.0
    world = args.world or settings.service.world
    rt = Runtime.for_sim(world, settings, lockstep=False, seed=args.seed)
    try:
        asyncio.run(_phase(rt, half, args, tally))
    finally:
        rt.backend.close()

    robot = SimRobot(load_world(world), settings, seed=args.seed)
    sim = RealtimeSim(robot).start()
    emu = sim_bus_emulator(sim, baud=settings.bus.baud, servo_ids=settings.bus.servo_ids).start()
    try:
        rt = Runtime.for_serial(emu.device, settings, None)
        asyncio.run(_phase(rt, half, args, tally, emu))
    finally:
        emu.stop()
        sim.stop()


def _report(tally: Tally, args: argparse.Namespace) -> dict[str, Any]:
    late = np.asarray(tally.late_ms) if tally.late_ms else np.zeros(1)
    rss = tally.rss_mb or [0.0]
    stops = [s for s in tally.stops_ms if np.isfinite(s)]
    return {
        "seconds": args.seconds,
        "crashes": tally.crashes,
        "commands_sent": tally.sent,
        "commands_accepted": tally.accepted,
        "commands_refused": tally.refused,
        "commands_lost": tally.lost,
        "rss_start_mb": round(rss[0], 1),
        "rss_end_mb": round(rss[-1], 1),
        "rss_growth_mb": round(rss[-1] - rss[0], 1),
        "tick_lateness_p99_ms": round(float(np.percentile(late, 99)), 3),
        "tick_lateness_max_ms": round(float(late.max()), 3),
        "gait_tick_ms": round(tally.tick_ms, 3),
        "stops": len(tally.stops_ms),
        "stops_halted": tally.stops_halted,
        "stop_max_ms": round(max(stops), 2) if stops else None,
        "stop_p50_ms": round(float(np.median(stops)), 2) if stops else None,
        "stop_max_gait_ticks_after_answer": max(tally.stops_ticks) if tally.stops_ticks else None,
        "stops_within_one_tick": sum(n <= 1 for n in tally.stops_ticks),
        "camera_faults": tally.camera_faults,
        "pushes": tally.pushes,
        "bus_faults": tally.bus_faults,
        "phases": tally.phases,
        "dashboard_clients": args.clients,
        "dashboard_bytes_per_client": [c.get("bytes_per_client") for c in tally.clients],
        "rest_polls": sum(int(c.get("polls") or 0) for c in tally.clients),
        "rate_hz": args.hz,
        "errors": tally.errors[:20],
        "note": (
            "first half: simulated robot (camera faults, pushes); second half: the same behind the emulated "
            "AX-12A bus (bus faults). Stop time: from sending POST /api/stop to the snapshot's running=false; "
            "gait ticks: ticks from the stop's answer to that snapshot. Lateness: after each phase's first "
            f"{WARMUP_S:g} s."
        ),
    }


def run_soak(args: argparse.Namespace) -> int:
    """`hexroad bench soak`: prints the report (``--json``: JSON); exit status 1 on a crash or a lost command."""
    if not args.seconds > 0:
        raise ValueError(f"--seconds must be positive, got {args.seconds}")
    if not 1 <= args.hz <= 200:
        raise ValueError(f"--hz must be in 1..200, got {args.hz}")
    if args.clients < 0:
        raise ValueError(f"--clients must be 0 or more, got {args.clients}")
    tally = Tally()
    _phases(args, tally)
    result = _report(tally, args)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for k, v in result.items():
            if k == "bus_faults":
                for f in v:
                    what = f"bus fault {f['fault']}"
                    print(f"{what:36s} servo {f['servo']}: {f['bus_health']}, gait halted {f['gait_halted']}")
            else:
                print(f"{k:36s} {v}")
    return 1 if tally.crashes or tally.lost else 0
