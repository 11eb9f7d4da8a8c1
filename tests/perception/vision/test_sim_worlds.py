"""The vision on rendered frames of every shipped world and of the vision test world under other suns.

Frames: ``server.vision.sim_frames.clear_frames`` (random poses on the road, fixed seed), ground
truth from the world geometry. Image quality with the simulated camera's model must rate every
clear frame >= 0.8 and every camera fault < 0.3 (the fusion's quality_low); the road mask of the
default ``shadow_pair`` model must keep the dirt verge of tests/perception/vision/worlds/
vision-winding-dirt.toml out where the seed's one-invariant band takes it in (issue 14).
"""

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

pytest.importorskip("mujoco")

from server.config.settings import Settings
from server.robot.sim.backend import SIM_QUALITY_MODEL, SIM_THETA_DEG
from server.robot.sim.camera import apply_fault
from server.robot.sim.world import shipped_worlds
from server.vision.facade import Vision, load_quality_model

pytestmark = pytest.mark.xdist_group("sim_worlds")

WINDING = Path(__file__).parent / "worlds" / "vision-winding-dirt.toml"


def frames(world, n, sun=None):
    from server.vision.sim_frames import clear_frames

    try:
        return list(clear_frames(world, n, seed=7, sun=sun))
    except RuntimeError as e:  # no OpenGL context on this machine
        pytest.skip(f"no MuJoCo rendering: {e}")


def iou(a, b):
    a, b = a > 0, b > 0
    return np.count_nonzero(a & b) / max(1, int(np.count_nonzero(a | b)))


@pytest.mark.parametrize("world", shipped_worlds())
def test_quality_is_high_on_clear_frames_and_low_under_every_fault(world):
    m = load_quality_model(SIM_QUALITY_MODEL)
    rng = np.random.default_rng(0)
    for rgb, _ in frames(world, 3):
        assert m.quality(rgb) >= 0.8, world
        for fault in ("lens_covered", "darkness", "overexposure"):
            assert m.quality(apply_fault(rgb, fault, rng)) < 0.3, (world, fault)
    assert m.quality_or_zero(None) == 0.0  # frames stop: no image, q = 0


@pytest.mark.parametrize("sun", [(300.0, 20.0), (90.0, 60.0)])
def test_shadow_pair_keeps_the_dirt_verge_out_the_seed_takes_it_in(sun):
    s = Settings()
    seed = s.model_copy(deep=True)
    seed.vision.mask_model = "seed"
    pair_vis = Vision(s.vision, s.quality, theta_deg=SIM_THETA_DEG)
    seed_vis = Vision(seed.vision, seed.quality, theta_deg=SIM_THETA_DEG)
    iou_pair, iou_seed, verge, in_pair, in_seed = [], [], 0, 0, 0
    for rgb, truth in frames(WINDING, 6, sun):
        a, b = pair_vis.mask(rgb) > 0, seed_vis.mask(rgb) > 0
        iou_pair.append(iou(a, truth))
        iou_seed.append(iou(b, truth))
        # the verge taken in: not-road ground of the lower half (no sky there) that the mask calls road
        h = truth.shape[0] // 2
        off = ~truth[h:]
        verge += int(np.count_nonzero(off))
        in_pair += int(np.count_nonzero(a[h:] & off))
        in_seed += int(np.count_nonzero(b[h:] & off))
    pair, one = np.array(iou_pair), np.array(iou_seed)
    print(
        f"sun {sun}: IoU shadow_pair {pair.round(2)} seed {one.round(2)}; "
        f"verge as road {in_pair}/{verge} {in_seed}/{verge}"
    )
    assert pair.mean() >= 0.9 and pair.mean() > one.mean(), (pair, one)
    assert verge > 0 and in_pair < 0.5 * in_seed, (in_pair, in_seed, verge)


