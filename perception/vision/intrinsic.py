"""Intrinsic (illumination-invariant) image and its angle θ by minimum entropy (§3.2, §4.3.2).

Under a narrow-band sensor, Lambertian surfaces and Planckian light (Eq. 3.1-3.4), the
log-chromaticity of a surface moves along a fixed direction **e** as the light's temperature T
changes (Eq. 3.5-3.6). With the geometric mean R_M = (R_r R_g R_b)^(1/3) as divisor (Eq. 3.7) the
log-chromaticity is

    ρ_k = log(R_k / R_M),  k = r, g, b                                     (Eq. 3.8)

projected onto the plane orthogonal to (1, 1, 1) by

    χ = U ρ,   U = [[1/√2, -1/√2, 0], [1/√6, 1/√6, -2/√6]]                  (Eq. 3.9, 4.10)

and the grey-scale invariant image is

    I = χ1 cos θ + χ2 sin θ                                                (Eq. 3.10, 4.11)

Channel order is **R, G, B** (the first row of U is r - g): a BGR image from OpenCV must be converted
first, or θ comes out for a mirrored U.

Because each row of U sums to zero, U ρ = U log R: the geometric mean cancels and
I = Σ_k w_k log R_k with w = Uᵀ (cos θ, sin θ). That is what makes the invariant a sum of three
256-entry lookup tables (``invariant_lut``).

Pixel values are scaled to (0, 1] as in Alg. 4.1; a channel of value 0 counts as 1/255 (log 0 is
undefined; 1 is the smallest level the sensor reports).

θ is the angle whose invariant image has the least Shannon entropy (Alg. 4.2): for every integer
θ in 0..180° the invariant is computed, the 5 % darkest and 5 % brightest pixels are discarded
(the text of §4.3.2 and Finlayson et al. [13]; the listing of Alg. 4.2 cuts at 5 %/95 % of the
value range instead), the histogram of the inliers gets Scott's bin width h = 3.5 σ n^(-1/3)
(Eq. 4.12) and H = -Σ p log2 p (Eq. 4.13). The entropy is invariant to an affine rescaling of the
invariant, so whether it is first scaled to 0..255 (Alg. 4.1 line 13) does not matter as long as it
is not rounded.
"""

from __future__ import annotations

from typing import Iterable, Sequence

import cv2
import numpy as np

from perception.vision.image import check_rgb

U = np.array(
    [[1 / np.sqrt(2), -1 / np.sqrt(2), 0.0], [1 / np.sqrt(6), 1 / np.sqrt(6), -2 / np.sqrt(6)]]
)  # Eq. 4.10
TAIL = 0.05  # fraction of the darkest and of the brightest pixels cut before the entropy (Alg. 4.2)
SCOTT = 3.5  # Scott's rule constant (Eq. 4.12; Alg. 4.2 writes 3.49)
ANGLES = np.arange(0, 181, dtype=np.float64)  # candidate θ [deg] (Alg. 4.2)

_LOG = np.log(np.maximum(np.arange(256), 1) / 255.0)  # log of a channel scaled to (0, 1]


def log_chromaticity(rgb: np.ndarray) -> np.ndarray:
    """ρ = log(R_k / R_M) of Eq. 3.7-3.8, float64 (H, W, 3); the three components sum to 0."""
    lr = _LOG[check_rgb(rgb)]
    return lr - lr.mean(axis=-1, keepdims=True)


def chi(rgb: np.ndarray) -> np.ndarray:
    """χ = U ρ of Eq. 3.9 / 4.10, float64 (H, W, 2)."""
    return log_chromaticity(rgb) @ U.T


def invariant_weights(theta_deg: float) -> np.ndarray:
    """w = Uᵀ (cos θ, sin θ): the invariant is I = Σ_k w_k log R_k (Eq. 4.11 with U ρ = U log R)."""
    t = np.deg2rad(theta_deg)
    return U.T @ np.array([np.cos(t), np.sin(t)])


