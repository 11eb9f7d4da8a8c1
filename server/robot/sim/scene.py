"""The MuJoCo scene: the PhantomX Mark II model and a world's terrain, obstacles, sun and sky.

The robot: a ~0.95 kg body (plates, electronics, battery) and six coxa-femur-tibia legs of the
Mk II geometry (control.gait.kinematics), 0.17 kg each with their servos, so ~2 kg in all. Each
joint is driven by a torque motor whose torque the AX-12A model (servo_model.py) computes every
physics step, so "present - goal" under load comes from the physics. Joint armature, viscous
damping and dry friction stand for the 254:1 gearbox.

The terrain: one MuJoCo height field per terrain type, each carrying that terrain's contact
softness and friction, and each raised only where its terrain is (elsewhere sunk 20 cm below):
so a foot touches grass where the world has grass, asphalt where it has asphalt. Each mask is
dilated by one cell so that two neighbouring terrains overlap at their border instead of leaving
a crack, which moves a border by at most one cell (``hfield_cell_m``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from control.gait.kinematics import COXA_M, FEMUR_M, JOINT_LIMITS, MOUNTS, TIBIA_M
from perception.records import LEGS
from server.robot.sim.terrains import TERRAINS
from server.robot.sim.world import World

BODY_MASS_KG = 0.95
COXA_MASS_KG = 0.06
FEMUR_MASS_KG = 0.075
TIBIA_MASS_KG = 0.035
FOOT_RADIUS_M = 0.012
HFIELD_FLOOR_M = -0.20
HFIELD_ELEV_M = 0.35

# Contact bits: robot geoms collide with the world, never with each other.
ROBOT_BITS = 'contype="2" conaffinity="1"'
WORLD_BITS = 'contype="1" conaffinity="2"'


@dataclass(frozen=True)
class SceneOptions:
    camera_width: int = 320
    camera_height: int = 240
    camera_fovy_deg: float = 60.0
    camera_pitch_deg: float = 15.0
    camera_mast_m: float = 0.2
    shadow_size: int = 1024
    multisamples: int = 0
    visual_cell_m: float = 0.24
    timestep_s: float = 0.002
    cell_m: float = 0.02
    armature: float = 0.0012
    damping: float = 0.02
    frictionloss: float = 0.03
    stall_torque: float = 1.5


@dataclass
class TerrainGrid:
    """The world sampled on the height-field grid: x (ncol,), y (nrow,), terrain index and height."""

    x: np.ndarray
    y: np.ndarray
    index: np.ndarray  # (nrow, ncol) int
    height: np.ndarray  # (nrow, ncol) surface height of the terrain that is there [m]
    per_terrain: dict[str, np.ndarray]  # name -> (nrow, ncol) heights of that terrain's field [m]


def terrain_grid(world: World, cell: float, seed: int) -> TerrainGrid:
    """Sample the world's terrains and heights (noise, stones) on a grid of ``cell`` metres."""
    x0, y0, x1, y1 = world.bounds
    ncol = int(np.ceil((x1 - x0) / cell)) + 1
    nrow = int(np.ceil((y1 - y0) / cell)) + 1
    x = x0 + cell * np.arange(ncol)
    y = y0 + cell * np.arange(nrow)
    X, Y = np.meshgrid(x, y)
    index = world.terrain_index_at(np.column_stack([X.ravel(), Y.ravel()])).reshape(nrow, ncol)
    rng = np.random.default_rng(seed)
    per: dict[str, np.ndarray] = {}
    height = np.zeros((nrow, ncol))
    for k, name in enumerate(world.terrain_names):
        t = TERRAINS[name]
        noise = ndimage.gaussian_filter(rng.standard_normal((nrow, ncol)), sigma=max(t.roughness_scale_m / cell, 0.5))
        noise *= t.roughness_m / max(noise.std(), 1e-12)
        h = t.height_m + noise
        if t.stones_per_m2 > 0:
            area = (x1 - x0) * (y1 - y0)
            n = rng.poisson(t.stones_per_m2 * area)
            stones = np.zeros((nrow, ncol))
            r = rng.integers(0, nrow, n), rng.integers(0, ncol, n)
            stones[r] = rng.uniform(0.5, 1.0, n) * t.stone_height_m
            stones = ndimage.grey_dilation(stones, size=(2, 2))
            h = h + ndimage.gaussian_filter(stones, sigma=0.6) * 2.0
        mask = index == k
        height = np.where(mask, h, height)
        grown = ndimage.binary_dilation(mask, iterations=1)
        per[name] = np.where(grown, h, HFIELD_FLOOR_M)
    return TerrainGrid(x, y, index, height, per)


