"""The runtime in lockstep: commands, stop within one tick, deadman, determinism by seed."""

import asyncio

import numpy as np
import pytest

from server.config.settings import Settings
from server.experiments.follow import follow
from server.robot.sim.backend import simulated
from server.runtime.supervisor import Runtime


@pytest.fixture
def rt():
    r = Runtime.for_sim("park-straight", Settings(), lockstep=True, seed=0, camera=False)
    yield r
    r.backend.close()


def run(rt, seconds):
    asyncio.run(rt.run(seconds=seconds))


@pytest.mark.parametrize(
    "call, field",
    [
        (lambda r: r.set_mode("dance"), "mode"),
        (lambda r: r.set_controller("sonar"), "controller"),
        (lambda r: r.teleop(5.0, 0.0), "speed"),
        (lambda r: r.teleop(0.01, float("nan")), "turn_rate"),
        (lambda r: r.teleop("fast", 0.0), "speed"),
        (lambda r: r.set_params({"tactile": {"kp": "high"}}), "params.tactile.kp"),
        (lambda r: r.set_params({"tactile": {"nope": 1}}), "params.tactile.nope"),
        (lambda r: r.set_params({"warp": {}}), "warp"),
        (lambda r: r.place(500.0, 0.0, 0.0), "off the map"),
        (lambda r: r.push(720.0), "yaw_deg"),
        (lambda r: r.inject_fault("rain"), "fault"),
    ],
)
def test_bad_commands_are_refused_naming_the_field_and_change_nothing(rt, call, field):
    before = rt.get_params()
    with pytest.raises(ValueError) as e:
        call(rt)
    assert field in str(e.value)
    assert rt.get_params() == before
    assert len(rt.commands) == 0


def test_stop_halts_the_gait_within_one_tick(rt):
    rt.set_controller("tactile")
    rt.start()
    run(rt, 6.0)
    assert rt.snapshot().running
    rt.stop()
    run(rt, 0.02)  # one gait tick applies the stop
    goals = rt.gait.goals
    run(rt, 1.0)
    snap = rt.snapshot()
    assert not snap.running and snap.mode == "idle"
    np.testing.assert_array_equal(rt.gait.goals, goals)


def test_teleop_moves_the_robot_and_the_deadman_stops_it(rt):
    x0 = simulated(rt.backend).pose()[0]
    rt.teleop(0.03, 0.0)
    run(rt, 0.1)
    assert rt.snapshot().mode == "teleop" and rt.snapshot().steering == (0.03, 0.0)
    run(rt, 1.0)  # no new command for longer than the deadman (0.5 s)
    assert rt.snapshot().steering == (0.0, 0.0)
    for _ in range(30):  # keep the command alive as a browser would
        rt.teleop(0.03, 0.0)
        run(rt, 0.3)
    assert simulated(rt.backend).pose()[0] - x0 > 0.1


def test_start_after_teleop_takes_autonomous_mode(rt):
    rt.teleop(0.03, 0.0)
    run(rt, 0.1)
    assert rt.snapshot().mode == "teleop"
    rt.start()
    run(rt, 0.02)  # one gait tick applies it
    assert rt.snapshot().mode == "autonomous"
    run(rt, 3.0)
    assert rt.snapshot().mode == "autonomous" and rt.snapshot().running


def test_lockstep_runs_are_deterministic_by_seed():
    a, _ = follow("tactile", world="park-straight", seconds=15, start=(0.0, 0.3, 15.0), seed=3)
    b, _ = follow("tactile", world="park-straight", seconds=15, start=(0.0, 0.3, 15.0), seed=3)
    c, _ = follow("tactile", world="park-straight", seconds=15, start=(0.0, 0.3, 15.0), seed=4)
    strip = lambda r: {k: v for k, v in r.items() if k != "real_time_factor"}  # noqa: E731
    assert strip(a) == strip(b)
    assert strip(a)["cycles"] != strip(c)["cycles"]


@pytest.fixture
def rt_camera():
    r = Runtime.for_sim("park-curved", Settings(), lockstep=True, seed=0)
    yield r
    r.backend.close()


def _quality_switches(rt):
    return [e for e in rt.events if "switch to tactile: image quality 0.00" in e]


def test_no_frame_yet_is_no_bad_image_but_a_camera_that_stops_is(rt_camera):
    rt = rt_camera
    grab = rt.backend.grab_frame
    rt.backend.grab_frame = lambda t: None if t < 1.0 else grab(t)  # a camera still warming up
    rt.start()
    run(rt, 3.0)
    assert rt.quality > 0.5 and not _quality_switches(rt), list(rt.events)
    rt.inject_fault("no_frames")
    run(rt, 0.5)
    assert _quality_switches(rt), list(rt.events)


def test_place_and_push_are_no_bad_image(rt_camera):
    rt = rt_camera
    rt.start()
    run(rt, 2.0)
    rt.place(0.5, 0.0, 0.0)  # the simulator's clock goes on (it restarted once: frames fell behind)
    run(rt, 1.0)
    rt.push(20.0)
    run(rt, 1.0)
    assert not _quality_switches(rt), list(rt.events)


def test_visual_speed_is_c_v_times_path_length_only_with_forward_speed_path(rt):
    rt.controller = "visual"
    default = rt.settings.gait.default_speed_m_s
    rt.visual_omegas, rt.visual_speeds = [0.05, 0.15], [0.02, 0.04]
    assert rt._command_for_next_cycle() == pytest.approx((default, 0.1))  # hexroad: constant speed
    rt.settings.vision.forward_speed = "path"
    rt.visual_omegas, rt.visual_speeds = [0.05, 0.15], [0.02, 0.04]
    assert rt._command_for_next_cycle() == pytest.approx((0.03, 0.1))  # Alg. 4.4: the frames' mean v
    rt.visual_omegas, rt.visual_speeds = [0.0], [0.0]
    assert rt._command_for_next_cycle() == (0.0, 0.0)  # no path: stop
    rt.controller = "tactile"
    assert rt._command_for_next_cycle()[0] == default  # touch walks at the constant speed (§4.2.2)


def test_visions_turn_is_commanded_within_the_gaits_full_turn_rate(rt):
    """The gait turns no faster than max_turn_deg a half cycle, and the border escape dead-reckons
    the command: 0.44 rad/s asked must not count as 67° a cycle where the legs turn 24°."""
    rt.controller = "visual"
    full = rt.limits()[1]
    assert full == pytest.approx(0.163, abs=1e-3)
    for asked, expect in ((0.44, full), (-0.44, -full), (0.1, 0.1)):
        rt.visual_omegas, rt.visual_speeds = [asked], [0.03]
        assert rt._command_for_next_cycle()[1] == pytest.approx(expect)
