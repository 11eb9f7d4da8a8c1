"""The AX-12A driver end to end over the emulator, through a real pty."""

import math
import time

import pytest

from server.config.settings import BusSettings
from server.robot.ax12 import protocol as ax
from server.robot.ax12.backend import FirstOrderBackend
from server.robot.ax12.bus import AX12Bus, AX12Port, BadPacket, BusHealth, NoAnswer, check_latency_timer
from server.robot.ax12.emulator import BusEmulator
from server.robot.interfaces import ServoBusError

FRONT = [1, 3, 5, 2, 4, 6]


@pytest.fixture
def emu():
    with BusEmulator() as e:
        yield e


@pytest.fixture
def bus(emu):
    b = AX12Bus(emu.device, BusSettings(timeout_s=0.01))
    yield b
    b.close()


def test_scan_finds_exactly_the_servos_on_the_bus():
    with BusEmulator(ids=(1, 2, 7, 18)) as e:
        port = AX12Port(e.device, 1_000_000, timeout_s=0.02)
        assert port.scan(range(25)) == {1: 12, 2: 12, 7: 12, 18: 12}
        port.close()


def test_scan_at_the_wrong_baud_finds_nothing():
    with BusEmulator(ids=(1, 2)) as e:
        if e._line_baud() is None:
            pytest.skip("this kernel does not report the pty's baud rate")
        port = AX12Port(e.device, 57_600, timeout_s=0.003)
        assert port.scan(range(5)) == {}
        port.close()


def test_open_sets_return_delay_and_status_return_level(emu, bus):
    for sid in emu.servos:
        assert emu.read_table(sid.servo_id, ax.RETURN_DELAY_TIME) == 0  # factory 250 = 500 us
        assert emu.read_table(sid.servo_id, ax.STATUS_RETURN_LEVEL) == 1  # factory 2
    # with level 1 a WRITE gets no status packet: waiting for one times out
    with pytest.raises(NoAnswer):
        bus.port.transact(1, ax.write(1, ax.LED, [1]), 0, retries=0)
    assert emu.read_table(1, ax.LED) == 1  # but the write was done
    assert bus.health().ok and bus.missing_at_start == ()


def test_read_present_maps_calibration_and_load_sign(emu):
    s = BusSettings()
    j = s.servo_ids.index(3)  # LF femur
    neutral = list(s.neutral_ticks)
    direction = list(s.direction)
    neutral[j], direction[j] = 600, -1
    bus = AX12Bus(emu.device, s.model_copy(update={"neutral_ticks": tuple(neutral), "direction": tuple(direction)}))
    backend: FirstOrderBackend = emu.backend
    backend.move_by_hand(3, 700)
    backend.move_by_hand(1, 700)
    backend.external_load[3] = 300
    backend.external_load[1] = 300
    r = bus.read_present([1, 3])
    assert r[1].position == 700 and r[1].load == 300  # identity calibration
    assert r[3].position == 512 - (700 - 600)  # neutral 600, direction -1
    assert r[3].load == -300
    assert set(r) == {1, 3}
    bus.close()


def test_sync_write_is_one_packet_for_all_goals(emu, bus):
    before = emu.packets
    goals = {sid: 400 + 10 * k for k, sid in enumerate(bus.servo_ids)}
    bus.sync_write_goals(goals)
    time.sleep(0.02)
    assert emu.packets == before + 1
    for sid, g in goals.items():
        assert emu.read_table(sid, ax.GOAL_POSITION, 2) == g
    time.sleep(0.4)
    r = bus.read_present(bus.servo_ids)
    assert all(abs(r[sid].position - g) <= 2 for sid, g in goals.items())


def test_torque_off_and_on(emu, bus):
    bus.set_torque(True)
    time.sleep(0.02)
    assert all(emu.read_table(s, ax.TORQUE_ENABLE) == 1 for s in bus.servo_ids)
    bus.set_torque(False, [1, 2])
    time.sleep(0.02)
    assert emu.read_table(1, ax.TORQUE_ENABLE) == 0 and emu.read_table(2, ax.TORQUE_ENABLE) == 0
    assert emu.read_table(3, ax.TORQUE_ENABLE) == 1


