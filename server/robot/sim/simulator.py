"""The simulated PhantomX in a world: physics, AX-12A servos, ground truth, placement.

``SimRobot`` owns the MuJoCo model and data. It is not thread-safe: one thread (the runtime's
gait loop, live or in lockstep) calls ``advance`` and the bus methods. The camera renders from a
copy of the state (``state_copy``) in its own thread (sim/camera.py).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

from control.gait.kinematics import RAD_PER_TICK, LegGeometry
from control.gait.tripod import neutral_stance
from perception.records import LEGS
from server.config.settings import Settings
from server.robot.interfaces import GroundTruth
from server.robot.sim.scene import FOOT_RADIUS_M, SceneOptions, fill_hfields, scene_xml, terrain_grid
from server.robot.sim.servo_model import AX12Params, torque
from server.robot.sim.world import World, generic_class, sub_terrain_label


def _wrap(a: float) -> float:
    return float((a + np.pi) % (2 * np.pi) - np.pi)


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


class SimRobot:
    """A MuJoCo PhantomX Mark II with 18 AX-12A servos walking in ``world``."""

    def __init__(self, world: World, settings: Settings | None = None, seed: int | None = None) -> None:
        self.settings = s = settings or Settings()
        self.world = world
        self.seed = s.sim.seed if seed is None else seed
        self.rng = np.random.default_rng(self.seed)
        self.options = SceneOptions(
            camera_width=s.camera.width,
            camera_height=s.camera.height,
            camera_fovy_deg=s.camera.fovy_deg,
            camera_pitch_deg=s.camera.pitch_deg,
            camera_mast_m=s.camera.mast_m,
            shadow_size=s.sim.shadow_size,
            multisamples=s.sim.multisamples,
            visual_cell_m=s.sim.visual_cell_m,
            timestep_s=s.sim.timestep_s,
            cell_m=s.sim.hfield_cell_m,
            armature=s.servo.armature_kgm2,
            damping=s.servo.damping_nm_s,
            frictionloss=s.servo.frictionloss_nm,
            stall_torque=s.servo.stall_torque_nm,
        )
        self.grid = terrain_grid(world, self.options.cell_m, self.seed)
        self.xml = scene_xml(world, self.grid, self.options)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        fill_hfields(self.model, world, self.grid, self.options, self.seed)
        self.data = mujoco.MjData(self.model)
        self.servo = AX12Params(
            stall_torque_nm=s.servo.stall_torque_nm,
            no_load_speed_rad_s=s.servo.no_load_speed_rpm * 2 * np.pi / 60.0,
            compliance_margin_ticks=s.servo.compliance_margin_ticks,
            compliance_slope_ticks=s.servo.compliance_slope_ticks,
            punch_fraction=s.servo.punch_fraction,
        )
        names = [f"{leg}_{part}" for leg in LEGS for part in ("coxa", "femur", "tibia")]
        self._qadr = np.array([self.model.joint(n).qposadr[0] for n in names])
        self._vadr = np.array([self.model.joint(n).dofadr[0] for n in names])
        self._act = np.array([self.model.actuator(n).id for n in names])
        self._foot_geoms = np.array([self.model.geom(f"{leg}_foot").id for leg in LEGS])
        self._ground_geoms = {self.model.geom(f"ground_{t}").id for t in world.terrain_names}
        self._torso = self.model.body("torso").id
        self.goal_rad = np.zeros(18)
        self.torque_on = np.ones(18, dtype=bool)
        self.last_torque = np.zeros(18)
        self.geometry = LegGeometry()
        self.place(*world.spec.start.pose)

    # -- time and physics ---------------------------------------------------------------------
    @property
    def time(self) -> float:
        return float(self.data.time)

    def advance(self, dt: float) -> None:
        """Step the physics by dt [s] (a whole number of time steps), the servos closing their loops."""
        n = max(1, int(round(dt / self.model.opt.timestep)))
        m, d = self.model, self.data
        for _ in range(n):
            q = d.qpos[self._qadr]
            qd = d.qvel[self._vadr]
            tau = torque(self.goal_rad, q, qd, self.torque_on, self.servo)
            d.ctrl[self._act] = tau
            mujoco.mj_step(m, d)
        self.last_torque = tau

    # -- servos, in joint order (the bus maps IDs) ----------------------------------------------
    def set_goal_ticks(self, joints: np.ndarray, ticks: np.ndarray) -> None:
        t = np.clip(np.rint(np.asarray(ticks, dtype=float)), 0, 1023)
        self.goal_rad[np.asarray(joints)] = (t - 512.0) * RAD_PER_TICK

    def present_ticks(self, joints: np.ndarray) -> np.ndarray:
        """Present positions [ticks, int]: quantised to 0.29° with read noise."""
        joints = np.asarray(joints)
        q = self.data.qpos[self._qadr[joints]]
        noise = self.rng.normal(0.0, self.settings.sim.position_noise_ticks, len(joints))
        return np.clip(np.rint(512.0 + q / RAD_PER_TICK + noise), 0, 1023).astype(int)

    def load_ticks(self, joints: np.ndarray) -> np.ndarray:
        """Present load as the AX-12A reports it: -1023..1023, the drive's share of full torque."""
        tau = self.last_torque[np.asarray(joints)]
        return np.rint(np.clip(tau / self.servo.stall_torque_nm, -1, 1) * 1023).astype(int)

    def set_torque(self, enabled: bool, joints: np.ndarray | None = None) -> None:
        idx = slice(None) if joints is None else np.asarray(joints)
        self.torque_on[idx] = enabled
        if enabled:  # as the real servo: torque on holds where it is
            self.goal_rad[idx] = self.data.qpos[self._qadr[idx]]

    def joint_angles(self) -> np.ndarray:
        return self.data.qpos[self._qadr].copy()

    # -- placement -------------------------------------------------------------------------------
    def place(
        self, x: float, y: float, heading_deg: float, height_m: float | None = None, *, keep_time: bool = False
    ) -> None:
        """Put the robot standing at (x, y) with a heading, at rest (for tests and the wizard).

        The physics clock restarts at 0 unless ``keep_time``. A running runtime (live or in lockstep)
        steps the physics up to its own time, so it must keep time: after a placement at 0 it would
        replay all that time standing, in one blocking call (issue 17: a frozen service)."""
        if not self.world.contains(x, y, inset=0.3):
            raise ValueError(f"pose ({x}, {y}) is off the map {np.round(self.world.bounds, 2).tolist()}")

        g = self.settings.gait
        feet = neutral_stance(self.settings.gait.params(), self.geometry)
        q = self.geometry.ik(feet)
        d = self.data
        t = d.time
        mujoco.mj_resetData(self.model, d)
        if keep_time:
            d.time = t
        yaw = np.deg2rad(heading_deg)
        c, s = np.cos(yaw), np.sin(yaw)
        world_feet = np.array([[x + c * f[0] - s * f[1], y + s * f[0] + c * f[1]] for f in feet])
        ground = max(self.ground_height(world_feet))
        z = ground + (height_m if height_m is not None else g.body_height_m) + FOOT_RADIUS_M + 0.002
        d.qpos[0:3] = [x, y, z]
        d.qpos[3:7] = _yaw_quat(yaw)
        d.qpos[self._qadr] = q
        self.goal_rad[:] = q
        self.torque_on[:] = True
        mujoco.mj_forward(self.model, d)

    def push(self, yaw_deg: float) -> None:
        """Turn the robot about its vertical axis by yaw_deg, as by hand (the seed's §5.4 pushes);
        the physics clock goes on."""
        x, y, heading = self.pose()
        d = self.data
        q = d.qpos[self._qadr].copy()
        z = d.qpos[2]
        self.place(x, y, np.rad2deg(heading) + yaw_deg, keep_time=True)
        d.qpos[2] = z
        d.qpos[self._qadr] = q
        self.goal_rad[:] = q
        mujoco.mj_forward(self.model, d)

    def ground_height(self, xy: np.ndarray) -> np.ndarray:
        """Surface height [m] under points (n, 2), from the terrain grid (nearest cell)."""
        xy = np.atleast_2d(xy)
        g = self.grid
        c = self.options.cell_m
        j = np.clip(np.rint((xy[:, 0] - g.x[0]) / c).astype(int), 0, len(g.x) - 1)
        i = np.clip(np.rint((xy[:, 1] - g.y[0]) / c).astype(int), 0, len(g.y) - 1)
        return g.height[i, j]

    # -- state and ground truth --------------------------------------------------------------
    def pose(self) -> tuple[float, float, float]:
        """(x [m], y [m], heading [rad]) of the body."""
        d = self.data
        w, qx, qy, qz = d.qpos[3:7]
        yaw = np.arctan2(2 * (w * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
        return float(d.qpos[0]), float(d.qpos[1]), float(yaw)

    def roll_pitch(self) -> tuple[float, float]:
        w, x, y, z = self.data.qpos[3:7]
        roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1, 1))
        return float(roll), float(pitch)

    def bad_acceleration_resets(self) -> int:
        """MuJoCo's count of states it reset for bad accelerations (mjWARN_BADQACC) since the last reset of the data."""
        return int(self.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number)

    def state_finite(self) -> bool:
        """Is every position and velocity of the state finite?"""
        return bool(np.isfinite(self.data.qpos).all() and np.isfinite(self.data.qvel).all())

    def feet_world(self) -> np.ndarray:
        return self.data.geom_xpos[self._foot_geoms].copy()

    def foot_contacts(self) -> np.ndarray:
        d = self.data
        out = np.zeros(6, dtype=bool)
        foot_index = {g: i for i, g in enumerate(self._foot_geoms)}
        for k in range(d.ncon):
            c = d.contact[k]
            for a, b in ((c.geom1, c.geom2), (c.geom2, c.geom1)):
                if a in foot_index and b in self._ground_geoms:
                    out[foot_index[a]] = True
        return out

    def ground_truth(self) -> GroundTruth:
        feet = self.feet_world()
        names = self.world.terrain_at(feet[:, :2])
        on_road = self.world.is_road(names)
        x, y, heading = self.pose()
        lateral, _, road_heading = self.world.road_frame(np.array([[x, y]]))
        roll, pitch = self.roll_pitch()
        left = max(set(names[:3]), key=names[:3].count)
        right = max(set(names[3:]), key=names[3:].count)
        return GroundTruth(
            t=self.time,
            pose=(x, y, heading),
            roll=roll,
            pitch=pitch,
            feet=feet,
            foot_terrain=tuple(names),
            on_road=on_road,
            contact=self.foot_contacts(),
            terrain_class=generic_class(on_road),
            sub_terrain=sub_terrain_label(left, right),
            lateral_m=float(lateral[0]),
            heading_error=_wrap(heading - float(road_heading[0])),
        )

    def state_copy(self) -> tuple[np.ndarray, float]:
        """(qpos, time): enough for another thread to render this instant."""
        return self.data.qpos.copy(), self.time