def _fmt(v) -> str:
    return " ".join(f"{float(a):.6g}" for a in np.atleast_1d(v))


def _robot_xml(o: SceneOptions, sun: str = "") -> str:
    legs = []
    for i, name in enumerate(LEGS):
        x, y, phi = MOUNTS[i]
        lo, hi = np.rad2deg(JOINT_LIMITS[:, 0]), np.rad2deg(JOINT_LIMITS[:, 1])
        legs.append(
            f"""
      <body name="{name}_coxa" pos="{x:.4f} {y:.4f} 0" euler="0 0 {np.rad2deg(phi):.3f}">
        <joint name="{name}_coxa" axis="0 0 1" range="{lo[0]:.1f} {hi[0]:.1f}"/>
        <geom type="box" size="0.02 0.016 0.019" pos="0.008 0 0" mass="{COXA_MASS_KG * 0.6}" rgba="0.12 0.12 0.13 1" contype="0" conaffinity="0"/>
        <geom type="capsule" fromto="0 0 0 {COXA_M} 0 0" size="0.008" mass="{COXA_MASS_KG * 0.4}" rgba="0.75 0.75 0.78 1" contype="0" conaffinity="0"/>
        <body name="{name}_femur" pos="{COXA_M} 0 0">
          <joint name="{name}_femur" axis="0 -1 0" range="{lo[1]:.1f} {hi[1]:.1f}"/>
          <geom type="capsule" fromto="0 0 0 {FEMUR_M} 0 0" size="0.011" mass="{FEMUR_MASS_KG}" rgba="0.15 0.15 0.16 1" contype="0" conaffinity="0"/>
          <body name="{name}_tibia" pos="{FEMUR_M} 0 0">
            <joint name="{name}_tibia" axis="0 1 0" range="{lo[2]:.1f} {hi[2]:.1f}"/>
            <geom type="capsule" fromto="0 0 0 {TIBIA_M - FOOT_RADIUS_M} 0 0" size="0.008" mass="{TIBIA_MASS_KG}" rgba="0.8 0.8 0.82 1" {ROBOT_BITS}/>
            <geom name="{name}_foot" type="sphere" pos="{TIBIA_M} 0 0" size="{FOOT_RADIUS_M}" mass="0.005" rgba="0.1 0.1 0.1 1" friction="0.1 0.005 0.0001" {ROBOT_BITS}/>
            <site name="{name}_foot" pos="{TIBIA_M} 0 0" size="{FOOT_RADIUS_M + 0.004}"/>
          </body>
        </body>
      </body>"""
        )
    p = np.deg2rad(o.camera_pitch_deg)
    cam = (
        f'<geom type="cylinder" fromto="0.11 0 0.02 0.11 0 {o.camera_mast_m:.3f}" size="0.006" mass="0.0001" rgba="0.1 0.1 0.1 1" contype="0" conaffinity="0"/>'
        f'<geom type="box" size="0.015 0.03 0.015" pos="0.125 0 {o.camera_mast_m:.3f}" mass="0.0001" rgba="0.05 0.05 0.05 1" contype="0" conaffinity="0"/>'
        f'<camera name="front" pos="0.142 0 {o.camera_mast_m:.3f}" xyaxes="0 -1 0 {np.sin(p):.5f} 0 {np.cos(p):.5f}" fovy="{o.camera_fovy_deg}"/>'
    )
    return f"""
    <body name="torso" pos="0 0 0.2">
      <freejoint name="root"/>
      <geom name="torso" type="box" size="0.125 0.07 0.02" mass="{BODY_MASS_KG}" rgba="0.2 0.2 0.22 1" {ROBOT_BITS}/>
      <geom type="box" size="0.09 0.05 0.012" pos="0 0 0.03" mass="0.0001" rgba="0.55 0.1 0.1 1" contype="0" conaffinity="0"/>
      <geom type="box" size="0.012 0.025 0.015" pos="0.14 0 0.035" mass="0.0001" rgba="0.05 0.05 0.05 1" contype="0" conaffinity="0"/>
      <site name="imu" pos="0 0 0"/>
      {sun}
      {cam}
      {"".join(legs)}
    </body>"""


