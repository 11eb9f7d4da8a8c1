"""The terrains a simulated world is made of, and how they differ physically.

Terrains differ as the seed's real ones do (§5.2): contact softness (MuJoCo solref/solimp: grass,
gravel and pillows give under a foot, asphalt and wood do not), friction, height relative to the
road (a verge a few centimetres above or below) and roughness (bumps, stones), so that they can be
told apart from servo position errors alone. Colours and textures serve the camera: gravel has the
road's grey (the seed's false positive, §4.1), grass and dirt do not.

Softness is bounded by the foot. A MuJoCo soft contact lets a foot sink until the constraint's
impedance (solimp) and stiffness (solref) carry the leg's share of the ~2 kg robot; the sphere foot
has a radius of 12 mm (scene.FOOT_RADIUS_M), and once a foot sinks deeper than that into a height
field its centre passes below the surface and the contact gives way: the robot sinks through to the
floor and falls over. So the softest terrains are tuned to a static sink of about 8-10 mm and at
most ~11 mm while walking (measured: asphalt, wood 0.1 mm; dirt 0.4 mm; gravel 6 mm; grass 9 mm;
pillows 8 mm, springier, lumpier and 4 cm high), and the width of the solimp ramp is what sets it:
a pillow at solref 0.08 s / solimp (0.1, 0.9, 0.04) sank 60 mm at once and tipped the robot over
(roll -60° within 1.5 s), grass at a 20 mm ramp reached 13 mm while walking. docs/touch.md has the
table.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Terrain:
    name: str
    rgb: tuple[float, float, float]  # albedo, linear 0..1
    rgb2: tuple[float, float, float]  # speckle colour of the texture
    speckle: float  # fraction of speckled texels
    friction: float  # sliding friction coefficient
    solref: tuple[float, float]  # contact time constant [s], damping ratio
    solimp: tuple[float, float, float]  # dmin, dmax, width [m]
    height_m: float  # surface height relative to the road's nominal z = 0
    roughness_m: float  # std of the smooth height noise
    roughness_scale_m: float  # spatial scale of that noise
    stones_per_m2: float = 0.0  # small rigid bumps (dirt, gravel)
    stone_height_m: float = 0.0


TERRAINS: dict[str, Terrain] = {
    t.name: t
    for t in [
        Terrain(
            "asphalt",
            (0.30, 0.30, 0.32),
            (0.42, 0.42, 0.44),
            0.25,
            1.0,
            (0.004, 1.0),
            (0.95, 0.99, 0.001),
            0.0,
            0.0015,
            0.3,
        ),
        Terrain(
            "grass",
            (0.22, 0.42, 0.12),
            (0.34, 0.55, 0.18),
            0.45,
            0.8,
            (0.04, 0.8),
            (0.3, 0.95, 0.016),
            0.012,
            0.006,
            0.12,
        ),
        Terrain(
            "dirt",
            (0.42, 0.30, 0.19),
            (0.52, 0.40, 0.27),
            0.35,
            0.6,
            (0.012, 1.0),
            (0.8, 0.95, 0.005),
            -0.015,
            0.004,
            0.15,
            25.0,
            0.012,
        ),
        Terrain(
            "gravel",
            (0.30, 0.30, 0.32),
            (0.42, 0.42, 0.44),
            0.25,
            0.7,
            (0.03, 0.8),
            (0.4, 0.95, 0.015),
            0.03,
            0.004,
            0.08,
            60.0,
            0.008,
        ),
        Terrain(
            "wood",
            (0.62, 0.47, 0.30),
            (0.70, 0.55, 0.36),
            0.15,
            0.5,
            (0.003, 1.0),
            (0.95, 0.99, 0.001),
            0.0,
            0.0005,
            0.5,
        ),
        Terrain(
            "pillows",
            (0.72, 0.66, 0.78),
            (0.82, 0.78, 0.86),
            0.2,
            0.9,
            (0.04, 0.5),
            (0.2, 0.95, 0.015),
            0.04,
            0.01,
            0.25,
        ),
    ]
}


def terrain(name: str) -> Terrain:
    """The terrain called ``name``; ValueError listing the known ones otherwise."""
    try:
        return TERRAINS[name]
    except KeyError:
        raise ValueError(f"unknown terrain {name!r} (known: {', '.join(TERRAINS)})") from None
