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

from collections.abc import Iterable, Sequence

import cv2
import numpy as np

from perception.vision.image import check_rgb

U = np.array([[1 / np.sqrt(2), -1 / np.sqrt(2), 0.0], [1 / np.sqrt(6), 1 / np.sqrt(6), -2 / np.sqrt(6)]])  # Eq. 4.10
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


# --- the second shadow invariant (hexroad) ----------------------------------------------------


def shadow_direction(theta_deg: float, ratio: float) -> np.ndarray:
    """Unit vector d in log-RGB space along which a surface moves from skylight (shade) to sunlight.

    Its chromatic part is the illuminant direction **e** of Eq. 3.6, orthogonal to the invariant's
    (θ + 90°, signed so that sunlight is the warmer side, r + g - 2b growing), its achromatic part
    ``ratio`` times as long along (1, 1, 1)/√3: a shadow is that much darker than it is bluer.
    """
    t = np.deg2rad(theta_deg + 90.0)
    e = U.T @ np.array([np.cos(t), np.sin(t)])
    if e @ np.array([1.0, 1.0, -2.0]) < 0:
        e = -e
    d = e + ratio * np.ones(3) / np.sqrt(3.0)
    return d / np.linalg.norm(d)


def shadow_pair_weights(theta_deg: float, ratio: float) -> np.ndarray:
    """(2, 3) weights of the two shadow invariants (I, J) on log R (Eq. 4.11 and its complement).

    I = w_I · log R is Eq. 4.11 (w_I = Uᵀ (cos θ, sin θ), orthogonal to (1, 1, 1) and to e).
    J = w_J · log R with w_J = d × w_I / |d × w_I|: orthogonal to the shadow direction d
    (``shadow_direction``) and to w_I. Log-RGB space is 3-D, so the directions orthogonal to d
    form a plane: I and J span it. Where the sun is blocked a pixel moves along d, so neither I nor
    J changes; I also ignores exposure, J does not — it is the surface's brightness with the
    shadow taken out, which tells brown dirt from grey asphalt where I cannot (their
    chromaticities differ along e, the direction I throws away). Signed so that J grows with
    brightness (w_J sums to > 0).
    """
    w_i = invariant_weights(theta_deg)
    w_j = np.cross(shadow_direction(theta_deg, ratio), w_i)
    w_j /= np.linalg.norm(w_j)
    if w_j.sum() < 0:
        w_j = -w_j
    return np.stack([w_i, w_j])


PAIR_SCALE = 2048.0  # shadow_pair_fast's fixed point: units of 1/2048 of a natural log (|I|, |J| < 9.6 fit int16)