def _obstacle_xml(world: World) -> str:
    out = []
    for k, ob in enumerate(world.spec.obstacle):
        x, y = ob.position
        s = ob.scale
        if ob.kind == "tree":
            out.append(
                f"""
    <body name="obstacle{k}" pos="{x} {y} 0">
      <geom type="cylinder" size="{0.09 * s} {0.9 * s}" pos="0 0 {0.9 * s}" rgba="0.35 0.25 0.15 1" {WORLD_BITS}/>
      <geom type="ellipsoid" size="{1.0 * s} {1.0 * s} {0.8 * s}" pos="0 0 {2.2 * s}" rgba="0.12 0.3 0.1 1" contype="0" conaffinity="0"/>
      <geom type="ellipsoid" size="{0.6 * s} {0.6 * s} {0.5 * s}" pos="{0.5 * s} {0.3 * s} {1.7 * s}" rgba="0.14 0.33 0.11 1" contype="0" conaffinity="0"/>
    </body>"""
            )
        elif ob.kind == "bush":
            out.append(
                f"""
    <body name="obstacle{k}" pos="{x} {y} 0">
      <geom type="ellipsoid" size="{0.55 * s} {0.45 * s} {0.4 * s}" pos="0 0 {0.3 * s}" rgba="0.13 0.32 0.1 1" contype="0" conaffinity="0"/>
    </body>"""
            )
        else:  # bench
            out.append(
                f"""
    <body name="obstacle{k}" pos="{x} {y} 0" euler="0 0 {ob.yaw_deg}">
      <geom type="box" size="{0.75 * s} {0.22 * s} 0.025" pos="0 0 {0.45 * s}" rgba="0.5 0.33 0.18 1" {WORLD_BITS}/>
      <geom type="box" size="{0.75 * s} 0.02 {0.2 * s}" pos="0 {0.22 * s} {0.7 * s}" rgba="0.5 0.33 0.18 1" {WORLD_BITS}/>
      <geom type="box" size="0.03 {0.2 * s} {0.22 * s}" pos="{-0.65 * s} 0 {0.22 * s}" rgba="0.2 0.2 0.2 1" {WORLD_BITS}/>
      <geom type="box" size="0.03 {0.2 * s} {0.22 * s}" pos="{0.65 * s} 0 {0.22 * s}" rgba="0.2 0.2 0.2 1" {WORLD_BITS}/>
    </body>"""
            )
    return "".join(out)


def scene_xml(world: World, grid: TerrainGrid, o: SceneOptions) -> str:
    """The MJCF of robot + world. Height-field data are filled in after compiling (``fill_hfields``)."""
    nrow, ncol = len(grid.y), len(grid.x)
    rx = 0.5 * (grid.x[-1] - grid.x[0])
    ry = 0.5 * (grid.y[-1] - grid.y[0])
    cx = 0.5 * (grid.x[-1] + grid.x[0])
    cy = 0.5 * (grid.y[-1] + grid.y[0])
    assets, geoms = [], []
    for name in world.terrain_names:
        t = TERRAINS[name]
        assets.append(
            f'<hfield name="hf_{name}" nrow="{nrow}" ncol="{ncol}" size="{rx:.4f} {ry:.4f} {HFIELD_ELEV_M} 0.05"/>'
        )
        geoms.append(
            f'<geom name="ground_{name}" type="hfield" hfield="hf_{name}" pos="{cx:.4f} {cy:.4f} {HFIELD_FLOOR_M}" group="3" rgba="0.5 0.5 0.5 1" '
            f'friction="{t.friction} 0.005 0.0001" solref="{_fmt(t.solref)}" solimp="{_fmt(t.solimp)}" priority="1" {WORLD_BITS}/>'
        )
    # What the camera sees: one coarse height field of all terrains, textured with their colours
    # at the grid's resolution (rendering the fine collision fields would cost ~10x the time).
    vn, vc = _visual_shape(grid, o)
    vrx = 0.5 * o.cell_m * _visual_step(o) * (vc - 1)
    vry = 0.5 * o.cell_m * _visual_step(o) * (vn - 1)
    assets.append(
        f'<hfield name="hf_visual" nrow="{vn}" ncol="{vc}" size="{vrx:.4f} {vry:.4f} {HFIELD_ELEV_M} 0.01"/>'
        f'<texture name="tex_ground" type="2d" builtin="flat" width="{ncol}" height="{nrow}" rgb1="1 1 1"/>'
        f'<material name="mat_ground" texture="tex_ground" texrepeat="1 1" specular="0.05" shininess="0.1"/>'
    )
    geoms.append(
        f'<geom name="ground_visual" type="hfield" hfield="hf_visual" pos="{grid.x[0] + vrx:.4f} {grid.y[0] + vry:.4f} {HFIELD_FLOOR_M}" '
        f'material="mat_ground" contype="0" conaffinity="0"/>'
    )
    sun = world.spec.sun
    az, el = np.deg2rad(sun.azimuth_deg), np.deg2rad(sun.elevation_deg)
    to_sun = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    light_dir = -to_sun
    light_pos = 6.0 * to_sun
    # The sun follows the robot (a light in the torso, tracking its subtree's centre of mass, its
    # direction fixed in the world): a directional light's shadow map covers a box of half-size
    # shadowclip * extent around the light's axis, so the shadows the camera sees are sharp. In the
    # world body, "trackcom" would track the whole model's centre of mass, metres away from the robot.
    sun_xml = (
        f'<light name="sun" mode="trackcom" directional="true" castshadow="true" pos="{_fmt(light_pos)}" dir="{_fmt(light_dir)}" '
        f'diffuse="1.0 0.88 0.70" specular="0.15 0.15 0.15" ambient="0 0 0"/>'
    )
    offw, offh = max(1280, o.camera_width), max(960, o.camera_height)  # room for SimCamera.view pictures
    extent = max(rx, ry) * 2
    shadowclip = min(1.0, 6.0 / extent)
    return f"""<mujoco model="phantomx_{world.name}">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="{o.timestep_s}" integrator="implicitfast" cone="pyramidal"/>
  <visual>
    <global offwidth="{offw}" offheight="{offh}"/>
    <quality shadowsize="{o.shadow_size}" offsamples="{o.multisamples}"/>
    <headlight ambient="0.30 0.34 0.46" diffuse="0 0 0" specular="0 0 0"/>
    <map shadowclip="{shadowclip:.4f}" znear="0.0003" zfar="60"/>
  </visual>
  <statistic extent="{extent:.2f}" center="{cx:.2f} {cy:.2f} 0"/>
  <default>
    <joint armature="{o.armature}" damping="{o.damping}" frictionloss="{o.frictionloss}"/>
    <motor ctrlrange="-{o.stall_torque} {o.stall_torque}" ctrllimited="true"/>
  </default>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.50 0.66 0.92" rgb2="0.88 0.92 1.0" width="256" height="256"/>
    {"".join(assets)}
  </asset>
  <worldbody>
    {"".join(geoms)}
    {_obstacle_xml(world)}
    {_robot_xml(o, sun_xml)}
  </worldbody>
  <actuator>
    {"".join(f'<motor name="{leg}_{part}" joint="{leg}_{part}"/>' for leg in LEGS for part in ("coxa", "femur", "tibia"))}
  </actuator>
  <sensor>
    {"".join(f'<touch name="{leg}_touch" site="{leg}_foot"/>' for leg in LEGS)}
  </sensor>
</mujoco>"""


