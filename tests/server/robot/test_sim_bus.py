"""The simulator in real time (RealtimeSim, LockedSimBus) and `hexroad sim bus` under the real driver."""

import json
import os
import select
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from control.gait.kinematics import RAD_PER_TICK
from server.config.settings import BusSettings, Settings
from server.robot.ax12.bus import AX12Bus
from server.robot.servo_map import SERVO_IDS
from server.robot.sim.realtime import LockedSimBus, RealtimeSim, SimServoBackend, sim_bus_emulator
from server.robot.sim.simulator import SimRobot
from server.robot.sim.world import load_world

ROOT = Path(__file__).resolve().parents[3]
LF_FEMUR, LM_FEMUR = 3, 15


@pytest.fixture(scope="module")
def world():
    return load_world("park-straight")


@pytest.fixture
def robot(world):
    return SimRobot(world, Settings())


def standing_goals(robot: SimRobot) -> dict[int, int]:
    """Goal ticks of the stance the simulator placed the robot in, by servo ID."""
    ticks = np.rint(512 + robot.goal_rad / RAD_PER_TICK).astype(int)
    return {sid: int(ticks[j]) for j, sid in enumerate(SERVO_IDS)}


# -- RealtimeSim --------------------------------------------------------------------------------------
def test_realtime_sim_keeps_to_the_wall_clock(robot):
    rt = RealtimeSim(robot).start()
    try:
        time.sleep(1.5)
        st = rt.stats()
    finally:
        rt.stop()
    assert rt.error is None
    assert 0.85 < st.real_time_factor < 1.05, st
    assert st.slips <= 1 and st.lag_s < 0.3, st  # a loaded machine may starve the thread once
    t = robot.time
    time.sleep(0.1)
    assert robot.time == t  # stopped means stopped


def test_realtime_sim_runs_at_a_rate(robot):
    with RealtimeSim(robot, rate=3.0) as rt:
        time.sleep(1.0)
        st = rt.stats()
    assert 2.4 < st.real_time_factor < 3.1, st


def test_holding_the_lock_stops_the_physics(robot):
    with RealtimeSim(robot) as rt:
        time.sleep(0.1)
        with rt.lock:
            t0 = robot.time
            time.sleep(0.2)
            assert robot.time == t0
        time.sleep(0.1)
        assert rt.time > t0
        # a long hold is a backlog, not a jump: the pacing catches up or slips, the world never leaps
        st = rt.stats()
    assert st.max_lag_s < 0.3