@pytest.mark.parametrize("world", ["park-curved", "park-bend-left"])
def test_every_camera_fault_blinds_the_vision(world):
    """A fault the fusion hands over on must leave nothing to see. Youden's J of the road mask (road
    taken in minus verge taken in, lower half, pooled over frames), each frame on its own: high on
    clear frames, ~0 under every fault (at the old darkness, x0.07 with noise 1.5, J stayed 0.75 and
    vision alone followed a bend through the whole night)."""
    s = Settings()
    rng = np.random.default_rng(0)
    counts: dict = {}
    for rgb, truth in frames(world, 4):
        h = truth.shape[0] // 2
        road = truth[h:]
        for fault in (None, "lens_covered", "darkness", "overexposure"):
            img = rgb if fault is None else apply_fault(rgb, fault, rng)
            m = Vision(s.vision, s.quality, theta_deg=SIM_THETA_DEG).mask(img)[h:] > 0
            c = counts.setdefault(fault, np.zeros(4))
            c += [np.count_nonzero(m & road), road.sum(), np.count_nonzero(m & ~road), (~road).sum()]
    youden = {f: c[0] / c[1] - c[2] / max(c[3], 1) for f, c in counts.items()}
    print(world, {str(f): round(float(j), 2) for f, j in youden.items()})
    assert youden[None] > 0.7
    for fault in ("lens_covered", "darkness", "overexposure"):
        assert youden[fault] < 0.3, (fault, youden)


def test_looking_further_ahead_turns_a_robot_heading_across_the_road_back_along_it():
    """vision.search_top: the darkness run's hand-back pose (park-bend-right, astride the left verge,
    heading 46° across the road to the right). The bottom half of the image is all road, so Alg.
    4.4's search to the middle row steers ~0; searched to 0.4 of the height the far verge is in the
    rows and vision turns left, back along the road (docs/vision.md)."""
    from server.robot.sim.camera import SimCamera
    from server.robot.sim.simulator import SimRobot
    from server.robot.sim.world import load_world

    robot = SimRobot(load_world("park-bend-right"))
    robot.place(6.154, -0.7227, -80.56)
    try:
        cam = SimCamera(robot.model, robot.options.camera_width, robot.options.camera_height, 0)
    except RuntimeError as e:
        pytest.skip(f"no MuJoCo rendering: {e}")
    try:
        frame = cam.render(robot.data.qpos.copy(), 0.0)
    finally:
        cam.close()
    assert frame is not None
    omega = {}
    for top in (0.5, 0.4):
        s = Settings()
        s.vision.search_top = top
        vis = Vision(s.vision, s.quality, theta_deg=SIM_THETA_DEG)
        omega[top] = vis.process(frame.rgb).omega
    print(omega)
    assert abs(omega[0.5]) < 0.03
    assert omega[0.4] > 0.1


def test_the_left_border_mode_does_not_take_the_verge_for_the_road_with_the_road_memory():
    """vision.border_memory: the learning wizard's left-border following on park-curved, drifted
    onto the grass (0.1 m beyond the border, heading 15° into the verge, in a tree's shade). The
    border modes' region on the road side is then grass: on its own it makes the grass the road,
    the search from the left edge finds the image edge as the border and turns the robot hard
    left, further onto the grass (the session's validation walk: 1-2 of 10 cycles on the border,
    docs/learning.md). Judged against the road remembered on the road the mask is the road and the
    robot is not turned into the verge."""
    from server.robot.sim.camera import SimCamera
    from server.robot.sim.simulator import SimRobot
    from server.robot.sim.world import load_world
    from server.terrain.stations import Station, station_pose

    world = load_world("park-curved")
    robot = SimRobot(world)
    try:
        cam = SimCamera(robot.model, robot.options.camera_width, robot.options.camera_height, 0)
    except RuntimeError as e:
        pytest.skip(f"no MuJoCo rendering: {e}")
    shots = []
    try:
        for st in (Station("road", 9.0, 0.0, 0.0), Station("left_off", 9.0, 1.1, 15.0)):
            robot.place(*station_pose(world, st))
            shot = cam.render(robot.data.qpos.copy(), 0.0)
            assert shot is not None
            shots.append(shot.rgb)
    finally:
        cam.close()
    road, drifted = shots
    result = {}
    for memory in (True, False):
        s = Settings()
        s.vision.border_memory = memory
        vis = Vision(s.vision, s.quality, theta_deg=SIM_THETA_DEG)
        for _ in range(3):
            vis.process(road)  # following the road: the memory learns it
        vis.walk_on("left_border")
        r = vis.process(drifted)
        result[memory] = (r.omega, float(np.mean(r.mask > 0)))
    print(result)
    assert result[False][0] > 0.4 and result[False][1] > 0.3  # the grass is "road": hard left
    assert result[True][0] <= 0.0 and result[True][1] < 0.15  # the road only: not into the verge