def invariant(rgb: np.ndarray, theta_deg: float) -> np.ndarray:
    """Invariant image I = χ1 cos θ + χ2 sin θ (Eq. 4.11), float64 (H, W); the reference version."""
    c = chi(rgb)
    t = np.deg2rad(theta_deg)
    return c[..., 0] * np.cos(t) + c[..., 1] * np.sin(t)


def invariant_lut(theta_deg: float) -> np.ndarray:
    """Lookup table (256, 1, 3) float32 with entry [v, 0, k] = w_k log(v / 255), for ``invariant_fast``."""
    w = invariant_weights(theta_deg)
    return np.ascontiguousarray((_LOG[:, None] * w[None, :]).reshape(256, 1, 3).astype(np.float32))


_SUM3 = np.ones((1, 3), dtype=np.float32)


def invariant_fast(rgb: np.ndarray, lut: np.ndarray) -> np.ndarray:
    """Invariant image (Eq. 4.11) as float32 (H, W) by three table look-ups and a sum (cv2)."""
    return cv2.transform(cv2.LUT(rgb, lut), _SUM3)


# --- θ calibration (Alg. 4.2) -------------------------------------------------------------------


def entropy(values: np.ndarray, tail: float = TAIL) -> float:
    """Shannon entropy [bit] of ``values`` after the tail cut, with Scott's bin width (Eq. 4.12-4.13).

    The reference version, exact: sort, drop floor(tail·n) values at each end, bins of width
    h = 3.5 σ n^(-1/3) starting at the smallest inlier. 0 when the inliers are constant.
    """
    x = np.sort(np.asarray(values, dtype=np.float64).ravel())
    k = int(np.floor(tail * x.size))
    x = x[k : x.size - k]
    n = x.size
    if n < 2:
        return 0.0
    sigma = x.std()
    if sigma <= 0:
        return 0.0
    h = SCOTT * sigma * n ** (-1.0 / 3.0)
    counts = np.bincount(np.floor((x - x[0]) / h).astype(np.int64))
    p = counts[counts > 0] / n
    return float(-(p * np.log2(p)).sum())


def chi_dithered(rgb: np.ndarray, seed: int | None = 0) -> np.ndarray:
    """χ = U log R (Eq. 3.9) of the dequantised image, float32 (H, W, 2); ``seed=None``: no dither.

    Dequantisation (hexroad's addition to Alg. 4.2): an 8-bit value v stands for any value in
    [v - ½, v + ½]; it is taken as v + u, u ~ U(-½, ½) drawn from a generator seeded with ``seed``
    (deterministic), floored at ½. Without it, at the angles where one weight w_k vanishes (0°,
    60°, 120°, 180°) the invariant depends on the ratio of two 8-bit channels only, grey pixels
    pile up on identical values and the entropy shows spurious dips: on the shared road photos the
    minimum then falls on exactly 0° or 120° whatever the scene.
    """
    rgb = check_rgb(rgb)
    if seed is None:
        return chi_fast(rgb)
    rng = np.random.default_rng(seed)
    x = rgb.astype(np.float32) + rng.random(rgb.shape, dtype=np.float32) - np.float32(0.5)
    np.maximum(x, np.float32(0.5), out=x)
    x *= np.float32(1 / 255.0)
    return cv2.transform(np.log(x), _U32)


def entropy_curve_exact(
    images: Sequence[np.ndarray], angles: np.ndarray = ANGLES, seed: int | None = 0
) -> np.ndarray:
    """Entropy [bit] of the invariant of all ``images`` pooled, per angle: the exact reference (slow)."""
    chis = np.concatenate([chi_dithered(im, seed).reshape(-1, 2).astype(np.float64) for im in images])
    t = np.deg2rad(np.asarray(angles, dtype=np.float64))
    return np.array([entropy(chis[:, 0] * np.cos(a) + chis[:, 1] * np.sin(a)) for a in t])