def test_locked_bus_from_other_threads(robot):
    """The gait's thread writes goals and reads servos while the physics runs: no torn state, no errors."""
    goals = standing_goals(robot)
    with RealtimeSim(robot) as rt:
        bus = LockedSimBus(rt)
        assert bus.servo_ids == SERVO_IDS
        errors: list[BaseException] = []

        def gait() -> None:
            try:
                for k in range(100):
                    bus.sync_write_goals(
                        {sid: g + (20 if sid == LF_FEMUR and k >= 50 else 0) for sid, g in goals.items()}
                    )
                    r = bus.read_present(list(SERVO_IDS))
                    assert set(r) == set(SERVO_IDS)
                    time.sleep(0.01)
            except BaseException as e:
                errors.append(e)

        threads = [threading.Thread(target=gait) for _ in range(2)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(10)
        r = bus.read_present([LF_FEMUR])[LF_FEMUR]
    assert not errors, errors
    assert abs(r.position - (goals[LF_FEMUR] + 20)) <= 6  # the lifted femur got there
    assert r.t > 0.9  # sampled on the simulated clock


def test_sim_backend_maps_ids_to_joints(robot):
    rt = RealtimeSim(robot)  # not started: the backend works on a paused simulation too
    be = SimServoBackend(rt)
    be.set_goal(LF_FEMUR, 700, 0, 0.0)
    assert robot.goal_rad[SERVO_IDS.index(LF_FEMUR)] == pytest.approx((700 - 512) * RAD_PER_TICK)
    be.set_torque(LF_FEMUR, False, 0.0)
    assert not robot.torque_on[SERVO_IDS.index(LF_FEMUR)] and robot.torque_on.sum() == 17
    st = be.state(17, 0.0)  # LM tibia
    assert abs(st.position - standing_goals(robot)[17]) <= 3


# -- `hexroad sim bus` + the real driver ------------------------------------------------------------------
class SimBusProcess:
    """`hexroad sim bus` in a subprocess: ``device`` is its pty; ``stop()`` returns its JSON summary."""

    def __init__(self, *args: str, start_timeout: float = 90.0):
        env = dict(os.environ, MUJOCO_GL="egl", PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "server.cli.main", "sim", "bus", *args],
            cwd=ROOT,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.device = self._line(start_timeout)
        if not self.device.startswith("/dev/"):
            self.proc.kill()
            assert self.proc.stderr is not None
            raise AssertionError(f"sim bus did not print a device: {self.device!r} {self.proc.stderr.read()}")

    def _line(self, timeout: float) -> str:
        out = self.proc.stdout
        assert out is not None
        r, _, _ = select.select([out], [], [], timeout)
        if not r:
            self.proc.kill()
            raise AssertionError(f"sim bus printed nothing in {timeout} s")
        return out.readline().strip()

    def stop(self, sig: int = signal.SIGTERM) -> dict:
        self.proc.send_signal(sig)
        out, err = self.proc.communicate(timeout=20)
        assert self.proc.returncode == 0, err
        return json.loads(out.strip().splitlines()[-1])

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.communicate(timeout=10)


@pytest.fixture
def sim_bus():
    p = SimBusProcess("--world", "park-straight")
    yield p
    p.kill()


def _mean(bus: AX12Bus, sid: int, goal: int, n: int = 15) -> tuple[float, float]:
    """Mean position error (present - goal) and load of one servo over n reads."""
    err, load = [], []
    for _ in range(n):
        r = bus.read_present([sid])[sid]
        err.append(r.position - goal)
        load.append(r.load)
    return float(np.mean(err)), float(np.mean(load))


def test_driver_over_sim_bus_follows_the_physics(sim_bus):
    bus = AX12Bus(sim_bus.device, BusSettings(timeout_s=0.03))
    try:
        assert bus.health().ok and bus.missing_at_start == ()
        # the robot stands, holding its stance: hold where it is
        first = bus.read_present(list(SERVO_IDS))
        assert set(first) == set(SERVO_IDS)
        goals = {sid: r.position for sid, r in first.items()}
        bus.sync_write_goals(goals)
        time.sleep(0.3)

        # in stance the femur carries the robot: it gives way a few ticks and its load opposes the error
        e_stance, l_stance = _mean(bus, LF_FEMUR, goals[LF_FEMUR])
        assert abs(e_stance) >= 1.5 and abs(l_stance) >= 50, (e_stance, l_stance)
        assert e_stance * l_stance < 0

        # lift the left front leg: the femur moves there at the servo's speed, not at once
        lifted = dict(goals)
        lifted[LF_FEMUR] += 100
        t0 = time.monotonic()
        bus.sync_write_goals(lifted)
        trace = []
        while time.monotonic() - t0 < 0.3:
            r = bus.read_present([LF_FEMUR]).get(LF_FEMUR)
            if r is not None:
                trace.append((time.monotonic() - t0, r.position - lifted[LF_FEMUR]))
        # 100 ticks take >= 83 ms of simulated time at the AX-12A's 59 rpm; the wall time of that varies
        # (after a starved moment the simulation catches up faster than real time), so look for the
        # joint on its way rather than at a time
        assert trace and (trace[0][0] > 0.1 or any(-95 < e < -5 for _, e in trace)), trace
        time.sleep(0.6)  # let the lifted leg settle (a starved machine runs the physics in bursts)

        # in the air it holds only the leg: a small error of the other sign, a smaller load
        # (measured 0.3-0.52 of the stance load: the leg's own weight on a 0.2 m lever)
        e_air, l_air = _mean(bus, LF_FEMUR, lifted[LF_FEMUR])
        assert abs(e_air) <= 4 and abs(l_air) < 0.75 * abs(l_stance), (e_air, l_air, l_stance)
        assert np.sign(e_air) != np.sign(e_stance)
        # the middle leg's femur takes over part of the weight
        _e_mid, l_mid = _mean(bus, LM_FEMUR, goals[LM_FEMUR])
        assert abs(l_mid) > abs(l_stance), (l_mid, l_stance)
        assert bus.health().ok  # (timeouts retried on a loaded machine are fine)
    finally:
        bus.close()
    summary = sim_bus.stop(signal.SIGINT)
    assert summary["goal_writes"] >= 36 and summary["bad_packets"] == 0
    assert summary["realtime"]["real_time_factor"] > 0.8  # slips happen on a loaded machine
    assert 0.8 < summary["realtime"]["real_time_factor"] < 1.1


def test_sim_bus_stops_on_sigterm_and_reports(sim_bus):
    summary = sim_bus.stop(signal.SIGTERM)
    assert summary["device"] == sim_bus.device and summary["world"] == "park-straight"
    assert summary["distance_m"] < 0.01  # nobody drove it: it stood
    assert summary["packets"] == 0 and summary["realtime"]["sim_time_s"] > 0


def test_sim_bus_in_process_feedback_rate(robot):
    """The driver over the simulator-backed emulator, in one process: front-leg sweeps per second."""
    with RealtimeSim(robot) as rt:
        emu = sim_bus_emulator(rt).start()
        try:
            bus = AX12Bus(emu.device, BusSettings(timeout_s=0.03))
            front = [1, 3, 5, 2, 4, 6]
            n, t0 = 0, time.perf_counter()
            while time.perf_counter() - t0 < 1.0:
                assert len(bus.read_present(front)) == 6
                n += 1
            hz = n / (time.perf_counter() - t0)
            bus.close()
        finally:
            emu.stop()
    assert hz >= 50, hz  # ~350 Hz on an idle machine (docs/real-robot.md); three threads share one GIL here
