"""Both methods on a simulated frame of park-curved with a shadow across the road ahead.

The pose is not hard-coded (the world's trees and sun are still being tuned): the robot is placed
along the road centre line every 25 cm, facing along the road, and the frame whose road ahead
(centre third of the columns, lower half) has the strongest brightness step (the largest
min(dark, lit) fraction, dark = V < 0.6 x the 90th percentile) is used. The ground truth is the
world geometry (the whole frame counts: at the robot's height the road fills the lower half of
a centred view): every pixel's ray from the camera pose is intersected with the ground plane at the
robot's feet and ``World.terrain_at`` says whether it lands on the road.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from server.config.settings import Settings  # noqa: E402
from server.robot.sim.backend import SIM_THETA_DEG  # noqa: E402
from server.vision.facade import Vision  # noqa: E402
from server.vision.sim_frames import road_truth  # noqa: E402

# The shadow_frame fixture renders the whole road once: under xdist the module stays on one worker.
pytestmark = pytest.mark.xdist_group("sim_shadow")


def step_score(rgb):
    """min(dark, lit) fraction of the brightness V in the centre third, lower half."""
    h, w = rgb.shape[:2]
    v = rgb[h // 2 :, w // 3 : 2 * w // 3].max(axis=-1).astype(float).ravel()
    dark = float(np.mean(v < 0.6 * np.percentile(v, 90)))
    return min(dark, 1.0 - dark)


def iou(a, b):
    a, b = a > 0, b > 0
    return np.count_nonzero(a & b) / max(1, int(np.count_nonzero(a | b)))


@pytest.fixture(scope="module")
def shadow_frame():
    from server.robot.sim.camera import SimCamera
    from server.robot.sim.simulator import SimRobot
    from server.robot.sim.world import load_world

    world = load_world("park-curved")
    robot = SimRobot(world)
    w, h = robot.options.camera_width, robot.options.camera_height
    try:
        cam = SimCamera(robot.model, w, h, robot.seed)
    except RuntimeError as e:  # no OpenGL context on this machine
        pytest.skip(f"no MuJoCo rendering: {e}")
    try:
        frames = []
        for s in np.arange(0.5, world.length_m - 1.0, 0.25):
            i = int(np.clip(np.searchsorted(world._cum, s, side="right") - 1, 0, len(world._seg) - 1))
            p = world.polyline[i] + (s - world._cum[i]) * world._seg_dir[i]
            heading = float(np.degrees(np.arctan2(world._seg_dir[i][1], world._seg_dir[i][0])))
            robot.place(float(p[0]), float(p[1]), heading)
            frame = cam.render(robot.data.qpos.copy(), 0.0)
            assert frame is not None
            rgb = frame.rgb
            frames.append((step_score(rgb), s, p, heading, rgb))
        score, s, p, heading, rgb = max(frames, key=lambda f: f[0])
        del frames
        robot.place(float(p[0]), float(p[1]), heading)
        ground_z = float(np.median(robot.feet_world()[:, 2])) - 0.01  # foot centre minus ~its radius
        truth = road_truth(robot, world, w, h, ground_z)
        return {"rgb": rgb, "truth": truth, "score": score, "arc_m": s}
    finally:
        cam.close()


def test_a_shadow_crosses_the_road_somewhere(shadow_frame):
    # at least 15 % of the road ahead is in shadow and 15 % lit
    assert shadow_frame["score"] > 0.15, shadow_frame["arc_m"]


def test_intrinsic_covers_the_shadowed_road_better_than_colour(shadow_frame):
    s = Settings()
    # θ of the simulated camera, from its illuminants' log-chromaticity shift (the runtime's
    # SIM_THETA_DEG); Alg. 4.2 on shadow-free frames lands elsewhere (~145°), on this frame it
    # depends on how much sky the camera sees
    vis = Vision(s.vision, s.quality, theta_deg=SIM_THETA_DEG)
    rgb, truth = shadow_frame["rgb"], shadow_frame["truth"]
    i_int = iou(vis.mask(rgb, "intrinsic"), truth)
    i_col = iou(vis.mask(rgb, "colour"), truth)
    print(
        f"sim shadow frame at {shadow_frame['arc_m']:.2f} m, step {shadow_frame['score']:.2f}, θ {vis.theta_deg}: "
        f"IoU intrinsic {i_int:.3f} colour {i_col:.3f}"
    )
    assert i_int > i_col, (i_int, i_col, vis.theta_deg, shadow_frame["arc_m"])
    assert i_int > 0.7, (i_int, vis.theta_deg)