LEVELS = 16384  # quantisation of the invariant for the fast entropy (see entropy_curve)
_MIN_H = 8.0  # Scott's bin must span at least this many levels, else zoom in
_ZOOMS = 3
_LOG3 = np.ascontiguousarray(np.repeat(_LOG.astype(np.float32)[:, None, None], 3, axis=2))
_U32 = U.astype(np.float32)


def chi_fast(rgb: np.ndarray) -> np.ndarray:
    """χ = U log R (= U ρ, Eq. 3.9) as float32 (H, W, 2), by a log lookup table and cv2.transform."""
    return cv2.transform(cv2.LUT(check_rgb(rgb), _LOG3), _U32)


def _hull(pts: np.ndarray) -> np.ndarray:
    """Vertices (M, 2) float64 of the convex hull of ``pts`` (N, 2) float32.

    Akl-Toussaint: the points extreme in 8 directions span an octagon; points strictly inside it
    cannot be hull vertices, the rest go to cv2.convexHull.
    """
    a = np.deg2rad(np.arange(0, 360, 45))
    d = np.stack([np.cos(a), np.sin(a)], axis=1).astype(np.float32)
    ext = pts[np.argmax(pts @ d.T, axis=0)].astype(np.float64)  # counter-clockwise
    e0, e1 = ext, np.roll(ext, -1, axis=0)
    normal = np.stack([-(e1[:, 1] - e0[:, 1]), e1[:, 0] - e0[:, 0]], axis=1)  # inward, CCW polygon
    keep = np.linalg.norm(normal, axis=1) > 0
    normal, off = normal[keep], -(normal[keep] * e0[keep]).sum(axis=1)
    if len(normal) >= 3:
        inside = ((pts @ normal.T.astype(np.float32)) + off.astype(np.float32) > 1e-6).all(axis=1)
        cand = np.concatenate([pts[~inside], ext.astype(np.float32)])
    else:
        cand = pts
    return cv2.convexHull(np.ascontiguousarray(cand, dtype=np.float32)).reshape(-1, 2).astype(np.float64)


def entropy_curve(
    images: Sequence[np.ndarray] | np.ndarray,
    angles: np.ndarray = ANGLES,
    levels: int = LEVELS,
    seed: int | None = 0,
) -> np.ndarray:
    """Entropy [bit] of the invariant of all ``images`` pooled, per angle (Alg. 4.2), fast.

    Same definition as ``entropy_curve_exact`` with one declared approximation: for each angle the
    invariant is rounded to one of ``levels`` (16384) levels spanning its exact [min, max] (found
    from the convex hull of χ); when Scott's bin then spans fewer than 8 levels (outliers stretch
    the range), the levels are spread again over the inlier range only, up to 3 times, so that a
    level is always <= 1/8 of a Scott bin;
    the tail cut, σ and the Scott histogram are then computed from the level histogram by
    cumulative sums, the boundary level of each tail being split so that exactly floor(0.05·n)
    pixels are cut. Every pixel counts: nothing is subsampled. On the road photographs the curve
    agrees with the exact one to ~1e-3 bit (tests/perception/vision/test_intrinsic.py).
    """
    if isinstance(images, np.ndarray):
        images = [images]
    chis = [chi_dithered(im, seed) for im in images]
    c1 = np.ascontiguousarray(np.concatenate([c[..., 0].reshape(-1) for c in chis]))[None, :]
    c2 = np.ascontiguousarray(np.concatenate([c[..., 1].reshape(-1) for c in chis]))[None, :]
    n_all = c1.shape[1]
    k = int(np.floor(TAIL * n_all))
    n = n_all - 2 * k
    out = np.zeros(len(angles))
    if n < 2:
        return out
    hull = _hull(np.concatenate([c.reshape(-1, 2) for c in chis]))
    lv = np.arange(levels, dtype=np.float64)
    for i, a in enumerate(np.deg2rad(np.asarray(angles, dtype=np.float64))):
        ca, sa = float(np.cos(a)), float(np.sin(a))
        proj = hull @ (ca, sa)
        mn, mx = float(proj.min()), float(proj.max())
        if mx - mn <= 1e-9:
            continue
        for zoom in range(_ZOOMS + 1):
            s = (levels - 1) / (mx - mn)
            q = cv2.addWeighted(c1, ca * s, c2, sa * s, -mn * s, dtype=cv2.CV_16U)
            hist = cv2.calcHist([q], [0], None, [levels], [0, levels]).ravel()
            e, lo, hi, h = _entropy_from_levels(hist, lv, k, n, _MIN_H if zoom < _ZOOMS else 0.0)
            if e == e:  # not NaN: fine enough
                break
            # zoom in on the inlier levels; values outside saturate at levels 0 / L-1 and stay in the tails
            mn, mx = mn + (lo - 1) / s, mn + (hi + 1) / s
        out[i] = e
    return out


