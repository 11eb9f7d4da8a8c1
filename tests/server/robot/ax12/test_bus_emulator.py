"""The emulator as a servo bus, checked with an independent client: the ROBOTIS dynamixel_sdk."""

import os
import time

import dynamixel_sdk as dxl
import pytest

from server.robot.ax12 import protocol as ax
from server.robot.ax12.backend import FirstOrderBackend, ServoBackend
from server.robot.ax12.bus import AX12Port
from server.robot.ax12.emulated_servo import default_control_table
from server.robot.ax12.emulator import BusEmulator


@pytest.fixture
def sdk():
    with BusEmulator(ids=(1, 2, 3)) as e:
        port = dxl.PortHandler(e.device)
        assert port.openPort() and port.setBaudRate(1_000_000)
        yield e, port, dxl.PacketHandler(1.0)
        port.closePort()


def test_sdk_ping_read_write_sync_write(sdk):
    _e, port, ph = sdk
    model, res, err = ph.ping(port, 2)
    assert (model, res, err) == (12, dxl.COMM_SUCCESS, 0)
    _, res, _ = ph.ping(port, 9)
    assert res != dxl.COMM_SUCCESS
    assert ph.write2ByteTxRx(port, 1, ax.GOAL_POSITION, 700) == (dxl.COMM_SUCCESS, 0)
    gsw = dxl.GroupSyncWrite(port, ph, ax.GOAL_POSITION, 2)
    for sid in (2, 3):
        gsw.addParam(sid, [dxl.DXL_LOBYTE(300), dxl.DXL_HIBYTE(300)])
    assert gsw.txPacket() == dxl.COMM_SUCCESS
    time.sleep(0.5)
    data, res, err = ph.readTxRx(port, 1, ax.PRESENT_POSITION, 8)
    assert res == dxl.COMM_SUCCESS and ax.word(bytes(data)) == 700
    assert data[6] == 111 and data[7] == 35  # 11.1 V, 35 degC
    for sid in (2, 3):
        pos, res, _ = ph.read2ByteTxRx(port, sid, ax.PRESENT_POSITION)
        assert res == dxl.COMM_SUCCESS and pos == 300


def test_factory_control_table_matches_the_manual():
    t = default_control_table(7)
    assert ax.word(t, 0) == 12 and t[ax.ID] == 7 and t[ax.BAUD_RATE] == 1
    assert t[ax.RETURN_DELAY_TIME] == 250 and t[ax.STATUS_RETURN_LEVEL] == 2
    assert ax.word(t, ax.CCW_ANGLE_LIMIT) == 1023 and ax.word(t, ax.MAX_TORQUE) == 1023
    assert t[ax.TEMPERATURE_LIMIT] == 70 and (t[ax.MIN_VOLTAGE_LIMIT], t[ax.MAX_VOLTAGE_LIMIT]) == (60, 140)
    assert t[ax.ALARM_SHUTDOWN] == 0x24 and t[ax.TORQUE_ENABLE] == 0 and ax.word(t, ax.PUNCH) == 32


def test_status_return_level_0_answers_only_ping():
    with BusEmulator(ids=(1,)) as e:
        e.servo(1).table[ax.STATUS_RETURN_LEVEL] = 0
        port = AX12Port(e.device, timeout_s=0.005)
        assert port.ping(1) is not None
        with pytest.raises(Exception, match="no answer"):
            port.read(1, ax.PRESENT_POSITION, 2, retries=0)
        port.close()


def test_byte_timing_follows_the_baud_rate():
    # 57142 bps (register 34): a READ of 2 bytes is 8 + 8 bytes = 160 bits -> 2.8 ms on the wire
    with BusEmulator(ids=(1,), baud=57_600, check_line_baud=False, return_delay=0) as e:
        port = AX12Port(e.device, 57_600, timeout_s=0.02)
        port.read(1, ax.PRESENT_POSITION, 2)
        t = time.monotonic()
        for _ in range(10):
            port.read(1, ax.PRESENT_POSITION, 2)
        per_read = (time.monotonic() - t) / 10
        assert per_read >= 16 * 10 / 57_142 * 0.95
        port.close()
    # the return delay adds 2 us per unit: 250 -> 0.5 ms
    with BusEmulator(ids=(1,), return_delay=250) as e:
        port = AX12Port(e.device, timeout_s=0.02)
        port.read(1, ax.PRESENT_POSITION, 2)
        t = time.monotonic()
        for _ in range(10):
            port.read(1, ax.PRESENT_POSITION, 2)
        assert (time.monotonic() - t) / 10 >= 0.0005
        port.close()


def test_write_of_id_and_reset():
    with BusEmulator(ids=(5,)) as e:
        port = AX12Port(e.device, timeout_s=0.005)
        port.write(5, ax.ID, bytes([20]))
        assert port.ping(5) is None and port.ping(20) is not None
        assert e.servo(20).key == 5  # the backend still knows it as the servo created as 5
        port.write(20, ax.RETURN_DELAY_TIME, bytes([0]))
        port.send(ax.reset(20))  # its answer, if any, comes from the reset ID
        time.sleep(0.01)
        assert port.ping(1) is not None  # factory reset: ID 1
        assert e.read_table(1, ax.RETURN_DELAY_TIME) == 250
        port.close()


def test_eeprom_lock_refuses_eeprom_writes():
    with BusEmulator(ids=(1,)) as e:
        port = AX12Port(e.device, timeout_s=0.1)  # a late error reply must not pass for a lost one
        port.write(1, ax.LOCK, bytes([1]))
        with pytest.raises(Exception, match="instruction"):
            port.write(1, ax.RETURN_DELAY_TIME, bytes([0]))
        assert e.read_table(1, ax.RETURN_DELAY_TIME) == 250
        port.close()


def test_overheating_trips_alarm_shutdown():
    with BusEmulator(ids=(1,)) as e:
        port = AX12Port(e.device, timeout_s=0.005)
        port.write(1, ax.TORQUE_ENABLE, bytes([1]))
        assert isinstance(e.backend, FirstOrderBackend)
        e.backend.temperature_c[1] = 75  # limit 70
        st = port.read(1, ax.PRESENT_POSITION, 2)
        assert "overheating" in st.errors
        assert e.read_table(1, ax.TORQUE_ENABLE) == 0
        port.close()


def test_first_order_backend_follows_goal_at_bounded_speed():
    b = FirstOrderBackend(keys=(1,), tau_s=0.03)
    assert isinstance(b, ServoBackend)
    b.set_torque(1, True, 0.0)
    b.set_goal(1, 1000, 0, 0.0)
    p_100ms = b.state(1, 0.1).position
    # 59 rpm = 1208 ticks/s caps the first 100 ms at ~121 ticks of travel
    assert 512 < p_100ms <= 512 + 125
    assert b.state(1, 2.0).position == 1000
    b.set_torque(1, False, 2.0)
    b.move_by_hand(1, 300)
    assert b.state(1, 3.0).position == 300  # free joint stays where it was put


def test_device_is_a_real_tty():
    with BusEmulator(ids=(1,)) as e:
        assert e.device.startswith("/dev/pts/")
        fd = os.open(e.device, os.O_RDWR | os.O_NOCTTY)
        assert os.isatty(fd)
        os.close(fd)
