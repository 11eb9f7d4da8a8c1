"""The simulated PhantomX walking in closed loop: issue 2's "Must show", measured (the runtime in
lockstep on a constant command, server/experiments/walk.py).

The long walks are marked slow (CI still runs them); each stays under a minute of wall time on a
loaded two-core machine.
"""

import itertools
import json

import numpy as np
import pytest

from perception.records import FEMUR, TIBIA, TRIPLE_A, TRIPLE_B, joint
from server.cli.main import main
from server.config.settings import Settings
from server.experiments.walk import ConstantWalk
from server.robot.sim.backend import simulated
from server.robot.sim.world import load_world

SPEED = Settings().gait.default_speed_m_s


def walk_json(capsys, *args: str) -> dict:
    assert main(["sim", "walk", "--json", *args]) == 0
    return json.loads(capsys.readouterr().out)


def walker(world: str, pose=None, seed=0, speed=SPEED, turn=0.0, on_tick=None) -> ConstantWalk:
    w = ConstantWalk.start(world, Settings(), speed=speed, turn=turn, start=pose, seed=seed, camera=False)
    if on_tick is not None:
        w.rt.add_tick_hook(on_tick)
    return w


def test_same_seed_same_trajectory_different_seed_different():
    def trajectory(seed):
        poses = []
        robot: list = []  # the walk's simulator, once it exists
        w = walker("park-straight", seed=seed, on_tick=lambda ev: poses.append(robot[0].data.qpos.copy()))
        robot.append(simulated(w.rt.backend))
        w.run(5.0)
        w.close()
        return np.array(poses), [c.samples[-1].present for c in w.cycles] or [w.rt.gait.goals]

    a, sa = trajectory(3)
    b, sb = trajectory(3)
    c, _ = trajectory(4)
    assert np.array_equal(a, b) and all(np.array_equal(x, y, equal_nan=True) for x, y in zip(sa, sb))
    assert not np.allclose(a, c)


@pytest.mark.slow
def test_park_straight_60_s_on_the_road_goes_2_m_straight(capsys):
    r = walk_json(capsys, "--world", "park-straight", "--seconds", "60")
    assert r["distance_m"] >= 2.0
    assert abs(r["heading_change_deg"]) < 10
    assert r["unreachable_ticks"] == 0
    assert r["gait_cycles"] >= 18 and all(c["true_class"] == "On" for c in r["cycles"])
    assert max(r["max_roll_deg"], r["max_pitch_deg"]) < 5


@pytest.mark.slow
@pytest.mark.parametrize("turn", [0.05, -0.08])
def test_a_turn_rate_bends_the_path_accordingly(capsys, turn):
    """Heading change against the commanded rate times the walking time (after standing)."""
    seconds = 30.0
    r = walk_json(capsys, "--world", "park-straight", "--seconds", str(seconds), "--turn-rate", str(turn))
    walking = seconds - Settings().gait.stand_s
    expected = np.rad2deg(turn * walking)
    assert np.sign(r["heading_change_deg"]) == np.sign(turn)
    assert 0.7 * abs(expected) < abs(r["heading_change_deg"]) < 1.3 * abs(expected), (r["heading_change_deg"], expected)
    # The path bends to the side of the turn: y grows for a left (CCW) turn.
    assert np.sign(r["cycles"][-1]["y"]) == np.sign(turn)


@pytest.mark.slow
def test_stepping_onto_the_3_cm_gravel_verge_keeps_the_body_level_and_every_leg_finds_ground():
    """park-gravel's left verge is gravel 3 cm above the road: walk onto it at 60° to the road. A
    lowered leg counts as on the ground if the simulator has it in contact at the end of D or in the
    3 ticks after (60 ms: a foot resting on a bump can be 0.1 mm clear at the one tick)."""
    hw = load_world("park-gravel").half_width
    prev: list[int | None] = [None]
    ends: list[tuple] = []  # (lowered triple, foot contacts, believed contacts, ticks since the end of D)

    def on_tick(ev):
        ph, now = g.phase, robot.foot_contacts()
        for i, (triple, touching, believed, age) in enumerate(ends):
            if age < 3:
                ends[i] = (triple, touching | now, believed, age + 1)
        if prev[0] in (3, 7) and ph != prev[0]:
            ends.append((TRIPLE_A if prev[0] == 3 else TRIPLE_B, now, ev.out.sample.contact, 0))
        prev[0] = ph

    w = walker("park-gravel", pose=(0.0, hw - 0.4, 60.0), on_tick=on_tick)
    g, robot = w.rt.gait, simulated(w.rt.backend)
    w.run(25.0)
    gt = robot.ground_truth()
    assert gt.foot_terrain.count("gravel") >= 4, gt.foot_terrain  # it is on the verge now
    assert np.rad2deg(w.max_roll) < 10 and np.rad2deg(w.max_pitch) < 10
    assert len(ends) >= 12
    for triple, touching, believed, _ in ends:
        assert all(touching[leg] for leg in triple), (triple, touching)  # each lowered leg on the ground
        assert believed.all()
    assert g.unreachable == 0


@pytest.mark.slow
def test_front_leg_errors_differ_between_asphalt_grass_dirt_and_the_borders():
    """Per-cycle means of the front femur and tibia errors per gait phase (GaitCycle.arrays): for
    every pair of terrains, some phase and joint has means further apart than their spreads."""
    hw = load_world("park-straight").half_width  # lateral places from the road edges
    places = {"asphalt": 0.0, "grass": hw + 1.0, "dirt": -hw - 1.0, "grass-asphalt": hw, "asphalt-dirt": -hw}
    joints = (joint(0, FEMUR), joint(0, TIBIA), joint(3, FEMUR), joint(3, TIBIA))
    stats = {}
    for name, y in places.items():
        w = walker("park-straight", pose=(0.0, y, 0.0))
        w.run(14.0)
        per = []
        for c, truth in zip(w.cycles[1:], w.truths[1:]):  # the first cycle starts from the standing pose
            assert truth.sub_terrain == name
            _, ph, err = c.arrays(joints)
            per.append([err[ph == p].mean(axis=0) for p in range(8)])
        assert len(per) >= 3
        stats[name] = np.array(per)  # (cycles, 8 phases, 4 joints)
    for a, b in itertools.combinations(stats, 2):
        A, B = stats[a], stats[b]
        gap = np.abs(A.mean(0) - B.mean(0)) - (A.std(0) + B.std(0))
        assert gap.max() > 0, (a, b, gap.max())


@pytest.mark.slow
def test_video_writes_the_camera_frames(tmp_path, capsys):
    import cv2

    s = Settings()
    out = tmp_path / "walk.avi"
    seconds = 3.0
    r = walk_json(capsys, "--world", "park-curved", "--seconds", str(seconds), "--video", str(out))
    cap = cv2.VideoCapture(str(out))
    n = 0
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        assert frame.shape == (s.camera.height, s.camera.width, 3)
        n += 1
    cap.release()
    assert n == int(round(seconds * s.camera.fps))
    assert r["video_frames"] == n
    assert r["real_time_factor"] > 0
