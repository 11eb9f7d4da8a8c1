"""Simulated worlds, read from TOML files: a road polyline, its verges, patches and obstacles.

A world file (see docs/worlds.md; the shipped ones are in ``server/robot/sim/worlds/``)::

    [world]
    name = "park-straight"
    description = "A straight asphalt road, grass on the left, dirt on the right."
    margin_m = 3.0                  # ground modelled this far around the road

    [road]
    terrain = "asphalt"
    width_m = 1.0
    points = [[-2.0, 0.0], [16.0, 0.0]]   # polyline [m], >= 2 points
    smooth = 0                      # Chaikin corner-cutting passes, for curves

    [verge]
    left = "grass"                  # terrain on the road's left (seen along the polyline)
    right = "dirt"

    [[patch]]                       # optional: a disc of another terrain (not on the road)
    terrain = "dirt"
    center = [4.0, 1.5]
    radius_m = 0.6

    [[obstacle]]                    # tree | bush | bench; they cast shadows
    kind = "tree"
    position = [3.0, 1.4]
    scale = 1.0

    [start]
    pose = [0.0, 0.0, 0.0]          # x [m], y [m], heading [deg]

    [sun]
    azimuth_deg = 200.0             # direction the light comes from, CCW from +x
    elevation_deg = 35.0

Ground truth: ``terrain_at`` tells the terrain under any point, ``road_frame`` the lateral offset
and road heading at a point, ``generic_class`` the seed's class On, Off, Off_left, Off_right
(Eq. 4.1) of a set of feet.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from server.robot.sim.terrains import TERRAINS, Terrain

WORLDS_DIR = Path(__file__).parent / "worlds"

TerrainName = str


class WorldError(ValueError):
    """A world file that cannot be used; the message names the file and the field."""


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _known_terrain(v: str) -> str:
    if v not in TERRAINS:
        raise ValueError(f"unknown terrain {v!r} (known: {', '.join(TERRAINS)})")
    return v


class WorldInfo(_Model):
    name: str = "world"
    description: str = ""
    margin_m: float = Field(3.0, gt=0, le=20)


class Road(_Model):
    terrain: str = "asphalt"
    width_m: float = Field(1.0, gt=0)
    points: list[tuple[float, float]]
    smooth: int = Field(0, ge=0, le=8)

    _t = field_validator("terrain")(_known_terrain)

    @field_validator("points")
    @classmethod
    def _points(cls, v: list[tuple[float, float]]) -> list[tuple[float, float]]:
        if len(v) < 2:
            raise ValueError(f"a road needs at least 2 points, got {len(v)}")
        p = np.asarray(v, dtype=float)
        if not np.all(np.isfinite(p)):
            raise ValueError("points must be finite numbers")
        if np.any(np.linalg.norm(np.diff(p, axis=0), axis=1) < 1e-6):
            raise ValueError("two consecutive points coincide")
        return v


class Verge(_Model):
    left: str = "grass"
    right: str = "grass"

    _l = field_validator("left")(_known_terrain)
    _r = field_validator("right")(_known_terrain)


class Patch(_Model):
    terrain: str
    center: tuple[float, float]
    radius_m: float = Field(gt=0)

    _t = field_validator("terrain")(_known_terrain)


class Obstacle(_Model):
    kind: Literal["tree", "bush", "bench"]
    position: tuple[float, float]
    scale: float = Field(1.0, gt=0, le=5)
    yaw_deg: float = 0.0


class Start(_Model):
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)


class Sun(_Model):
    azimuth_deg: float = 200.0
    elevation_deg: float = Field(35.0, gt=0, le=90)


class WorldSpec(_Model):
    world: WorldInfo = WorldInfo()
    road: Road
    verge: Verge = Verge()
    patch: list[Patch] = []
    obstacle: list[Obstacle] = []
    start: Start = Start()
    sun: Sun = Sun()


def _chaikin(p: np.ndarray, passes: int) -> np.ndarray:
    for _ in range(passes):
        q = 0.75 * p[:-1] + 0.25 * p[1:]
        r = 0.25 * p[:-1] + 0.75 * p[1:]
        p = np.vstack([p[:1], np.column_stack([q, r]).reshape(-1, 2), p[-1:]])
    return p


class World:
    """A parsed world: geometry queries for ground truth and for building the MuJoCo scene."""

    def __init__(self, spec: WorldSpec, source: str = "<memory>") -> None:
        self.spec = spec
        self.source = source
        self.name = spec.world.name
        self.polyline = _chaikin(np.asarray(spec.road.points, dtype=float), spec.road.smooth)
        self.half_width = 0.5 * spec.road.width_m
        seg = np.diff(self.polyline, axis=0)
        self._seg = seg
        self._seg_len = np.linalg.norm(seg, axis=1)
        self._seg_dir = seg / self._seg_len[:, None]
        self._cum = np.concatenate([[0.0], np.cumsum(self._seg_len)])
        self.road_terrain = spec.road.terrain
        names = [spec.road.terrain, spec.verge.left, spec.verge.right] + [p.terrain for p in spec.patch]
        self.terrain_names: list[str] = list(dict.fromkeys(names))
        m = spec.world.margin_m
        lo = self.polyline.min(axis=0) - m
        hi = self.polyline.max(axis=0) + m
        self.bounds = (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))
        x, y, _ = spec.start.pose
        if not self.contains(x, y):
            raise WorldError(f"{source}: start.pose: ({x}, {y}) is off the map {np.round(self.bounds, 2).tolist()}")

    @property
    def length_m(self) -> float:
        return float(self._cum[-1])

    def contains(self, x: float, y: float, inset: float = 0.0) -> bool:
        x0, y0, x1, y1 = self.bounds
        return x0 + inset <= x <= x1 - inset and y0 + inset <= y <= y1 - inset

    def road_frame(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For points (n, 2): signed lateral offset from the centre line [m] (left positive),
        arc length along the road [m], and the road heading there [rad]."""
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        a = self.polyline[:-1]
        d = xy[:, None, :] - a[None, :, :]  # (n, s, 2)
        s = np.clip(np.einsum("nsk,sk->ns", d, self._seg_dir), 0.0, self._seg_len[None, :])
        foot = a[None] + s[..., None] * self._seg_dir[None]
        dist = np.linalg.norm(xy[:, None, :] - foot, axis=2)
        k = np.argmin(dist, axis=1)
        idx = np.arange(len(xy))
        dk = d[idx, k]
        dirk = self._seg_dir[k]
        cross = dirk[:, 0] * dk[:, 1] - dirk[:, 1] * dk[:, 0]
        lateral = np.where(cross >= 0, 1.0, -1.0) * dist[idx, k]
        arc = self._cum[k] + s[idx, k]
        heading = np.arctan2(dirk[:, 1], dirk[:, 0])
        return lateral, arc, heading

    def terrain_index_at(self, xy: np.ndarray) -> np.ndarray:
        """Index into ``terrain_names`` of the terrain under each point (n, 2)."""
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        out = np.empty(len(xy), dtype=np.int16)
        for start in range(0, len(xy), 20000):
            chunk = xy[start : start + 20000]
            lateral, _, _ = self.road_frame(chunk)
            idx = np.where(
                lateral > 0,
                self.terrain_names.index(self.spec.verge.left),
                self.terrain_names.index(self.spec.verge.right),
            )
            for p in self.spec.patch:
                inside = np.linalg.norm(chunk - np.asarray(p.center), axis=1) <= p.radius_m
                idx = np.where(inside, self.terrain_names.index(p.terrain), idx)
            on_road = np.abs(lateral) <= self.half_width
            idx = np.where(on_road, self.terrain_names.index(self.road_terrain), idx)
            out[start : start + 20000] = idx
        return out

    def terrain_at(self, xy: np.ndarray) -> list[str]:
        """Terrain name under each point (n, 2)."""
        return [self.terrain_names[i] for i in self.terrain_index_at(xy)]

    def is_road(self, names: list[str]) -> np.ndarray:
        return np.array([n == self.road_terrain for n in names])

    def terrain(self, name: str) -> Terrain:
        return TERRAINS[name]