def _entropy_from_levels(
    hist: np.ndarray, levels: np.ndarray, k: int, n: int, min_h: float = 0.0
) -> tuple[float, int, int, float]:
    """Alg. 4.2 on a histogram over integer levels: cut k counts at each end, Scott bins, entropy.

    F(l) = number of inliers on levels < l = clip(C(l-1) - k, 0, n), with C the cumulative
    histogram; a Scott bin [j h, (j+1) h) (h in levels, from the first inlier level) holds
    F(ceil((j+1) h)) - F(ceil(j h)) inliers. Returns (H, first inlier level, last inlier level, h);
    H is NaN when h < ``min_h`` (the levels are too coarse: the caller zooms in).
    """
    cum = np.cumsum(hist, dtype=np.float64)
    total = cum[-1]
    lo = int(np.searchsorted(cum, k, side="right"))  # first level with an inlier
    hi = int(np.searchsorted(cum, total - k, side="left"))  # last level with an inlier
    if hi <= lo:
        return 0.0, lo, hi, np.inf
    f = np.clip(cum[lo - 1 : hi + 1] - k if lo > 0 else np.concatenate([[0.0], cum[: hi + 1]]) - k, 0, n)
    w = np.diff(f)  # inlier count per level lo..hi
    lv = levels[: hi - lo + 1]
    mean = (w @ lv) / n
    var = (w @ lv**2) / n - mean**2
    if var <= 1e-12:
        return 0.0, lo, hi, np.inf
    h = SCOTT * np.sqrt(var) * n ** (-1.0 / 3.0)  # in levels
    if h < min_h:
        return float("nan"), lo, hi, h
    nb = int(np.floor((hi - lo) / h)) + 1
    edges = np.minimum(np.ceil(np.arange(nb + 1) * h - 1e-9).astype(np.int64), hi - lo + 1)
    edges[-1] = hi - lo + 1
    counts = np.diff(f[edges])
    p = counts[counts > 0] / n
    return float(-(p * np.log2(p)).sum()), lo, hi, h


def calibrate_theta(
    images: Iterable[np.ndarray] | np.ndarray, angles: np.ndarray = ANGLES, seed: int | None = 0
) -> tuple[float, np.ndarray]:
    """θ [deg] minimising the invariant's entropy over ``angles`` (Alg. 4.2), and the entropy curve.

    ``images``: one RGB image or several of one camera, pooled (§3.2: [1] estimates θ from a set
    of images). Ties go to the smallest angle. All-constant input gives entropy 0 everywhere.
    ``seed``: the dequantisation dither (``chi_dithered``); None for the plain algorithm.
    """
    if isinstance(images, np.ndarray):
        images = [images]
    imgs = [check_rgb(im) for im in images]
    if not imgs:
        raise ValueError("calibrate_theta: no image given")
    curve = entropy_curve(imgs, angles, seed=seed)
    return float(np.asarray(angles)[int(np.argmin(curve))]), curve
