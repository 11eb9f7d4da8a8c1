"""Make docs/img/camera_park_curved.png and docs/img/robot_in_world.png: python -m server.robot.sim.pictures [ARC_M]."""
import sys, numpy as np, mujoco, cv2
from server.config import Settings
from server.robot.sim.world import load_world
from server.robot.sim.simulator import SimRobot
from server.robot.sim.camera import SimCamera
x = float(sys.argv[1]) if len(sys.argv) > 1 else 1.8
s = Settings()
r = SimRobot(load_world("park-curved"), s, seed=0)
# place on the road centre line at arc position x, heading along the road
import numpy as np
w = r.world
pl = w.polyline; cum = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(pl, axis=0), axis=1))])
k = np.searchsorted(cum, x + 2.0) - 1
d = (pl[k+1]-pl[k]); d /= np.linalg.norm(d); p = pl[k] + d * (x + 2.0 - cum[k])
r.place(p[0], p[1], np.rad2deg(np.arctan2(d[1], d[0])))
r.advance(0.3)
cam = SimCamera(r.model, 640, 480, 0)
f = cam.render(*r.state_copy())
cv2.imwrite("docs/img/camera_park_curved.png", f.rgb[:, :, ::-1])
mc = mujoco.MjvCamera(); mc.type = mujoco.mjtCamera.mjCAMERA_FREE
mc.lookat[:] = [p[0] + 0.3 * d[0], p[1] + 0.3 * d[1], 0.08]; mc.distance = 1.5; mc.azimuth = np.rad2deg(np.arctan2(d[1], d[0])) + 30; mc.elevation = -20
img = cam.view(r.state_copy()[0], mc, 960, 600)
cv2.imwrite("docs/img/robot_in_world.png", img[:, :, ::-1])
cam.close()
print(p, f.rgb.shape)
