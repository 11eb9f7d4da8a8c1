"""HardwareBackend end to end over the bus emulator (first-order servos, and the simulated robot)."""

import time

import cv2
import numpy as np
import pytest

from server.config.settings import BusSettings, Settings
from server.robot.ax12.bus import BusHealth
from server.robot.ax12.emulator import BusEmulator
from server.robot.hardware import HardwareBackend
from server.robot.interfaces import Camera, ServoBus, ServoBusError
from server.robot.servo_map import SERVO_IDS
from server.robot.sim.realtime import RealtimeSim, sim_bus_emulator
from server.robot.sim.simulator import SimRobot
from server.robot.sim.world import load_world

LF_FEMUR, RF_FEMUR, LM_TIBIA = 3, 4, 17


def settings(**bus) -> Settings:
    return Settings().model_copy(update={"bus": BusSettings(timeout_s=0.02, **bus)})


@pytest.fixture(params=["first-order", "sim"])
def emu(request):
    if request.param == "first-order":
        with BusEmulator() as e:
            yield e
        return
    robot = SimRobot(load_world("park-straight"), Settings())
    with RealtimeSim(robot) as rt:
        e = sim_bus_emulator(rt).start()
        try:
            yield e
        finally:
            e.stop()


def read_until(backend: HardwareBackend, cond, ids=SERVO_IDS, timeout=5.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        backend.bus.read_present(list(ids))
        if cond():
            return True
        time.sleep(0.01)
    return False


def test_open_read_health_ok(emu):
    with HardwareBackend.open(settings(), emu.device) as hw:
        assert hw.kind == "serial" and hw.sim_controls is None and hw.camera is None
        assert isinstance(hw.bus, ServoBus)
        r = hw.bus.read_present(list(SERVO_IDS))
        assert set(r) == set(SERVO_IDS)
        assert all(0 <= x.position <= 1023 for x in r.values())
        hw.bus.sync_write_goals({sid: r[sid].position for sid in SERVO_IDS})
        assert hw.health() == "ok" and hw.faults() == ()


def test_a_vanished_servo_makes_it_stand_then_a_second_leg_torques_off(emu):
    seen: list[BusHealth] = []
    with HardwareBackend.open(settings(), emu.device, on_fault=seen.append) as hw:
        assert hw.health() == "ok"
        emu.vanish(LF_FEMUR)
        assert read_until(hw, lambda: hw.health() != "ok")
        assert hw.health() == "stand"
        (fault,) = hw.faults()
        assert "servo 3 (LF femur)" in fault and "no answer" in fault
        assert seen and seen[-1].action == "stand"
        # the other servos still answer
        r = hw.bus.read_present([LM_TIBIA, RF_FEMUR])
        assert set(r) == {LM_TIBIA, RF_FEMUR}

        emu.vanish(RF_FEMUR)  # a second leg: the robot cannot stand on what is left
        assert read_until(hw, lambda: hw.health() == "torque_off")
        assert any("servo 4 (RF femur)" in f for f in hw.faults())

        # a servo that comes back stays latched until the operator clears the faults
        emu.reappear(LF_FEMUR)
        emu.reappear(RF_FEMUR)
        time.sleep(hw.bus.settings.probe_interval_s + 0.05)
        read_until(hw, lambda: all("recovered" in f for f in hw.faults()), timeout=3.0)
        assert hw.health() == "torque_off"
        assert all("recovered" in f for f in hw.faults()), hw.faults()
        hw.clear_faults()
        hw.bus.read_present(list(SERVO_IDS))
        assert hw.health() == "ok" and hw.faults() == ()


def test_a_servo_missing_at_start_is_a_fault_at_open():
    with BusEmulator() as e:
        e.vanish(LM_TIBIA)
        with HardwareBackend.open(settings(), e.device) as hw:
            assert hw.health() == "stand"
            assert "servo 17 (LM tibia)" in hw.faults()[0]


def test_error_byte_overload_is_a_fault_naming_the_servo():
    from server.robot.ax12 import protocol as ax

    with BusEmulator() as e, HardwareBackend.open(settings(), e.device) as hw:
        e.set_error_bits(RF_FEMUR, ax.ERR_OVERLOAD)
        assert read_until(hw, lambda: hw.health() != "ok")
        assert hw.health() == "stand"
        assert any("servo 4 (RF femur)" in f and "overload" in f for f in hw.faults())


def test_with_a_camera(tmp_path):
    p = tmp_path / "road.avi"
    w = cv2.VideoWriter(str(p), cv2.VideoWriter.fourcc(*"MJPG"), 20.0, (64, 48))
    assert w.isOpened()
    for _ in range(10):
        w.write(np.full((48, 64, 3), (0, 255, 0), np.uint8))
    w.release()
    with BusEmulator() as e:
        hw = HardwareBackend.open(settings(), e.device, camera=str(p))
        try:
            assert isinstance(hw.camera, Camera)
            t0 = time.monotonic()
            while hw.camera.latest() is None and time.monotonic() - t0 < 5:
                time.sleep(0.02)
            f = hw.camera.latest()
            assert f is not None and f.rgb.shape == (240, 320, 3)  # the configured size
        finally:
            hw.close()
        hw.close()  # twice is harmless


def test_open_without_a_port_or_with_a_bad_one():
    with pytest.raises(ValueError, match="no serial device"):
        HardwareBackend.open(settings(), None)
    with pytest.raises(ServoBusError, match="cannot open"):
        HardwareBackend.open(settings(), "/dev/nonexistent-hexroad-bus")


def test_torque_off_stays_off_while_goals_keep_coming():
    """AX-12A: a goal write turns torque on. After torque off for all, the backend drops goal writes."""
    from server.robot.ax12 import protocol as ax

    with BusEmulator() as e, HardwareBackend.open(settings(), e.device) as hw:
        goals = dict.fromkeys(SERVO_IDS, 512)
        hw.bus.sync_write_goals(goals)
        hw.bus.read_present([1])  # a READ after the broadcast: the emulator has handled it
        assert e.read_table(LM_TIBIA, ax.TORQUE_ENABLE) == 1
        hw.bus.set_torque(False)
        for _ in range(5):
            hw.bus.sync_write_goals(dict.fromkeys(SERVO_IDS, 600))
        hw.bus.read_present([1])
        assert all(e.read_table(sid, ax.TORQUE_ENABLE) == 0 for sid in SERVO_IDS)
        assert e.read_table(LM_TIBIA, ax.GOAL_POSITION, 2) == 512
        assert hw.bus.dropped_goal_writes == 5
        hw.bus.set_torque(True)  # the operator turns it on again: goals flow
        hw.bus.sync_write_goals(dict.fromkeys(SERVO_IDS, 600))
        hw.bus.read_present([1])
        assert e.read_table(LM_TIBIA, ax.GOAL_POSITION, 2) == 600


def test_a_servo_the_gait_never_reads_is_still_watched():
    front_and_femurs = [1, 3, 5, 2, 4, 6, 15, 9, 16, 10]  # what the gait reads each tick
    with BusEmulator() as e, HardwareBackend.open(settings(), e.device) as hw:
        e.vanish(LM_TIBIA)
        for _ in range(3 * 8):  # 8 servos are not in the gait's reads: each is read every 8th tick
            r = hw.bus.read_present(front_and_femurs)
            assert set(r) == set(front_and_femurs)  # only what was asked for comes back
        assert hw.health() == "stand"
        assert "servo 17 (LM tibia)" in hw.faults()[0]
