"""Stations of a world: where the robot is put down to walk one terrain or border (§5.2, Table 5.1).

The table of stations and their lateral bands is in server/terrain/collect.py's docstring; the
learning wizard (server/learning/session.py) places the simulated robot with them too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Front (and rear) feet's and middle feet's lateral distance from the body axis in the neutral
#: stance [m] (control.gait.kinematics: mount + stance radius along the mount yaw).
FRONT_HALF_SPAN_M = 0.061 + 0.15 * np.sin(np.deg2rad(45.0))  # 0.167
MIDDLE_HALF_SPAN_M = 0.103 + 0.15  # 0.253

STATIONS: tuple[str, ...] = ("road", "left", "right", "left_off", "right_off")
#: Border crossings at an angle: what the closed loop walks when it drifts off the road or escapes
#: back onto it (collect.py's docstring). Not among the default stations.
CROSSINGS: tuple[str, ...] = ("left_cross", "right_cross")
#: The crossing's heading to the road's direction [deg] (a drift off at a bend, an escape's turn).
CROSS_HEADING_DEG = (15.0, 45.0)
#: Every station :func:`draw_station` knows.
KNOWN_STATIONS: tuple[str, ...] = STATIONS + CROSSINGS


def check_stations(stations: tuple[str, ...] | list[str]) -> tuple[str, ...]:
    """The stations as a tuple; ValueError naming the unknown ones (or none given)."""
    picked = tuple(stations)
    unknown = sorted(set(picked) - set(KNOWN_STATIONS))
    if not picked or unknown:
        raise ValueError(
            f"stations: unknown {', '.join(unknown) or '(none given)'} (known: {', '.join(KNOWN_STATIONS)})"
        )
    return picked


@dataclass(frozen=True)
class Station:
    """Where to put the robot: arc length along the road [m], lateral offset (left +) [m], heading
    relative to the road [deg]."""

    name: str
    arc_m: float
    lateral_m: float
    heading_deg: float


def road_point(world, arc_m: float) -> tuple[float, float, float]:
    """(x, y, heading [rad]) of the road's centre line at arc length ``arc_m``."""
    p = world.polyline
    seg = np.diff(p, axis=0)
    length = np.linalg.norm(seg, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(length)])
    k = int(np.clip(np.searchsorted(cum, arc_m, side="right") - 1, 0, len(seg) - 1))
    u = seg[k] / length[k]
    xy = p[k] + u * (arc_m - cum[k])
    return float(xy[0]), float(xy[1]), float(np.arctan2(u[1], u[0]))


def station_pose(world, st: Station) -> tuple[float, float, float]:
    """World pose (x, y, heading_deg) of a station."""
    x, y, h = road_point(world, st.arc_m)
    nx, ny = -np.sin(h), np.cos(h)  # left normal
    return x + st.lateral_m * nx, y + st.lateral_m * ny, float(np.rad2deg(h) + st.heading_deg)


def draw_station(world, name: str, rng: np.random.Generator, walk_m: float) -> Station:
    """A random station of kind ``name`` (see the module docstring for the bands)."""
    hw = world.half_width
    margin = 0.06  # feet swing, heading and drift
    lo_arc, hi_arc = 1.0, world.length_m - 1.0 - walk_m
    if hi_arc <= lo_arc:
        raise ValueError(f"world {world.name}: road too short ({world.length_m:.1f} m) to collect on")
    arc = float(rng.uniform(lo_arc, hi_arc))
    if name == "road":
        band = max(hw - MIDDLE_HALF_SPAN_M - margin, 0.0)
        return Station(name, arc, float(rng.uniform(-band, band)), float(rng.uniform(-10, 10)))
    if name in ("left", "right"):
        sign = 1.0 if name == "left" else -1.0
        lat = hw + MIDDLE_HALF_SPAN_M + margin + float(rng.uniform(0.0, 0.35))
        return Station(name, arc, sign * lat, float(rng.uniform(-10, 10)))
    if name in ("left_off", "right_off"):
        sign = 1.0 if name == "left_off" else -1.0
        lat = hw + float(rng.uniform(-0.09, 0.09))
        return Station(name, arc, sign * lat, float(rng.uniform(-6, 6)))
    if name in CROSSINGS:
        # Half walk out over the border (from just inside the road), half back onto the road (from
        # just outside it), at 15-45° to the road: the episode's cycles go On -> border -> Off or back.
        sign = 1.0 if name == "left_cross" else -1.0
        outward = bool(rng.random() < 0.5)
        lat = hw + (float(rng.uniform(-0.35, 0.1)) if outward else float(rng.uniform(-0.1, 0.35)))
        angle = float(rng.uniform(*CROSS_HEADING_DEG))
        return Station(name, arc, sign * lat, sign * angle if outward else -sign * angle)
    raise ValueError(f"unknown station {name!r} (known: {', '.join(KNOWN_STATIONS)})")