def generic_class(on_road: np.ndarray) -> str:
    """The seed's terrain class (Eq. 4.1) from which feet (LF, LM, LR, RF, RM, RR) are on the road.

    On: all feet on the road; Off: none; Off_left: some left feet off, all right feet on;
    Off_right: the mirror; feet off on both sides but not all: Off.
    """
    on_road = np.asarray(on_road, dtype=bool)
    if on_road.all():
        return "On"
    if not on_road.any():
        return "Off"
    left_off = not on_road[:3].all()
    right_off = not on_road[3:].all()
    if left_off and not right_off:
        return "Off_left"
    if right_off and not left_off:
        return "Off_right"
    return "Off"


def sub_terrain_label(left: str, right: str) -> str:
    """Sub-terrain label of Table 5.1: one name when both sides agree, else "<left>-<right>"."""
    return left if left == right else f"{left}-{right}"


def read_toml(name_or_path: str | Path, shipped: Path, what: str, error: type[ValueError]) -> tuple[dict, Path]:
    """A shipped file by name (its stem in ``shipped``) or a TOML file by path, parsed; ``error``
    names the file (and what is wrong) when it is unknown, unreadable or malformed."""
    path = Path(name_or_path)
    if not path.suffix and not path.exists():
        path = shipped / f"{name_or_path}.toml"
        if not path.exists():
            known = ", ".join(sorted(p.stem for p in shipped.glob("*.toml")))
            raise error(f"unknown {what} {str(name_or_path)!r} (shipped: {known}; or give a .toml path)")
    try:
        return tomllib.loads(path.read_text()), path
    except OSError as e:
        raise error(f"{path}: cannot read {what} file: {e.strerror}") from None
    except UnicodeDecodeError as e:
        raise error(f"{path}: malformed TOML: not UTF-8 text (byte {e.start})") from None
    except tomllib.TOMLDecodeError as e:
        raise error(f"{path}: malformed TOML: {e}") from None
    except ValueError as e:  # a path the OS cannot take, e.g. with a NUL byte
        raise error(f"{str(path)!r}: cannot read {what} file: {e}") from None


def load_world(name_or_path: str | Path) -> World:
    """A shipped world by name (its file stem) or a world TOML file by path."""
    data, path = read_toml(name_or_path, WORLDS_DIR, "world", WorldError)
    return world_from_dict(data, str(path))


def world_from_dict(data: dict, source: str = "<memory>") -> World:
    """Validate a world given as a dict (as parsed from TOML); WorldError names the field."""
    try:
        spec = WorldSpec.model_validate({k: v for k, v in data.items() if k != "scenario" and k != "event"})
    except ValidationError as e:
        err = e.errors()[0]
        field = ".".join(str(p) for p in err["loc"]) or "(top level)"
        msg = err["msg"].removeprefix("Value error, ")
        raise WorldError(f"{source}: {field}: {msg}") from None
    return World(spec, source)


def shipped_worlds() -> list[str]:
    return sorted(p.stem for p in WORLDS_DIR.glob("*.toml"))
