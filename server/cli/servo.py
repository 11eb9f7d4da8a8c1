"""`hexroad servo ...` and `hexroad bench bus`: tools for the AX-12A bus of the real robot.

hexroad servo scan --port DEV [--baud B|all] [--json]   which IDs answer ({"ids": [...], ...})
hexroad servo read ID [--port DEV] [--json]             one servo's whole control table, decoded
hexroad servo set-id OLD NEW [--port DEV]               give a servo a new ID
hexroad servo calibrate [--port DEV] [--out FILE]       neutral tick and direction of the 18 joints
hexroad servo emulate [--baud B]                        an emulated bus on a pty; prints /dev/pts/N
hexroad bench bus [--port DEV] --json                   reads_per_s, front_leg_hz, ... (emulator if no port)
hexroad sim bus [--world NAME] [--baud B]               the simulated robot's servos on a pty (server/cli/sim_bus.py)
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import signal
import sys
import threading
import time
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from server.config.settings import BusSettings, Settings
from server.robot.ax12 import protocol as ax
from server.robot.interfaces import ServoBusError

#: Front legs, LF then RF, coxa/femur/tibia: the servos of the terrain features.
FRONT_LEG_IDS = (1, 3, 5, 2, 4, 6)
JOINT_NAMES = tuple(
    f"{leg}_{part}" for leg in ("LF", "LM", "LR", "RF", "RM", "RR") for part in ("coxa", "femur", "tibia")
)


def register(sub: argparse._SubParsersAction, bench: argparse._SubParsersAction) -> None:
    p = sub.add_parser("servo", help="AX-12A servo tools: scan, read, set-id, calibrate, emulate")
    sp = p.add_subparsers(dest="servo_cmd", required=True, metavar="VERB")

    def port_args(q: argparse.ArgumentParser) -> None:
        q.add_argument("--port", help="serial device of the bus (default: bus.port of the settings)")
        q.add_argument("--baud", type=int, help="baud rate [bit/s] (default: bus.baud, 1000000)")

    q = sp.add_parser("scan", help="ping every ID and list the servos that answer")
    port_args(q)
    q.set_defaults(func=run_scan)
    q.add_argument("--baud-all", action="store_true", help="try every AX-12A baud rate, not only --baud")
    q.add_argument("--ids", default="0-253", help="ID range to ping, e.g. 1-18 (default 0-253)")
    q.add_argument("--json", action="store_true", help="print JSON")

    q = sp.add_parser("read", help="read and decode one servo's control table")
    q.add_argument("id", type=int)
    port_args(q)
    q.add_argument("--json", action="store_true")
    q.set_defaults(func=run_read)

    q = sp.add_parser("set-id", help="change a servo's ID (connect it alone, or make sure NEW is free)")
    q.add_argument("old", type=int)
    q.add_argument("new", type=int)
    port_args(q)
    q.set_defaults(func=run_set_id)

    q = sp.add_parser("calibrate", help="record each joint's neutral tick and direction into a settings TOML")
    port_args(q)
    q.add_argument("--out", help="settings TOML to update (default: --config, else hexroad.toml)")
    q.set_defaults(func=run_calibrate)

    q = sp.add_parser("emulate", help="serve emulated AX-12A servos on a pty and print its /dev/pts/N")
    q.add_argument("--baud", type=int, default=1_000_000)
    q.add_argument("--ids", default="1-18", help="servo IDs to emulate (default 1-18)")
    q.add_argument("--seconds", type=float, default=None, help="stop after this long (default: until Ctrl-C)")
    q.set_defaults(func=run_emulate)

    q = bench.add_parser("bus", help="servo-bus feedback rate (reads_per_s, front_leg_hz)")
    port_args(q)
    q.add_argument("--seconds", type=float, default=2.0, help="duration of each measurement [s]")
    q.add_argument("--json", action="store_true", help="print JSON (the default output is JSON too)")
    q.set_defaults(func=run_bench)

    # `hexroad sim bus` (the emulator backed by the simulator) lives beside it; `sim` is registered first
    from server.cli import sim_bus as sim_bus_cmd

    sim_bus_cmd.register(sub, bench)


# -- helpers --------------------------------------------------------------------------------------
def _settings(args: argparse.Namespace) -> Settings:
    return Settings.load(getattr(args, "config", None) or os.environ.get("HEXROAD_CONFIG"))


def _bus_settings(args: argparse.Namespace) -> tuple[BusSettings, str]:
    s = _settings(args).bus
    port = getattr(args, "port", None) or s.port
    if not port:
        raise ValueError("no serial port: give --port DEV (e.g. /dev/ttyUSB0) or set bus.port")
    if getattr(args, "baud", None):
        s = s.model_copy(update={"baud": args.baud})
    return s, port


def parse_ids(text: str) -> list[int]:
    """``"1-18"``, ``"1,3,5"``, ``"0-253"`` -> a list of IDs."""
    out: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if "-" in part:
            a, b = part.split("-", 1)
            out.extend(range(int(a), int(b) + 1))
        elif part:
            out.append(int(part))
    if any(not 0 <= i <= ax.MAX_ID for i in out):
        raise ValueError(f"IDs must be within 0..{ax.MAX_ID}: {text}")
    return out


def _fail(e: Exception) -> int:
    print(f"hexroad: error: {e}", file=sys.stderr)
    return 2


def _open_port(settings: BusSettings, port: str, baud: int | None = None):
    from server.robot.ax12.bus import AX12Port, check_latency_timer

    lat = check_latency_timer(port, settings.latency_timer_ms)
    if not lat.ok:
        print(f"warning: {lat.message}", file=sys.stderr)
    extra = 0.0 if lat.ok else 2e-3 * (lat.value_ms or 0)
    return AX12Port(
        port, baud or settings.baud, timeout_s=settings.timeout_s, retries=settings.retries, extra_timeout_s=extra
    ), lat


# -- scan -----------------------------------------------------------------------------------------
def scan(port: str, settings: BusSettings, ids: list[int], bauds: list[int]) -> dict[str, Any]:
    """Ping ``ids`` at each of ``bauds``; the result is what `hexroad servo scan --json` prints."""
    found: dict[int, dict] = {}
    lat = None
    for baud in bauds:
        p, lat = _open_port(settings, port, baud)
        try:
            for sid, model in p.scan(ids, timeout_s=min(settings.timeout_s, 0.01)).items():
                found.setdefault(sid, {"model": model, "baud": baud})
        finally:
            p.close()
    expected = set(settings.servo_ids)
    ids_found = sorted(found)
    return {
        "port": port,
        "bauds": bauds,
        "ids": ids_found,
        "servos": {str(i): found[i] for i in ids_found},
        "missing": sorted(expected - set(ids_found)),
        "unexpected": sorted(set(ids_found) - expected),
        "latency_timer_ms": lat.value_ms if lat else None,
        "latency_timer_ok": lat.ok if lat else None,
    }


def run_scan(args: argparse.Namespace) -> int:
    try:
        s, port = _bus_settings(args)
        bauds = list(ax.STANDARD_BAUDS) if args.baud_all else [s.baud]
        res = scan(port, s, parse_ids(args.ids), bauds)
    except ServoBusError as e:
        return _fail(e)
    if args.json:
        print(json.dumps(res))
    else:
        print(f"{port}: {len(res['ids'])} servo(s) answer: {res['ids']}")
        for sid, info in res["servos"].items():
            model = "AX-12A" if info["model"] == ax.AX12A_MODEL else f"model {info['model']}"
            print(f"  id {sid:>3}  {model}  at {info['baud']} bit/s")
        if res["missing"]:
            print(f"missing (expected by bus.servo_ids): {res['missing']}")
        if res["unexpected"]:
            print(f"not in bus.servo_ids: {res['unexpected']}")
    return 0 if res["ids"] else 1


# -- read -----------------------------------------------------------------------------------------
def decode_table(t: bytes) -> dict[str, Any]:
    """A full AX-12A control table (50 bytes from address 0) as named values in units."""
    w = lambda a: ax.word(t, a)  # noqa: E731
    return {
        "model_number": w(0),
        "firmware_version": t[2],
        "id": t[3],
        "baud_bps": round(ax.baud_from_register(t[4])),
        "return_delay_us": 2 * t[5],
        "cw_angle_limit": w(6),
        "ccw_angle_limit": w(8),
        "temperature_limit_c": t[11],
        "voltage_limits_v": [t[12] / 10, t[13] / 10],
        "max_torque": w(14),
        "status_return_level": t[16],
        "alarm_led": list(ax.decode_errors(t[17])),
        "alarm_shutdown": list(ax.decode_errors(t[18])),
        "torque_enable": bool(t[24]),
        "led": bool(t[25]),
        "compliance_margin": [t[26], t[27]],
        "compliance_slope": [t[28], t[29]],
        "goal_position": w(30),
        "moving_speed": w(32),
        "torque_limit": w(34),
        "present_position": w(36),
        "present_speed": ax.decode_load(w(38)),
        "present_load": ax.decode_load(w(40)),
        "present_voltage_v": t[42] / 10,
        "present_temperature_c": t[43],
        "registered": bool(t[44]),
        "moving": bool(t[46]),
        "lock": bool(t[47]),
        "punch": w(48),
    }


def run_read(args: argparse.Namespace) -> int:
    try:
        s, port = _bus_settings(args)
        p, _ = _open_port(s, port, args.baud)
        try:
            st = p.read(args.id, 0, ax.CONTROL_TABLE_SIZE)
        finally:
            p.close()
    except ServoBusError as e:
        return _fail(e)
    if len(st.data) != ax.CONTROL_TABLE_SIZE:
        return _fail(ServoBusError(f"servo {args.id}: read refused: {', '.join(st.errors)}"))
    table = decode_table(st.data)
    table["errors"] = list(st.errors)
    if args.json:
        print(json.dumps(table))
    else:
        for k, v in table.items():
            print(f"{k:>22}: {v}")
    return 0


# -- set-id ---------------------------------------------------------------------------------------
def set_id(port, old: int, new: int) -> None:
    if not (0 <= new <= ax.MAX_ID):
        raise ValueError(f"new ID {new} outside 0..{ax.MAX_ID}")
    if port.ping(old) is None:
        raise ServoBusError(f"servo {old} does not answer", old, "no_answer")
    if old != new and port.ping(new) is not None:
        raise ServoBusError(f"ID {new} is taken by a servo on the bus: connect the servo alone, or pick a free ID", new)
    port.write(old, ax.ID, bytes([new]))
    if port.ping(new) is None:
        raise ServoBusError(f"servo {old} took the write but does not answer as {new}", new, "no_answer")


def run_set_id(args: argparse.Namespace) -> int:
    try:
        s, port = _bus_settings(args)
        p, _ = _open_port(s, port, args.baud)
        try:
            set_id(p, args.old, args.new)
        finally:
            p.close()
    except ServoBusError as e:
        return _fail(e)
    print(f"servo {args.old} is now servo {args.new}")
    return 0


# -- calibrate ------------------------------------------------------------------------------------
NEUTRAL_POSE = (
    "Neutral pose: torque is off. Put every leg straight out from its coxa, level:\n"
    "  coxa along its mount direction, femur horizontal, tibia in line with the femur.\n"
    "Press Enter when the robot holds that pose (or lies on its back with the legs placed so)."
)
POSITIVE_POSE = (
    "Direction: move EVERY joint about 20 degrees in its positive direction and hold it there:\n"
    "  coxa counter-clockwise seen from above, femur up, tibia down (bending under the femur).\n"
    "Press Enter when all 18 joints are moved."
)


def calibrate(
    port, servo_ids: tuple[int, ...], ask: Callable[[str], Any] = input, min_move_ticks: int = 20
) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """Neutral tick and direction sign of each joint (gait order), from two poses set by hand."""
    port.sync_write(ax.TORQUE_ENABLE, 1, dict.fromkeys(servo_ids, b"\x00"))

    def read_all() -> list[int]:
        out = []
        for sid in servo_ids:
            out.append(port.read_word(sid, ax.PRESENT_POSITION))
        return out

    ask(NEUTRAL_POSE)
    neutral = read_all()
    ask(POSITIVE_POSE)
    moved = read_all()
    direction = []
    still = []
    for j, (a, b) in enumerate(zip(neutral, moved)):
        if abs(b - a) < min_move_ticks:
            still.append(f"{JOINT_NAMES[j]} (id {servo_ids[j]}: {a} -> {b})")
        direction.append(1 if b >= a else -1)
    if still:
        raise ValueError(f"these joints moved less than {min_move_ticks} ticks, direction unknown: {', '.join(still)}")
    return tuple(neutral), tuple(direction)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dump_toml(data: dict[str, Any]) -> str:
    """A small TOML writer for settings files: scalars and lists at the top, then one table per section."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict) and v is not None]

    def table(prefix: str, d: dict) -> None:
        lines.append(f"\n[{prefix}]")
        lines.extend(f"{k} = {_toml_value(v)}" for k, v in d.items() if not isinstance(v, dict) and v is not None)
        for k, v in d.items():
            if isinstance(v, dict):
                table(f"{prefix}.{k}", v)

    for k, v in data.items():
        if isinstance(v, dict):
            table(k, v)
    return "\n".join(lines).lstrip("\n") + "\n"


