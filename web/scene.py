"""The dashboard's 3D scene (Fig. 5.12a): the terrain map seen from above with its obstacles, the
robot's body and legs (forward kinematics of ``snapshot.joint_angles`` at ``snapshot.pose``) and
its track coloured by the *predicted* terrain class: On blue, Off red, Off_left orange, Off_right
green. The pure helpers (colours, track segments, terrain map, leg segments) are here too."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from control.gait.kinematics import LegGeometry
from server.runtime.interface import RuntimeInterface
from server.runtime.snapshot import TRACK_POINTS, Snapshot

#: Fig. 5.12a colours of the predicted terrain class (RGB 0..255).
TERRAIN_COLOURS: dict[str, tuple[int, int, int]] = {
    "On": (40, 100, 245),
    "Off": (225, 35, 35),
    "Off_left": (255, 150, 0),
    "Off_right": (30, 175, 60),
}

#: Segments of the track node: as many as the runtime keeps cycle-end points.
TRACK_CAPACITY = TRACK_POINTS


def srgb_to_linear(rgb: npt.ArrayLike) -> np.ndarray:
    """sRGB 0..255 -> linear-light 0..255 (IEC 61966-2-1).

    viser's client converts a node's single colour from sRGB but shows per-vertex colours as given
    (linear), which washes (40, 100, 245) out to a pale blue; per-vertex colours go through this.
    """
    c = np.asarray(rgb, dtype=float) / 255.0
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return np.round(lin * 255.0).astype(np.uint8)


def track_segments(track: Any, capacity: int = TRACK_CAPACITY, z: float = 0.03) -> tuple[np.ndarray, np.ndarray]:
    """The track as ``capacity`` line segments (points and per-vertex colours, both (capacity, 2, 3)).

    Segment k joins cycle-end points k and k+1 and takes the colour of the predicted terrain at
    its end (``TERRAIN_COLOURS``, black when unknown); the newest ``capacity`` segments are kept.
    Unused segments collapse onto the last point. The shapes never change, so the dashboard
    updates one node in place: a node removed and re-added under its name, or given arrays of a
    new length, is drawn white by the viser client.
    """
    pts = np.array([[p.x, p.y, z] for p in track], dtype=np.float32).reshape(-1, 3)[-(capacity + 1) :]
    terr = [p.terrain for p in track][-(capacity + 1) :]
    segs = np.zeros((capacity, 2, 3), dtype=np.float32)
    cols = np.zeros((capacity, 2, 3), dtype=np.uint8)
    if len(pts) == 0:
        return segs, cols
    segs[:] = pts[-1]
    n = len(pts) - 1
    if n > 0:
        segs[:n, 0] = pts[:-1]
        segs[:n, 1] = pts[1:]
        rgb = srgb_to_linear(np.array([TERRAIN_COLOURS.get(t, (0, 0, 0)) for t in terr[1:]]))
        cols[:n] = rgb[:, None, :]
    return segs, cols


def yaw_wxyz(yaw: float) -> tuple[float, float, float, float]:
    """The quaternion (w, x, y, z) of a turn by ``yaw`` about +z."""
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


def terrain_map(world: Any, cell: float = 0.05) -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """The world's terrains seen from above as an RGB image (row 0 = largest y) and its bounds."""
    from server.robot.sim.terrains import TERRAINS

    x0, y0, x1, y1 = world.bounds
    xs = np.arange(x0 + cell / 2, x1, cell)
    ys = np.arange(y0 + cell / 2, y1, cell)
    X, Y = np.meshgrid(xs, ys)
    idx = world.terrain_index_at(np.column_stack([X.ravel(), Y.ravel()])).reshape(len(ys), len(xs))
    lut = np.array([TERRAINS[n].rgb for n in world.terrain_names], dtype=float)
    srgb = np.clip(lut, 0, 1) ** (1 / 2.2)  # the albedos are linear
    img = (srgb[idx] * 255).astype(np.uint8)[::-1]
    return np.ascontiguousarray(img), (x0, y0, x0 + cell * len(xs), y0 + cell * len(ys))


def leg_segments(geometry: LegGeometry, q: npt.ArrayLike) -> np.ndarray:
    """The six legs at joint angles ``q`` (18) as line segments (18, 2, 3) in the body frame."""
    q = np.asarray(q, dtype=float).reshape(6, 3)
    segs = []
    for leg in range(6):
        p = geometry.leg_points(leg, q[leg])
        segs.extend([[p[0], p[1]], [p[1], p[2]], [p[2], p[3]]])
    return np.asarray(segs, dtype=np.float32)


