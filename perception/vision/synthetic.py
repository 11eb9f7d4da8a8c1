"""A synthetic road scene under two Planckian illuminants, rendered by the model of §3.2.

Narrow-band sensor (Eq. 3.2) at wavelengths λ = (610, 540, 450) nm for (R, G, B), Wien's
approximation of Planck's law (Eq. 3.3): a pixel of surface reflectance S lit by light of
temperature T and intensity I with Lambertian shading σ records

    R_k = σ I k1 λ_k^-5 exp(-k2 / (T λ_k)) S(λ_k) q_k                      (Eq. 3.4)

so its log-chromaticity moves along e_k = -k2/λ_k as 1/T changes (Eq. 3.5-3.6). The invariant
direction is the one orthogonal to χ_e = U(e - mean(e)) (Eq. 3.9), which gives the true θ
(``true_theta_deg``). The scene: a grey road up the middle on a green verge, sunlit (T = 5500 K),
with a tree's shadow lit by blue skylight (T = 12000 K, a fifth of the intensity) across road and
verge. Used by the tests (θ within 3° of the truth) and by ``hexroad bench vision``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception.vision.intrinsic import U

K2 = 1.4388e-2  # second radiation constant c2 = hc/k [m·K] (Eq. 3.3)
LAMBDA = np.array([610e-9, 540e-9, 450e-9])  # narrow-band sensor wavelengths [m], R, G, B
Q = np.array([1.0, 1.0, 1.0])  # sensor gains q_k
ROAD = np.array([0.30, 0.28, 0.26])  # reflectance of asphalt at λ_k
VERGE = np.array([0.10, 0.30, 0.06])  # grass


def wien(T: float) -> np.ndarray:
    """Relative spectral power λ^-5 exp(-k2/(Tλ)) at the sensor wavelengths (Eq. 3.3, k1 = 1)."""
    return LAMBDA**-5.0 * np.exp(-K2 / (T * LAMBDA))


def true_theta_deg() -> float:
    """θ in [0, 180) of Eq. 4.11 that makes the invariant independent of T for this sensor."""
    e = -K2 / LAMBDA
    chi_e = U @ (e - e.mean())
    return float(np.rad2deg(np.arctan2(chi_e[1], chi_e[0]) + np.pi / 2) % 180.0)


@dataclass(frozen=True)
class Scene:
    rgb: np.ndarray  # uint8 (H, W, 3), RGB
    road: np.ndarray  # bool (H, W): road pixels
    shadow: np.ndarray  # bool (H, W): pixels in the tree's shadow


def render(
    width: int = 640,
    height: int = 480,
    seed: int = 0,
    t_sun: float = 5500.0,
    t_sky: float = 12000.0,
    shadow_intensity: float = 0.2,
    texture: float = 0.04,
    noise: float = 1.0,
) -> Scene:
    """Render the scene; ``texture``: relative std of reflectance per pixel, ``noise``: sensor std [8-bit levels]."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:height, 0:width].astype(np.float64)
    # road: a band narrowing towards the horizon, slightly curved
    centre = width * (0.5 + 0.08 * ((height - y) / height) ** 2)
    half = width * (0.10 + 0.22 * y / height)
    road = np.abs(x - centre) < half
    # tree shadow: a blob of overlapping discs across the road, lower left to middle
    shadow = np.zeros_like(road)
    for cx, cy, r in [(0.35, 0.75, 0.16), (0.50, 0.70, 0.13), (0.62, 0.80, 0.10), (0.45, 0.88, 0.12)]:
        shadow |= (x - cx * width) ** 2 + (y - cy * height) ** 2 < (r * width) ** 2
    refl = np.where(road[..., None], ROAD, VERGE)
    refl = refl * np.exp(texture * rng.standard_normal((height, width, 1)))  # brightness texture
    refl = refl * np.exp(0.5 * texture * rng.standard_normal((height, width, 3)))  # slight colour texture
    light = np.where(
        shadow[..., None], shadow_intensity * wien(t_sky) / wien(t_sky).max(), wien(t_sun) / wien(t_sun).max()
    )
    sigma = 0.85 + 0.15 * rng.random((height, width, 1))  # Lambertian shading
    raw = sigma * light * refl * Q
    scale = 230.0 / np.percentile(raw, 99.5)
    img = raw * scale + noise * rng.standard_normal(raw.shape)
    rgb = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    return Scene(rgb=rgb, road=road, shadow=shadow)