def test_write_read_and_reg_write_action_on_a_factory_servo():
    with BusEmulator(ids=(1,)) as e:
        port = AX12Port(e.device, timeout_s=0.01)
        assert port.status_return_level(1) == 2
        st = port.write(1, ax.MOVING_SPEED, ax.u16(300))  # answered: level 2
        assert st is not None and st.error == 0
        assert port.read_word(1, ax.MOVING_SPEED) == 300
        port.transact(1, ax.reg_write(1, ax.GOAL_POSITION, ax.u16(800)), 0)
        assert e.read_table(1, ax.REGISTERED) == 1 and e.read_table(1, ax.GOAL_POSITION, 2) != 800
        port.send(ax.action())
        time.sleep(0.02)
        assert e.read_table(1, ax.GOAL_POSITION, 2) == 800 and e.read_table(1, ax.REGISTERED) == 0
        port.close()


def test_angle_limit_and_range_errors_are_decoded():
    with BusEmulator(ids=(1,)) as e:
        port = AX12Port(e.device, timeout_s=0.01)
        port.write(1, ax.CW_ANGLE_LIMIT, ax.u16(200) + ax.u16(800))
        with pytest.raises(ServoBusError, match="angle_limit") as exc:
            port.write(1, ax.GOAL_POSITION, ax.u16(900))
        assert exc.value.servo_id == 1
        with pytest.raises(ServoBusError, match="range"):
            port.write(1, ax.GOAL_POSITION, ax.u16(2000))
        with pytest.raises(ServoBusError, match="range"):
            port.write(1, ax.PRESENT_POSITION, ax.u16(10))  # read-only
        port.close()


def test_corrupted_checksum_is_retried_then_faulted(emu, bus):
    emu.corrupt_next(3, 1)
    r = bus.read_present([3])
    assert 3 in r and bus.port.corrupt == 1  # one bad status, one good retry
    assert bus.health().ok
    emu.corrupt_next(3, 100)
    for _ in range(bus.settings.fault_after_misses):
        assert 3 not in bus.read_present([3, 5])
    h = bus.health()
    assert h.action == "stand"
    assert [(f.servo_id, f.error) for f in h.faults] == [(3, "bad_packet")]


def test_a_corrupted_instruction_gets_the_checksum_bit_and_a_retry(emu):
    port = AX12Port(emu.device, timeout_s=0.01)
    bad = bytearray(ax.read(2, ax.PRESENT_POSITION, 2))
    bad[-1] ^= 0xFF
    with pytest.raises(BadPacket, match="corrupt instruction"):
        port.transact(2, bytes(bad), 2, retries=1)
    assert emu.bad_packets == 2  # the servo saw it twice: first try and the retry
    port.close()


def test_timeout_is_bounded_by_timeout_and_retries(emu):
    port = AX12Port(emu.device, timeout_s=0.01, retries=2)
    t = time.monotonic()
    with pytest.raises(NoAnswer) as exc:
        port.read(99, ax.PRESENT_POSITION, 2)
    dt = time.monotonic() - t
    assert exc.value.servo_id == 99 and exc.value.error == "no_answer"
    assert 3 * 0.01 <= dt < 3 * 0.01 + 0.05
    emu.silence(5, 1)  # one lost answer: the retry gets it
    assert len(port.read(5, ax.PRESENT_POSITION, 2).data) == 2
    port.close()


def test_error_byte_overload_is_a_fault_and_the_servo_sheds_torque(emu):
    seen: list[BusHealth] = []
    bus = AX12Bus(emu.device, on_fault=seen.append)
    bus.set_torque(True)
    emu.backend.overloaded[2] = True
    r = bus.read_present([1, 2])
    assert set(r) == {1, 2}  # the reading is still good
    h = bus.health()
    assert h.action == "stand"
    assert [(f.servo_id, f.error) for f in h.faults] == [(2, "overload")]
    assert emu.read_table(2, ax.TORQUE_ENABLE) == 0  # alarm shutdown (addr 18) did it
    assert len(seen) == 1 and seen[0].action == "stand"
    bus.read_present([1, 2])
    assert len(seen) == 1  # the same fault again is no new event
    bus.close()


def test_voltage_error_means_torque_off(emu, bus):
    emu.set_error_bits(7, ax.ERR_VOLTAGE)
    bus.read_present([7])
    h = bus.health()
    assert h.action == "torque_off" and h.faults[0].error == "input_voltage"


