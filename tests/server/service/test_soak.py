"""`hexroad bench soak`, short: the live service with dashboard viewers, REST polling and commands,
camera faults, pushes and bus faults on the emulated AX-12A bus. Behaviour only (no timings): no
crash, no lost command, every stop halts the gait, and each bus fault that latches leaves the robot
in a safe state (standing or torque off, the gait halted)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]


def test_a_short_soak_has_no_crash_no_lost_command_and_safe_bus_faults():
    cmd = [sys.executable, "-m", "server.cli.main", "bench", "soak", "--world", "park-straight"]
    cmd += ["--seconds", "30", "--json"]
    env = dict(os.environ, MUJOCO_GL="egl")
    p = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=480)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    r = json.loads(p.stdout[p.stdout.index("{\n") :])  # viser prints its own lines to stdout before
    assert r["crashes"] == 0 and r["commands_lost"] == 0, r["errors"]
    assert r["commands_sent"] > 50 and r["commands_accepted"] > 0
    assert r["stops"] >= 2 and r["stops_halted"] == r["stops"]
    assert r["camera_faults"] >= 1 and r["pushes"] >= 1
    assert r["rest_polls"] > 0 and all(b and min(b) > 0 for b in r["dashboard_bytes_per_client"])
    faults = {f["fault"]: f for f in r["bus_faults"]}
    assert set(faults) == {"timeouts", "checksum_errors", "servo_stops_answering", "overload"}
    for name in ("servo_stops_answering", "overload"):  # latched: the robot must be made safe
        assert faults[name]["bus_health"] in ("stand", "torque_off") and faults[name]["gait_halted"], faults[name]
    for f in faults.values():  # a few retried packets may pass unnoticed; noticed ones halt the gait
        assert f["bus_health"] == "ok" or f["gait_halted"], f