def save_calibration(
    path: str | Path, neutral: tuple[int, ...], direction: tuple[int, ...], port: str | None = None
) -> None:
    """Write ``bus.neutral_ticks`` / ``bus.direction`` (and ``bus.port``) into a settings TOML, keeping its
    other keys."""
    path = Path(path)
    data = tomllib.loads(path.read_text()) if path.exists() else {}
    bus = data.setdefault("bus", {})
    bus["neutral_ticks"] = list(neutral)
    bus["direction"] = list(direction)
    if port:
        bus["port"] = port
    Settings.load(None, bus=bus)  # refuse to write values the settings would not accept
    path.write_text("# hexroad settings (bus calibration written by `hexroad servo calibrate`)\n" + dump_toml(data))


def run_calibrate(args: argparse.Namespace) -> int:
    from server.robot.ax12.bus import AX12Port  # noqa: F401

    out = args.out or getattr(args, "config", None) or "hexroad.toml"
    try:
        s, port = _bus_settings(args)
        p, _ = _open_port(s, port, args.baud)
        try:
            neutral, direction = calibrate(p, s.servo_ids)
        finally:
            p.close()
    except ServoBusError as e:
        return _fail(e)
    save_calibration(out, neutral, direction, port)
    for j, name in enumerate(JOINT_NAMES):
        print(f"{name:>9} id {s.servo_ids[j]:>2}: neutral {neutral[j]:>4}  direction {direction[j]:+d}")
    print(f"saved to {out} ([bus] neutral_ticks, direction); use it with --config {out}")
    return 0