def shadow_pair_fast(rgb: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """(I, J, 0) of ``shadow_pair_weights`` times ``PAIR_SCALE``, int16 (H, W, 3): one log lookup
    table and one cv2.transform, in fixed point (rounding: ±0.5/2048 per channel's log, ~1e-3 of I).

    The third channel is zero: OpenCV's 3-to-3 transform takes 0.3 ms at 640x480, its 3-to-2 1.4 ms;
    int16 halves the transform and the band test of float32 (0.17 + 0.25 ms against 0.29 + 0.52).
    """
    w = np.zeros((3, 3), np.float32)
    w[:2] = weights
    return cv2.transform(cv2.LUT(rgb, _LOG3_S16), w)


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


def entropy_curve_exact(images: Sequence[np.ndarray], angles: np.ndarray = ANGLES, seed: int | None = 0) -> np.ndarray:
    """Entropy [bit] of the invariant of all ``images`` pooled, per angle: the exact reference (slow)."""
    chis = np.concatenate([chi_dithered(im, seed).reshape(-1, 2).astype(np.float64) for im in images])
    t = np.deg2rad(np.asarray(angles, dtype=np.float64))
    return np.array([entropy(chis[:, 0] * np.cos(a) + chis[:, 1] * np.sin(a)) for a in t])


LEVELS = 4096  # quantisation of the invariant for the fast entropy (see entropy_curve)
_MIN_H = 16.0  # Scott's bin must span at least this many levels, else that angle is redone finer
_STRIDE = 127  # every 127th pixel (prime: not aligned with image rows) estimates the level range
_LOG3 = np.ascontiguousarray(np.repeat(_LOG.astype(np.float32)[:, None, None], 3, axis=2))
_U32 = U.astype(np.float32)
_LOG3_S16 = np.round(_LOG3 * PAIR_SCALE).astype(np.int16)


def chi_fast(rgb: np.ndarray) -> np.ndarray:
    """χ = U log R (= U ρ, Eq. 3.9) as float32 (H, W, 2), by a log lookup table and cv2.transform."""
    return cv2.transform(cv2.LUT(check_rgb(rgb), _LOG3), _U32)


def entropy_curve(
    images: Sequence[np.ndarray] | np.ndarray,
    angles: np.ndarray = ANGLES,
    levels: int = LEVELS,
    seed: int | None = 0,
) -> np.ndarray:
    """Entropy [bit] of the invariant of all ``images`` pooled, per angle (Alg. 4.2), fast.

    Same definition as ``entropy_curve_exact`` with one declared approximation: for each angle the
    invariant is rounded to one of ``levels`` (4096) levels, so that a level is at most 1/16 of a
    Scott bin. Every pixel counts in every histogram: nothing is subsampled. Steps:

    1. the level range of every angle at once: the χ of every 127th pixel times the (2, A) matrix
       of directions (cos θ, sin θ), and per angle its 2.5 % and 97.5 % values (np.partition)
       widened by a tenth of their distance on each side: the 5 % tails cut by Alg. 4.2 reach
       beyond it, the inliers do not;
    2. per angle, all pixels projected and rounded to the levels (cv2.addWeighted to uint16, values
       outside the range saturating at the end levels) and counted (cv2.calcHist): (A, L) counts;
    3. all angles at once on the (A, L) counts: cumulative sums, the tail cut of exactly
       floor(0.05·n) pixels at each end (the boundary level split), the inliers' σ, Scott's h;
       then per angle the Scott histogram from the cumulative counts and H.

    An angle whose cut reaches a saturated end level (the estimated range was too narrow) or whose
    Scott bin spans fewer than 16 levels is redone over its exact inlier range (found from the first
    pass) until neither holds, so the result never depends on the estimate. On the road
    photographs the curve agrees with the exact one to ~1e-3 bit (tests/perception/vision/test_intrinsic.py).
    """
    if isinstance(images, np.ndarray):
        images = [images]
    chis = np.concatenate([chi_dithered(im, seed).reshape(-1, 2) for im in images])
    c1 = np.ascontiguousarray(chis[:, 0])[None, :]
    c2 = np.ascontiguousarray(chis[:, 1])[None, :]
    n_all = chis.shape[0]
    k = int(np.floor(TAIL * n_all))
    n = n_all - 2 * k
    t = np.deg2rad(np.asarray(angles, dtype=np.float64))
    out = np.zeros(len(t))
    if n < 2 or len(t) == 0:
        return out
    cos, sin = np.cos(t), np.sin(t)
    # 1. level range per angle from a strided sample: one matrix product, one partition
    sample = chis[::_STRIDE] if n_all >= 40 * _STRIDE else chis
    proj = np.stack([cos, sin]).T.astype(np.float32) @ sample.T  # (A, m), one row per angle
    m = proj.shape[1]
    i_lo, i_hi = int(0.025 * (m - 1)), int(np.ceil(0.975 * (m - 1)))
    part = np.partition(proj, (i_lo, i_hi), axis=1)
    q_lo, q_hi = part[:, i_lo].astype(np.float64), part[:, i_hi].astype(np.float64)
    span = np.maximum(q_hi - q_lo, 1e-6)
    mn, mx = q_lo - 0.1 * span, q_hi + 0.1 * span
    # 2. one histogram per angle over all pixels
    hists = _level_hists(c1, c2, cos, sin, mn, mx, levels)
    # 3. all angles at once
    e, lo, hi, h = _entropy_from_levels(hists, k, n)
    redo = (lo <= 0) | (hi >= levels - 1) | (h < _MIN_H)
    redo &= h > 0  # constant inliers: H = 0 whatever the range
    out[:] = e
    for _ in range(8):  # zoom in: each pass spreads the levels over the inlier range only
        idx = np.flatnonzero(redo)
        if idx.size == 0:
            break
        s = (levels - 1) / (mx[idx] - mn[idx])
        mn2 = mn[idx] + (lo[idx] - 1) / s
        mx2 = mn[idx] + (hi[idx] + 1) / s
        whole = (lo[idx] <= 0) | (hi[idx] >= levels - 1)  # saturated: the whole exact range first
        if whole.any():
            ext = proj_range(c1, c2, cos[idx[whole]], sin[idx[whole]])
            mn2[whole], mx2[whole] = ext
        mn[idx], mx[idx] = mn2, mx2
        hh = _level_hists(c1, c2, cos[idx], sin[idx], mn2, mx2, levels)
        e2, lo2, hi2, h2 = _entropy_from_levels(hh, k, n)
        out[idx], lo[idx], hi[idx], h[idx] = e2, lo2, hi2, h2
        redo[:] = False
        redo[idx] = (((lo2 <= 0) | (hi2 >= levels - 1)) & ~whole) | (h2 < _MIN_H)
        redo[idx] &= h2 > 0
    return out


def proj_range(c1: np.ndarray, c2: np.ndarray, cos: np.ndarray, sin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact min and max of c1 cos θ + c2 sin θ per angle (float64 arrays), padded by a relative 1e-6."""
    lo, hi = np.empty(len(cos)), np.empty(len(cos))
    for i, (ca, sa) in enumerate(zip(cos, sin)):
        v = cv2.addWeighted(c1, float(ca), c2, float(sa), 0.0)
        a, b, _, _ = cv2.minMaxLoc(v)
        pad = 1e-6 * max(b - a, 1e-9)
        lo[i], hi[i] = a - pad, b + pad
    return lo, hi


def _level_hists(
    c1: np.ndarray, c2: np.ndarray, cos: np.ndarray, sin: np.ndarray, mn: np.ndarray, mx: np.ndarray, levels: int
) -> np.ndarray:
    """(A, levels) float64 counts of round((c1 cos θ + c2 sin θ - mn) · (levels-1)/(mx - mn)), saturated."""
    out = np.empty((len(cos), levels))
    total = c1.shape[1]
    for i in range(len(cos)):
        sc = (levels - 1) / (mx[i] - mn[i])
        q = cv2.addWeighted(c1, float(cos[i] * sc), c2, float(sin[i] * sc), float(-mn[i] * sc), dtype=cv2.CV_16U)
        out[i] = cv2.calcHist([q], [0], None, [levels], [0, levels]).ravel()
        out[i, -1] += total - out[i].sum()  # calcHist leaves out the levels above the range: they saturate
    return out


def _entropy_from_levels(hists: np.ndarray, k: int, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Alg. 4.2 on histograms over integer levels, one row per angle: cut k at each end, Scott bins, H.

    F(l) = number of inliers on levels < l = clip(C(l-1) - k, 0, n), with C the cumulative
    histogram; a Scott bin [j h, (j+1) h) (h in levels, from the first inlier level) holds
    F(ceil((j+1) h)) - F(ceil(j h)) inliers. Returns per row (H, first inlier level, last inlier
    level, h); h = 0 and H = 0 when the inliers are constant.
    """
    a, L = hists.shape
    f = np.zeros((a, L + 1))  # F(0..L)
    np.cumsum(hists, axis=1, out=f[:, 1:])
    total = f[:, -1:].copy()
    lo = np.argmax(f[:, 1:] > k, axis=1)  # first level with an inlier
    hi = np.argmax(f[:, 1:] >= total - k, axis=1)  # last level with an inlier
    f -= k
    np.clip(f, 0, n, out=f)
    w = np.diff(f, axis=1)  # inliers per level
    lv = np.arange(L, dtype=np.float64)
    mean = (w @ lv) / n
    var = np.maximum((w @ lv**2) / n - mean**2, 0.0)
    h = SCOTT * np.sqrt(var) * n ** (-1.0 / 3.0)
    h[(hi <= lo) | (var <= 1e-12)] = 0.0
    e = np.zeros(a)
    for i in np.flatnonzero(h > 0):
        nb = int(np.floor((hi[i] - lo[i]) / h[i])) + 1
        edges = lo[i] + np.minimum(np.ceil(np.arange(nb + 1) * h[i] - 1e-9).astype(np.int64), hi[i] - lo[i] + 1)
        edges[-1] = hi[i] + 1
        counts = np.diff(f[i, edges])
        p = counts[counts > 0] / n
        e[i] = -(p * np.log2(p)).sum()
    return e, lo, hi, h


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
