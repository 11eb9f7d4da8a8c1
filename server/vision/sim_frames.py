"""Clear frames of the simulated camera with their ground truth: for fitting and testing the vision.

``clear_frames(world, n, seed, sun)`` places the robot at ``n`` random poses on the road (arc length
uniform, lateral offset within half the half-width, heading ±20° off the road's) and renders the
front camera with no fault; the truth is each pixel's ray from the camera meeting the ground plane
at the feet on the road terrain (``road_truth``). ``sun`` = (azimuth, elevation) [deg] overrides the
world's. Run as a script to write PNGs for ``hexroad calibrate quality``::

    MUJOCO_GL=egl python -m server.vision.sim_frames OUT_DIR [WORLD[:AZ:EL] ...]
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from server.robot.sim.camera import SimCamera
from server.robot.sim.simulator import SimRobot
from server.robot.sim.world import Sun, World, load_world, shipped_worlds

#: Lateral offset of a pose as a fraction of the road's half width, and heading error [deg], at most.
LATERAL_FRAC = 0.5
HEADING_DEG = 20.0


def road_truth(robot: SimRobot, world: World, width: int, height: int, ground_z: float) -> np.ndarray:
    """bool (H, W): the pixel's ray meets the ground plane z = ground_z on the road."""
    cid = robot.model.camera("front").id
    pos = robot.data.cam_xpos[cid].copy()
    rot = robot.data.cam_xmat[cid].reshape(3, 3)
    f = (height / 2) / np.tan(np.deg2rad(robot.model.cam_fovy[cid]) / 2)
    u, v = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    # MuJoCo camera frame: x right, y up, looking along -z; image rows from the top
    dirs = np.stack([(u - width / 2) / f, -(v - height / 2) / f, -np.ones_like(u)], axis=-1) @ rot.T
    down = dirs[..., 2] < -1e-6
    t = np.where(down, (ground_z - pos[2]) / np.where(down, dirs[..., 2], -1.0), np.nan)
    hit = down & (t < 30.0)
    xy = pos[:2] + t[..., None] * dirs[..., :2]
    truth = np.zeros((height, width), bool)
    names = world.terrain_at(xy[hit])
    truth[hit] = np.array([n == world.road_terrain for n in names])
    return truth


def world_with_sun(world: str | Path | World, sun: tuple[float, float] | None = None) -> World:
    """The world (a shipped name, a TOML path or a World), with the sun at (azimuth, elevation) [deg] if given."""
    w = load_world(world) if isinstance(world, (str, Path)) else world
    if sun is None:
        return w
    spec = w.spec.model_copy(update={"sun": Sun(azimuth_deg=sun[0], elevation_deg=sun[1])})
    return World(spec, w.source)


def clear_frames(
    world: str | Path | World, n: int, seed: int = 0, sun: tuple[float, float] | None = None
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """``n`` unfaulted frames (RGB uint8) at random poses on the road, each with its road truth (bool)."""
    w = world_with_sun(world, sun)
    rng = np.random.default_rng(seed)
    robot = SimRobot(w)
    width, height = robot.options.camera_width, robot.options.camera_height
    cam = SimCamera(robot.model, width, height, robot.seed)
    try:
        for _ in range(n):
            s = rng.uniform(0.5, w.length_m - 2.0)
            i = int(np.clip(np.searchsorted(w._cum, s, side="right") - 1, 0, len(w._seg) - 1))
            d = w._seg_dir[i]
            p = w.polyline[i] + (s - w._cum[i]) * d
            p = p + rng.uniform(-LATERAL_FRAC, LATERAL_FRAC) * w.half_width * np.array([-d[1], d[0]])
            heading = float(np.degrees(np.arctan2(d[1], d[0]))) + rng.uniform(-HEADING_DEG, HEADING_DEG)
            robot.place(float(p[0]), float(p[1]), heading)
            frame = cam.render(robot.data.qpos.copy(), 0.0)
            assert frame is not None  # no fault: the camera delivers
            ground_z = float(np.median(robot.feet_world()[:, 2])) - 0.01  # foot centre minus ~its radius
            yield frame.rgb, road_truth(robot, w, width, height, ground_z)
    finally:
        cam.close()


def parse_spec(spec: str) -> tuple[str, tuple[float, float] | None]:
    """``WORLD`` or ``WORLD:AZ:EL`` -> (world, sun)."""
    parts = spec.split(":")
    if len(parts) == 3:
        return parts[0], (float(parts[1]), float(parts[2]))
    return spec, None


def main(argv: list[str]) -> int:
    out = Path(argv[0])
    out.mkdir(parents=True, exist_ok=True)
    n = 24
    for spec in argv[1:] or shipped_worlds():
        world, sun = parse_spec(spec)
        stem = Path(world).stem + (f"_sun{sun[0]:g}_{sun[1]:g}" if sun else "")
        for k, (rgb, _) in enumerate(clear_frames(world, n, seed=1, sun=sun)):
            cv2.imwrite(str(out / f"{stem}_{k:02d}.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