# -- emulate --------------------------------------------------------------------------------------
def run_emulate(args: argparse.Namespace) -> int:
    from server.robot.ax12.emulator import BusEmulator

    emu = BusEmulator(ids=parse_ids(args.ids), baud=args.baud).start()
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    print(emu.device, flush=True)
    print(f"emulating AX-12A ids {args.ids} at {args.baud} bit/s; Ctrl-C stops", file=sys.stderr, flush=True)
    try:
        stop.wait(args.seconds)
    except KeyboardInterrupt:
        pass
    finally:
        emu.stop()
    return 0


# -- bench ----------------------------------------------------------------------------------------
def _rate(fn: Callable[[], Any], seconds: float) -> float:
    fn()
    n, t0 = 0, time.perf_counter()
    while (dt := time.perf_counter() - t0) < seconds:
        fn()
        n += 1
    return n / dt


def bench(port: str, settings: BusSettings, seconds: float = 2.0) -> dict[str, Any]:
    """Feedback rates of the bus through the real driver (AX12Bus)."""
    from server.robot.ax12.bus import AX12Bus

    bus = AX12Bus(port, settings)
    try:
        present = [i for i in settings.servo_ids if i not in bus.missing_at_start]
        front = [i for i in FRONT_LEG_IDS if i in present]
        if not front:
            raise ServoBusError(f"{port}: none of the front-leg servos {FRONT_LEG_IDS} answers")
        one = front[0]
        reads_per_s = _rate(lambda: bus.port.read(one, ax.PRESENT_POSITION, 6), seconds)
        front_leg_hz = _rate(lambda: bus.read_present(front), seconds)
        full_hz = _rate(lambda: bus.read_present(present), seconds)
        goals = dict.fromkeys(settings.servo_ids, 512)
        bus.set_torque(True)
        sync_write_per_s = _rate(lambda: bus.sync_write_goals(goals), min(seconds, 0.5))
        k = [0]

        def tick() -> None:
            k[0] += 1
            bus.sync_write_goals({sid: int(512 + 40 * math.sin(0.1 * k[0])) for sid in settings.servo_ids})
            bus.read_present(front)

        tick_hz = _rate(tick, seconds)
        bus.set_torque(False)
        h = bus.health()
        return {
            "port": port,
            "baud": settings.baud,
            "reads_per_s": round(reads_per_s, 1),
            "front_leg_hz": round(front_leg_hz, 1),
            "front_leg_ids": front,
            "all_servos_hz": round(full_hz, 1),
            "n_servos": len(present),
            "sync_write_per_s": round(sync_write_per_s, 1),
            "tick_hz": round(tick_hz, 1),
            "tick": "one SYNC_WRITE of 18 goals + READ of the 6 front-leg servos",
            "timeouts": bus.port.timeouts,
            "corrupt": bus.port.corrupt,
            "health": h.action,
            "latency_timer_ms": bus.latency.value_ms,
            "machine": f"{platform.machine()} {_cpu_name()}, {os.cpu_count()} CPU, Python {platform.python_version()}",
        }
    finally:
        bus.close()


def _cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "cpu"


def run_bench(args: argparse.Namespace) -> int:
    s = _settings(args).bus
    if args.baud:
        s = s.model_copy(update={"baud": args.baud})
    port = args.port or s.port
    emu = None
    try:
        if not port:
            from server.robot.ax12.emulator import BusEmulator

            emu = BusEmulator(baud=s.baud).start()
            port = emu.device
        res = bench(port, s, args.seconds)
    except ServoBusError as e:
        return _fail(e)
    finally:
        if emu is not None:
            emu.stop()
    if emu is not None:
        res["port"] = f"emulator ({port})"
    print(json.dumps(res))
    return 0