def _visual_step(o: SceneOptions) -> int:
    return max(1, int(round(o.visual_cell_m / o.cell_m)))


def _visual_shape(grid: TerrainGrid, o: SceneOptions) -> tuple[int, int]:
    k = _visual_step(o)
    return len(grid.y[::k]), len(grid.x[::k])


def ground_texture(world: World, grid: TerrainGrid, seed: int) -> np.ndarray:
    """RGB uint8 (nrow, ncol) image of the ground: each terrain's colour with its speckle."""
    rng = np.random.default_rng(seed + 7)
    base = np.array([TERRAINS[n].rgb for n in world.terrain_names])[grid.index]
    alt = np.array([TERRAINS[n].rgb2 for n in world.terrain_names])[grid.index]
    speckle = np.array([TERRAINS[n].speckle for n in world.terrain_names])[grid.index]
    mix = (rng.random(grid.index.shape) < speckle)[..., None]
    img = np.where(mix, alt, base) * rng.normal(1.0, 0.04, grid.index.shape)[..., None]
    return (np.clip(img, 0, 1) * 255).astype(np.uint8)


def fill_hfields(model, world: World, grid: TerrainGrid, o: SceneOptions, seed: int = 0) -> None:
    """Write the terrain heights into the compiled model's height fields (normalised 0..1),
    and the ground's colours into its texture (before a Renderer is made)."""
    k = _visual_step(o)
    hid = model.hfield("hf_visual").id
    adr, n = model.hfield_adr[hid], model.hfield_nrow[hid] * model.hfield_ncol[hid]
    model.hfield_data[adr : adr + n] = np.clip((grid.height[::k, ::k] - HFIELD_FLOOR_M) / HFIELD_ELEV_M, 0, 1).ravel()
    tid = model.texture("tex_ground").id
    tadr = model.tex_adr[tid]
    img = ground_texture(world, grid, seed)[::-1]  # texture rows run from +y down to -y
    model.tex_data[tadr : tadr + img.size] = img.ravel()
    for name in world.terrain_names:
        hid = model.hfield(f"hf_{name}").id
        adr = model.hfield_adr[hid]
        nrow, ncol = model.hfield_nrow[hid], model.hfield_ncol[hid]
        data = (grid.per_terrain[name] - HFIELD_FLOOR_M) / HFIELD_ELEV_M
        model.hfield_data[adr : adr + nrow * ncol] = np.clip(data, 0.0, 1.0).ravel()