def add_world(scene: Any, world: Any) -> np.ndarray:
    """The terrain map and the obstacles of ``world``; returns the map's centre."""
    img, (x0, y0, x1, y1) = terrain_map(world)
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    scene.add_image(
        "/world/terrain",
        img,
        x1 - x0,
        y1 - y0,
        format="png",
        position=(cx, cy, -0.005),
        receive_shadow=True,
        cast_shadow=False,
    )
    for i, ob in enumerate(world.spec.obstacle):
        x, y = ob.position
        sc = ob.scale
        if ob.kind == "tree":
            scene.add_cylinder(
                f"/world/obstacles/{i}/trunk", 0.08 * sc, 1.2 * sc, (110, 75, 45), position=(x, y, 0.6 * sc)
            )
            scene.add_icosphere(
                f"/world/obstacles/{i}/crown",
                0.6 * sc,
                (50, 120, 45),
                position=(x, y, 1.5 * sc),
                flat_shading=True,
                subdivisions=1,
            )
        elif ob.kind == "bush":
            scene.add_icosphere(
                f"/world/obstacles/{i}/bush",
                0.35 * sc,
                (60, 130, 50),
                position=(x, y, 0.25 * sc),
                flat_shading=True,
                subdivisions=1,
            )
        else:
            scene.add_box(
                f"/world/obstacles/{i}/bench",
                (140, 100, 60),
                (1.2 * sc, 0.4 * sc, 0.45 * sc),
                position=(x, y, 0.22 * sc),
                wxyz=yaw_wxyz(math.radians(ob.yaw_deg)),
            )
    return np.array([cx, cy, 0.0])


def chase_camera(pose: tuple[float, float, float]) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """(position, look_at) of a camera behind and left of the robot at ``pose``, looking ahead of it."""
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    return (x - 1.5 * c + 0.5 * s, y - 1.5 * s - 0.5 * c, 0.9), (x + 0.6 * c, y + 0.6 * s, 0.0)


def follow(
    position: npt.ArrayLike, look_at: npt.ArrayLike, moved: tuple[float, float]
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """A viewer's camera carried along by the robot's move (dx, dy) [m]: the view a person chose
    (angle, distance) stays, the robot stays in it."""
    d = np.array([moved[0], moved[1], 0.0])
    return tuple((np.asarray(position, float) + d).tolist()), tuple((np.asarray(look_at, float) + d).tolist())


class Scene:
    """The 3D view: built once on the server's scene, then ``update(snap)`` moves robot, legs, track,
    and, with "Follow the robot" ticked, every viewer's camera with the robot."""

    def __init__(self, server: Any, runtime: RuntimeInterface) -> None:
        self.server = server
        self.rt = runtime
        self.geometry = LegGeometry()
        scene = server.scene
        scene.set_up_direction("+z")
        world = getattr(runtime, "world", None)
        self.world_center = np.zeros(3) if world is None else add_world(scene, world)
        body_h = runtime.settings.gait.body_height_m
        self._robot = scene.add_frame("/robot", show_axes=False, position=(0, 0, body_h))
        scene.add_box("/robot/body", (35, 35, 40), (0.30, 0.17, 0.045))
        scene.add_box("/robot/nose", (245, 200, 0), (0.03, 0.08, 0.05), position=(0.16, 0.0, 0.01))
        self._legs = scene.add_line_segments(
            "/robot/legs", leg_segments(self.geometry, np.tile([0.0, 0.3, 1.4], 6)), (200, 200, 205), thickness=0.014
        )
        self._track = scene.add_line_segments("/track", *track_segments(()), thickness=0.05, visible=False)
        self._track_key: tuple = ()
        scene.add_grid("/grid", width=40, height=40, cell_size=1.0, position=(0, 0, -0.01), visible=world is None)
        server.on_client_connect(self._look_at_robot)
        self._followed: tuple[float, float] | None = None  # the pose the cameras were last carried to
        self._follow = server.gui.add_checkbox("Follow the robot", False, hint="the 3D view's camera moves with it")

        @self._follow.on_update
        def _(ev: Any) -> None:
            self._followed = None
            if self._follow.value:
                for client in server.get_clients().values():
                    self._look_at_robot(client)

    def _look_at_robot(self, client: Any) -> None:
        """A new client's camera: behind and left of the robot, looking ahead of it."""
        snap = self.rt.snapshot()
        position, look_at = chase_camera(snap.pose if snap.pose is not None else (0.0, 0.0, 0.0))
        client.camera.position = position
        client.camera.look_at = look_at
        client.camera.up_direction = (0.0, 0.0, 1.0)

    def _carry_cameras(self, pose: tuple[float, float, float]) -> None:
        if self._followed is not None:
            moved = (pose[0] - self._followed[0], pose[1] - self._followed[1])
            if abs(moved[0]) + abs(moved[1]) < 1e-3:
                return
            for client in self.server.get_clients().values():
                cam = client.camera
                position, look_at = follow(cam.position, cam.look_at, moved)
                with client.atomic():
                    cam.position = position
                    cam.look_at = look_at
        self._followed = (pose[0], pose[1])

    def update(self, snap: Snapshot) -> None:
        """Robot pose and legs in one message, then the track when it has grown."""
        with self.server.atomic():
            if snap.pose is not None:
                x, y, yaw = snap.pose
                self._robot.position = (x, y, self.rt.settings.gait.body_height_m)
                self._robot.wxyz = yaw_wxyz(yaw)
            self._legs.points = leg_segments(self.geometry, snap.joint_angles)
        if self._follow.value and snap.pose is not None:
            self._carry_cameras(snap.pose)
        self._update_track(snap)

    def _update_track(self, snap: Snapshot) -> None:
        tr = snap.track
        key = (len(tr), tr[-1].t if tr else None)
        if key == self._track_key:
            return
        self._track_key = key
        if len(tr) < 2:
            self._track.visible = False
            return
        segs, cols = track_segments(tr)
        with self.server.atomic():
            self._track.points = segs
            self._track.colors = cols
            self._track.visible = True
