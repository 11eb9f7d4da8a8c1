"""The runtime on the serial backend, walking the simulated robot through the real AX-12A driver.

`hexroad sim bus` (a subprocess) serves the simulated robot's servos on a pty; the runtime opens it
with HardwareBackend in live mode, exactly as it opens /dev/ttyUSB0 on the real robot.
In-process variants inject faults into the simulator-backed emulator mid-walk.
"""

import asyncio
import signal
import time

import numpy as np
import pytest
from test_sim_bus import SimBusProcess

from server.config.settings import BusSettings, Settings
from server.robot.sim.realtime import RealtimeSim, sim_bus_emulator
from server.robot.sim.simulator import SimRobot
from server.robot.sim.world import load_world
from server.runtime.supervisor import Runtime

RF_FEMUR, LR_FEMUR = 4, 9


def settings() -> Settings:
    return Settings().model_copy(update={"bus": BusSettings(timeout_s=0.03)})


def run_for(rt, seconds: float, during=None) -> None:
    async def main() -> None:
        task = asyncio.create_task(rt.run(seconds))
        if during is not None:
            await during()
        await task

    asyncio.run(main())


def test_serial_runtime_walks_the_simulated_robot():
    proc = SimBusProcess("--world", "park-straight")
    try:
        rt = Runtime.for_serial(proc.device, settings())
        try:
            assert rt.backend.kind == "serial" and rt.backend.health() == "ok"
            rt.start()
            run_for(rt, 9.0)  # ~1.5 s standing (e_threshold), then walking
            snap = rt.snapshot()
        finally:
            rt.backend.close()
        summary = proc.stop(signal.SIGINT)
    finally:
        proc.kill()
    assert snap.backend == "serial" and snap.bus_health == "ok" and snap.faults == ()
    assert snap.gait_cycle >= 2, snap.events
    assert snap.loops["gait"].ticks > 0
    assert summary["goal_writes"] > 100 * 18  # every tick writes the 18 goals (rates: `hexroad bench bus`)
    assert summary["distance_m"] > 0.03, summary  # it walked (0.03 m/s for ~7 s, less the stand-up)


@pytest.fixture
def sim_serial():
    """The simulated robot on an in-process sim bus; yields (robot, realtime sim, emulator, runtime)."""
    robot = SimRobot(load_world("park-straight"), Settings())
    with RealtimeSim(robot) as realtime:
        emu = sim_bus_emulator(realtime).start()
        rt = Runtime.for_serial(emu.device, settings())
        try:
            yield robot, realtime, emu, rt
        finally:
            rt.backend.close()
            emu.stop()


def _pose(realtime: RealtimeSim, robot: SimRobot) -> tuple[float, float, float]:
    with realtime.lock:
        x, y, _ = robot.pose()
        return x, y, float(robot.data.qpos[2])


def test_servo_vanishing_mid_walk_stands_safely(sim_serial):
    robot, realtime, emu, rt = sim_serial
    trace = {}

    async def during() -> None:
        trace["start"] = _pose(realtime, robot)
        await asyncio.sleep(5.0)
        trace["before"] = _pose(realtime, robot)
        emu.vanish(RF_FEMUR)
        await asyncio.sleep(1.0)
        trace["halted"] = _pose(realtime, robot)
        await asyncio.sleep(1.5)
        trace["after"] = _pose(realtime, robot)

    rt.start()
    run_for(rt, 8.0, during)
    snap = rt.snapshot()
    assert np.hypot(*np.subtract(trace["before"][:2], trace["start"][:2])) > 0.03, trace  # it was walking
    assert snap.bus_health == "stand"
    assert any("servo 4 (RF femur)" in f for f in snap.faults), snap.faults
    assert any("bus health stand: halted" in e for e in snap.events), snap.events
    assert not snap.running
    # it walked before, then stands still: it does not fall or drift
    x0, y0, z0 = trace["halted"]
    x1, y1, z1 = trace["after"]
    assert np.hypot(x1 - x0, y1 - y0) < 0.01, trace
    assert z1 > 0.5 * z0 and z1 > 0.04, trace  # the body is still up
    with realtime.lock:
        assert robot.torque_on.all()  # stand keeps torque


def test_faults_on_two_legs_torque_off_and_it_stays_off(sim_serial):
    robot, realtime, emu, rt = sim_serial

    async def during() -> None:
        await asyncio.sleep(4.0)
        emu.vanish(RF_FEMUR)
        emu.vanish(LR_FEMUR)  # two legs at once: torque off

    rt.start()
    run_for(rt, 6.5, during)
    snap = rt.snapshot()
    assert snap.bus_health == "torque_off", snap.events
    assert any("servo 9 (LR femur)" in f for f in snap.faults)
    with realtime.lock:
        on = robot.torque_on.copy()
    # every servo that still hears the bus got torque off and kept it, while the gait ticked on
    heard = [j for j, sid in enumerate(rt.backend.bus.servo_ids) if sid not in (RF_FEMUR, LR_FEMUR)]
    assert not on[heard].any(), on
    assert rt.backend.bus.dropped_goal_writes > 10


def test_hexroad_serve_serial_walks_the_simulated_robot():
    """`hexroad serve --serial DEV` against `hexroad sim bus`, started over REST: the robot walks."""
    import json
    import os
    import queue
    import subprocess
    import sys
    import threading
    import urllib.request

    from test_sim_bus import ROOT

    bus = SimBusProcess("--world", "park-straight")
    serve = None
    try:
        env = dict(os.environ, MUJOCO_GL="egl", PYTHONUNBUFFERED="1", HEXROAD_BUS__TIMEOUT_S="0.03")
        serve = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "server.cli.main",
                "serve",
                "--serial",
                bus.device,
                "--port",
                "0",
                "--no-dashboard",
                "--no-rerun",
                "--seconds",
                "120",
            ],
            cwd=ROOT,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        # a reader thread, not select(): select on a text pipe misses lines already in its buffer
        lines: queue.Queue = queue.Queue()
        out = serve.stdout
        assert out is not None

        def pump() -> None:
            for x in out:
                lines.put(x)

        threading.Thread(target=pump, daemon=True).start()
        rest = None
        t0 = time.monotonic()
        while rest is None and time.monotonic() - t0 < 90:
            try:
                line = lines.get(timeout=1.0)
            except queue.Empty:
                if serve.poll() is not None:
                    break
                continue
            if line.strip().startswith("REST"):
                rest = line.split()[1]
        assert serve.stderr is not None
        assert rest, serve.stderr.read() if serve.poll() is not None else "no REST line"
        info = json.load(urllib.request.urlopen(f"{rest.rstrip('/')}/api/info", timeout=5))
        assert info["backend"] == "serial"
        urllib.request.urlopen(
            urllib.request.Request(f"{rest.rstrip('/')}/api/start", method="POST", data=b""), timeout=5
        )
        time.sleep(9.0)
        status = json.load(urllib.request.urlopen(f"{rest.rstrip('/')}/api/status", timeout=5))
        serve.send_signal(signal.SIGTERM)
        _out, err = serve.communicate(timeout=30)
        assert serve.returncode == 0, err
        summary = bus.stop(signal.SIGTERM)
    finally:
        if serve is not None and serve.poll() is None:
            serve.kill()
            serve.communicate(timeout=10)
        bus.kill()
    brief = {k: status.get(k) for k in ("bus_health", "faults", "gait_cycle", "running", "loops", "events")}
    assert status["bus_health"] == "ok" and status["gait_cycle"] >= 1, brief
    assert summary["distance_m"] > 0.05, (summary, brief)