def test_status_read_round_robin_gives_voltage_and_temperature(emu, bus):
    emu.backend.temperature_c[4] = 44
    for _ in range(bus.settings.status_every * len(FRONT)):
        bus.read_present(FRONT)
    st = bus.servo_status()
    assert set(FRONT) <= {s for s, v in st.items() if v.voltage_v is not None}
    assert st[4].temperature_c == 44 and st[4].voltage_v == pytest.approx(11.1)


def test_servo_vanishing_mid_walk_is_reported_and_the_robot_stands(emu):
    events: list[BusHealth] = []
    bus = AX12Bus(emu.device, BusSettings(timeout_s=0.01), on_fault=events.append)
    bus.set_torque(True)
    t_vanish = None
    tick_s = []
    got_after = []
    for k in range(40):
        goals = {sid: int(512 + 60 * math.sin(0.3 * k + sid)) for sid in bus.servo_ids}
        t0 = time.monotonic()
        bus.sync_write_goals(goals)
        r = bus.read_present(FRONT)
        tick_s.append(time.monotonic() - t0)
        if k == 10:
            emu.vanish(4)
            t_vanish = time.monotonic()
        if k > 10:
            got_after.append(set(r))
        time.sleep(0.005)
    h = bus.health()
    assert t_vanish is not None
    assert h.action == "stand" and h.since is not None and h.since >= t_vanish
    (f,) = h.faults
    assert (f.servo_id, f.error, f.active) == (4, "no_answer", True)
    assert f.since is not None and t_vanish <= f.since < t_vanish + 0.2
    assert all(s == {1, 3, 5, 2, 6} for s in got_after)  # the others keep being read
    assert len(events) == 1 and events[0].faults[0].servo_id == 4
    # the dead servo is probed once a second, not timed out every tick (that would cost 3 x 10 ms)
    assert sorted(tick_s[15:])[len(tick_s[15:]) // 2] < 0.012
    # a second leg (LR femur) goes too: no longer safe to stand on the rest
    emu.vanish(9)
    for _ in range(3):
        bus.read_present(FRONT + [9])
    assert bus.health().action == "torque_off"
    # the servo comes back: the fault is inactive but stays latched until cleared
    emu.reappear(4)
    emu.reappear(9)
    bus.settings.probe_interval_s = 0.01
    time.sleep(0.02)
    bus.read_present(FRONT + [9])
    h = bus.health()
    assert h.action == "torque_off" and not any(f.active for f in h.faults)
    bus.clear_faults()
    assert bus.health().ok
    bus.close()


def test_missing_servo_at_start_is_a_fault():
    with BusEmulator(ids=tuple(i for i in range(1, 19) if i != 13)) as e:
        bus = AX12Bus(e.device, BusSettings(timeout_s=0.01))
        assert bus.missing_at_start == (13,)
        h = bus.health()
        assert h.action == "stand" and h.faults[0].servo_id == 13
        assert 13 not in bus.read_present([13, 1])
        bus.close()


def test_lost_port_raises_and_says_torque_off():
    e = BusEmulator(ids=(1,)).start()
    bus = AX12Bus(e.device, BusSettings(timeout_s=0.005))
    e.stop()  # the pty goes away: like pulling the USB adapter
    with pytest.raises(ServoBusError):
        for _ in range(5):
            bus.read_present([1])
    assert bus.health().action == "torque_off"


def test_latency_timer_check(tmp_path):
    d = tmp_path / "ttyUSB0"
    d.mkdir()
    (d / "latency_timer").write_text("16\n")
    c = check_latency_timer("/dev/ttyUSB0", 1, sysfs=tmp_path)
    assert c.value_ms == 16 and not c.ok
    assert "echo 1 | sudo tee" in c.message and str(d / "latency_timer") in c.message
    (d / "latency_timer").write_text("1\n")
    assert check_latency_timer("/dev/ttyUSB0", 1, sysfs=tmp_path).ok
    nothing = check_latency_timer("/dev/pts/9", 1, sysfs=tmp_path)
    assert nothing.value_ms is None and nothing.ok


def test_bad_direction_is_refused(emu):
    with pytest.raises(ValueError, match="direction"):
        AX12Bus(emu.device, BusSettings(direction=(1,) * 17 + (0,)))
