"""`hexroad servo ...` and `hexroad bench bus` against the emulator."""

import json
import subprocess
import sys
import time

import pytest

from server.cli import servo as servo_cmd
from server.cli.main import main
from server.config.settings import BusSettings, Settings
from server.robot.ax12 import protocol as ax
from server.robot.ax12.backend import FirstOrderBackend
from server.robot.ax12.bus import AX12Port
from server.robot.ax12.emulator import BusEmulator


@pytest.fixture
def emu():
    with BusEmulator(ids=(1, 2, 3, 4, 5, 6, 13, 40)) as e:
        yield e


def test_scan_json_lists_ids_missing_and_unexpected(emu, capsys):
    assert main(["servo", "scan", "--port", emu.device, "--ids", "0-50", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["ids"] == [1, 2, 3, 4, 5, 6, 13, 40]
    assert res["servos"]["13"] == {"model": 12, "baud": 1_000_000}
    assert res["missing"] == [7, 8, 9, 10, 11, 12, 14, 15, 16, 17, 18]
    assert res["unexpected"] == [40]


def test_scan_of_an_empty_bus_fails(capsys):
    with BusEmulator(ids=()) as e:
        assert main(["servo", "scan", "--port", e.device, "--ids", "1-5", "--json"]) == 1
        assert json.loads(capsys.readouterr().out)["ids"] == []


def test_no_port_is_a_one_line_error(capsys, monkeypatch):
    monkeypatch.delenv("HEXROAD_BUS__PORT", raising=False)
    assert main(["servo", "scan"]) == 2
    assert "--port" in capsys.readouterr().err


def test_read_decodes_the_control_table(emu, capsys):
    emu.backend.move_by_hand(3, 321)
    assert main(["servo", "read", "3", "--port", emu.device, "--json"]) == 0
    t = json.loads(capsys.readouterr().out)
    assert t["id"] == 3 and t["model_number"] == 12 and t["present_position"] == 321
    assert t["return_delay_us"] == 500 and t["present_voltage_v"] == 11.1 and t["errors"] == []
    assert main(["servo", "read", "99", "--port", emu.device]) == 2
    assert "servo 99" in capsys.readouterr().err


def test_set_id_moves_a_servo_and_refuses_a_taken_id(emu, capsys):
    assert main(["servo", "set-id", "40", "7", "--port", emu.device]) == 0
    port = AX12Port(emu.device, timeout_s=0.005)
    assert port.ping(40) is None and port.ping(7) is not None
    port.close()
    assert main(["servo", "set-id", "7", "1", "--port", emu.device]) == 2
    assert "taken" in capsys.readouterr().err


def test_calibrate_records_neutral_and_direction(tmp_path):
    ids = BusSettings().servo_ids
    with BusEmulator() as e:
        b = e.backend
        assert isinstance(b, FirstOrderBackend)
        neutral = {sid: 500 + sid for sid in ids}
        sign = {sid: (-1 if sid % 2 == 0 else 1) for sid in ids}  # right side mirrored
        steps = []

        def ask(text):
            steps.append(text)
            for sid in ids:
                b.move_by_hand(sid, neutral[sid] + (0 if len(steps) == 1 else 60 * sign[sid]))

        port = AX12Port(e.device, timeout_s=0.01)
        got_n, got_d = servo_cmd.calibrate(port, ids, ask)
        assert len(steps) == 2 and all(e.read_table(s, ax.TORQUE_ENABLE) == 0 for s in ids)
        assert got_n == tuple(neutral[s] for s in ids)
        assert got_d == tuple(sign[s] for s in ids)
        # a joint that was not moved is named, not guessed
        steps.clear()
        sign[9] = 0
        with pytest.raises(ValueError, match="LR_femur"):
            servo_cmd.calibrate(port, ids, ask)
        port.close()
    out = tmp_path / "robot.toml"
    out.write_text("[gait]\ntick_hz = 40.0\n\n[bus]\nbaud = 1000000\n")
    servo_cmd.save_calibration(out, got_n, got_d, "/dev/ttyUSB0")
    s = Settings.load(out)
    assert s.bus.neutral_ticks == got_n and s.bus.direction == got_d and s.bus.port == "/dev/ttyUSB0"
    assert s.gait.tick_hz == 40.0  # the rest of the file survives


def test_calibration_applies_in_the_driver(tmp_path):
    from server.robot.ax12.bus import AX12Bus

    s = BusSettings(neutral_ticks=(520,) * 18, direction=(-1,) * 18)
    with BusEmulator() as e:
        bus = AX12Bus(e.device, s)
        bus.sync_write_goals({1: 562})  # 50 gait ticks positive -> raw 520 - 50
        time.sleep(0.02)
        assert e.read_table(1, ax.GOAL_POSITION, 2) == 470
        bus.close()


def test_bench_bus_reports_rates(capsys, monkeypatch):
    # the emulator answers from a thread of this process: on a loaded machine (CI runs two test
    # workers beside it) a 6 ms answer deadline is missed now and then (health "stand"); the
    # deadline is the real bus's, not what this test is about
    monkeypatch.setenv("HEXROAD_BUS__TIMEOUT_S", "0.05")
    assert main(["bench", "bus", "--json", "--seconds", "0.3"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["port"].startswith("emulator") and res["baud"] == 1_000_000
    assert res["front_leg_ids"] == [1, 3, 5, 2, 4, 6] and res["n_servos"] == 18
    assert res["reads_per_s"] > 0 and res["front_leg_hz"] > 0
    # a sweep is six reads: it cannot run faster than single reads allow (/2: room for a busy machine)
    assert res["front_leg_hz"] < res["reads_per_s"] / 2
    assert res["health"] == "ok"


def test_emulate_prints_its_device_and_serves_it():
    p = subprocess.Popen(
        [sys.executable, "-m", "server.cli.main", "servo", "emulate", "--ids", "1-3", "--seconds", "20"],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert p.stdout is not None
    try:
        dev = p.stdout.readline().strip()
        assert dev.startswith("/dev/pts/")
        port = AX12Port(dev, timeout_s=0.02)
        assert port.scan(range(6)) == {1: 12, 2: 12, 3: 12}
        port.close()
    finally:
        p.terminate()
        assert p.wait(timeout=5) == 0


def test_parse_ids():
    assert servo_cmd.parse_ids("1-3,7") == [1, 2, 3, 7]
    with pytest.raises(ValueError):
        servo_cmd.parse_ids("250-255")


def test_dump_toml_round_trips():
    import tomllib

    data = {
        "title": "x",
        "bus": {"port": "/dev/ttyUSB0", "direction": [1, -1], "baud": 1000000, "ok": True},
        "sim": {"timestep_s": 0.002, "inner": {"a": 1}},
    }
    assert tomllib.loads(servo_cmd.dump_toml(data)) == data
