"""The README's simulator pictures: ``python -m server.robot.sim.pictures [ARC_M]``.

Writes docs/img/camera_park_curved.png (the front camera, 640x480) and docs/img/robot_in_world.png
(a chase view) with the robot ARC_M metres along park-curved's road (default 1.8), heading along it.
"""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import mujoco
import numpy as np

from server.config.settings import Settings
from server.robot.sim.camera import SimCamera
from server.robot.sim.simulator import SimRobot
from server.robot.sim.world import World, load_world


def point_on_road(world: World, arc_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(position (2,), unit direction (2,)) on the centre line ``arc_m`` from its first point."""
    pl = world.polyline
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pl, axis=0), axis=1))])
    k = int(np.clip(np.searchsorted(cum, arc_m) - 1, 0, len(pl) - 2))
    d = pl[k + 1] - pl[k]
    d = d / np.linalg.norm(d)
    return pl[k] + d * (arc_m - cum[k]), d


def make_pictures(arc_from_start_m: float = 1.8, out: Path = Path("docs/img")) -> None:
    r = SimRobot(load_world("park-curved"), Settings(), seed=0)
    p, d = point_on_road(r.world, arc_from_start_m + 2.0)  # the polyline starts 2 m behind the start
    r.place(p[0], p[1], float(np.rad2deg(np.arctan2(d[1], d[0]))))
    r.advance(0.3)
    cam = SimCamera(r.model, 640, 480, 0)
    try:
        frame = cam.render(*r.state_copy())
        assert frame is not None  # no camera fault set
        cv2.imwrite(str(out / "camera_park_curved.png"), frame.rgb[:, :, ::-1])
        mc = mujoco.MjvCamera()
        mc.type = mujoco.mjtCamera.mjCAMERA_FREE
        mc.lookat[:] = [p[0] + 0.3 * d[0], p[1] + 0.3 * d[1], 0.08]
        mc.distance, mc.elevation = 1.5, -20
        mc.azimuth = float(np.rad2deg(np.arctan2(d[1], d[0])) + 30)
        cv2.imwrite(str(out / "robot_in_world.png"), cam.view(r.state_copy()[0], mc, 960, 600)[:, :, ::-1])
    finally:
        cam.close()


if __name__ == "__main__":
    make_pictures(float(sys.argv[1]) if len(sys.argv) > 1 else 1.8)
