"""Image quality (§4.4.1, Eq. 4.14-4.17): is the light good enough for visual road following?

- brightness B̄: mean of the HSV V channel (Eq. 4.14), on 0..255;
- RMS contrast C_RMS: standard deviation of the grey-scale intensity (Eq. 4.15-4.16), on 0..255
  (grey = 0.299 R + 0.587 G + 0.114 B, OpenCV's RGB2GRAY);
- a Gaussian for each, mean and variance fitted from images a person marked good, scaled to a
  peak of 1: q_B = exp(-(B̄ - μ_B)² / (2 σ_B²)), q_C likewise;
- q = q_B · q_C in [0, 1] (Eq. 4.17).

Beyond the seed, the Gaussians may have a flat top (``QualityModel.b_range`` / ``c_range``, fitted
by ``fit(..., plateau=True)``): q_B = 1 for B̄ anywhere in the range the good images span, and the
seed's Gaussian of σ_B about the nearer end outside it:

    q_B = exp(-d_B² / (2 σ_B²)),  d_B = max(0, B_lo - B̄, B̄ - B_hi)       (Eq. 4.17 with a plateau)

A person's good images of a park in sun and in tree shade span a range of brightness; the seed's
peak at their mean calls the darker half of them mediocre (in the shade of park-curved, q fell to
0.33-0.44 on frames that were clear: issue 14). With B_lo = B_hi = μ_B this is Eq. 4.17 exactly,
which is what a model file without ranges gives (the seed's method stays selectable).

The hysteresis of the controller switch on q lives in ``control.fusion`` (FusionSettings
quality_low / quality_high). Input that is not an image gives
quality 0 instead of an exception (``quality_or_zero``), so a broken camera hands over to the
tactile controller instead of stopping the robot.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np

from perception.vision.image import ImageError, check_rgb


def subsample(rgb: np.ndarray, stride: int = 1) -> np.ndarray:
    """Every ``stride``-th pixel of every ``stride``-th row, contiguous (1: the image itself).

    The means of Eq. 4.14-4.16 over a regular grid of a frame estimate those over all its pixels;
    at stride 2 on the synthetic frame B̄ and C_RMS move by < 0.5 of 255 (test), and
    the quality costs a quarter."""
    rgb = check_rgb(rgb)
    if stride < 1:
        raise ValueError(f"stride must be >= 1, got {stride}")
    if stride == 1:
        return rgb
    h, w = (rgb.shape[0] + stride - 1) // stride, (rgb.shape[1] + stride - 1) // stride
    # nearest-neighbour resize = rgb[::stride, ::stride] at an integer ratio, 6x faster than numpy's copy
    if rgb.shape[0] % stride or rgb.shape[1] % stride:
        return np.ascontiguousarray(rgb[::stride, ::stride])
    return cv2.resize(rgb, (w, h), interpolation=cv2.INTER_NEAREST)


def brightness(rgb: np.ndarray, stride: int = 1) -> float:
    """Mean V of HSV, B̄ of Eq. 4.14 [0..255]; V = max(R, G, B) (OpenCV's HSV of uint8: exactly that)."""
    return float(cv2.mean(cv2.cvtColor(subsample(rgb, stride), cv2.COLOR_RGB2HSV))[2])


def clipped_share(rgb: np.ndarray, level: int, stride: int = 1) -> float:
    """Share [0, 1] of the pixels whose V = max(R, G, B) is at or above ``level``: clipped by the sensor."""
    v = cv2.extractChannel(cv2.cvtColor(subsample(rgb, stride), cv2.COLOR_RGB2HSV), 2)
    return cv2.countNonZero(cv2.threshold(v, level - 1, 255, cv2.THRESH_BINARY)[1]) / v.size


def rms_contrast(rgb: np.ndarray, stride: int = 1) -> float:
    """RMS contrast C_RMS of Eq. 4.16: std of the grey intensity about its mean Ī (Eq. 4.15) [0..255]."""
    grey = cv2.cvtColor(subsample(rgb, stride), cv2.COLOR_RGB2GRAY)
    _, std = cv2.meanStdDev(grey)
    return float(std[0, 0])


@dataclass(frozen=True)
class QualityModel:
    """The two Gaussians of §4.4.1: means and standard deviations of brightness and contrast [0..255]."""

    mu_b: float
    sigma_b: float
    mu_c: float
    sigma_c: float
    b_range: tuple[float, float] | None = None  # plateau [B_lo, B_hi] where q_B = 1; None = the seed's peak at μ_B
    c_range: tuple[float, float] | None = None  # plateau [C_lo, C_hi] where q_C = 1; None = the seed's peak at μ_C
    stride: int = 1  # B̄ and C_RMS over every stride-th pixel and row (``subsample``)
    clip_range: tuple[float, float] | None = None  # plateau of the clipped share P_clip; None = no q_S (the seed)
    sigma_clip: float = 0.05  # Gaussian tail of q_S beyond clip_range [share, 0..1]
    clip_level: int = 250  # V at or above which a pixel counts as clipped [0..255]

    def __post_init__(self) -> None:
        if not (self.sigma_b > 0 and self.sigma_c > 0 and self.sigma_clip > 0):
            raise ValueError("quality model: sigma_b, sigma_c and sigma_clip must be > 0")
        if not 1 <= self.clip_level <= 255:
            raise ValueError(f"quality model: clip_level must be in 1..255, got {self.clip_level}")
        for name, r in (("b_range", self.b_range), ("c_range", self.c_range), ("clip_range", self.clip_range)):
            if r is not None and not r[0] <= r[1]:
                raise ValueError(f"quality model: {name} must be [low, high] with low <= high, got {r}")

    def q_b(self, b: float) -> float:
        """q_B of Eq. 4.17 (with the plateau b_range when the model has one)."""
        return _plateau_gauss(b, self.b_range or (self.mu_b, self.mu_b), self.sigma_b)

    def q_c(self, c: float) -> float:
        """q_C of Eq. 4.17 (with the plateau c_range when the model has one)."""
        return _plateau_gauss(c, self.c_range or (self.mu_c, self.mu_c), self.sigma_c)

    def q_s(self, share: float) -> float:
        """q_S of the clipped share (1 without a clip_range: the seed's model)."""
        return 1.0 if self.clip_range is None else _plateau_gauss(share, self.clip_range, self.sigma_clip)

    def quality(self, rgb: np.ndarray) -> float:
        """q = q_B · q_C (Eq. 4.17) · q_S, in [0, 1]; exactly 0 for a constant image (C_RMS = 0, e.g. all black).

        A constant image (a covered lens, a dead sensor) holds no road at all, whatever the
        Gaussians' tails would give it. q_S (hexroad, when the model has a ``clip_range``) is a
        plateau Gaussian of the share of clipped pixels: glare saturates the sensor, and where a
        channel is clipped neither the colour (§4.3.1) nor the log-chromaticity (Eq. 3.8) is known.
        """
        small = subsample(rgb, self.stride)
        c = rms_contrast(small)
        if c <= 0:
            return 0.0
        hsv = cv2.cvtColor(small, cv2.COLOR_RGB2HSV)
        q = self.q_b(float(cv2.mean(hsv)[2])) * self.q_c(c)  # B̄ = mean V (Eq. 4.14)
        if self.clip_range is not None:
            v = cv2.extractChannel(hsv, 2)
            clipped = cv2.countNonZero(cv2.threshold(v, self.clip_level - 1, 255, cv2.THRESH_BINARY)[1])
            q *= self.q_s(clipped / v.size)
        return q

    def quality_or_zero(self, rgb: object) -> float:
        """``quality``, or 0 for anything that is not a usable image (None, wrong shape, empty)."""
        if rgb is None:
            return 0.0
        try:
            q = self.quality(rgb)  # type: ignore[arg-type]
        except ImageError:
            return 0.0
        return q if np.isfinite(q) else 0.0


def _plateau_gauss(x: float, lo_hi: tuple[float, float], sigma: float) -> float:
    """exp(-d² / (2 σ²)) with d the distance of x from [lo, hi] (0 inside): a unit-peak Gaussian with a flat top."""
    d = max(0.0, lo_hi[0] - x, x - lo_hi[1])
    return float(np.exp(-(d**2) / (2 * sigma**2)))


def fit(
    images: Iterable[np.ndarray],
    min_sigma: float = 1.0,
    plateau: bool = False,
    clip_level: int = 250,
    min_sigma_clip: float = 0.05,
) -> QualityModel:
    """Fit the Gaussians from images a person marked good (§4.4.1): sample mean and std (ddof=1).

    ``min_sigma`` [0..255] keeps a Gaussian from collapsing when the images are nearly identical.
    ``plateau``: also the flat tops, [min, max] of the good images' B̄ and C_RMS (every good image
    then has q = 1; outside, the seed's Gaussian of the sample std falls off from the nearer end),
    and q_S from their clipped shares (pixels with V >= ``clip_level``): 1 from none up to the largest
    share of a good image, its std (at least ``min_sigma_clip``) as the tail.
    """
    b, c, s = [], [], []
    for im in images:
        b.append(brightness(im))
        c.append(rms_contrast(im))
        s.append(clipped_share(im, clip_level))
    if len(b) < 2:
        raise ValueError("quality fit: need at least two good images")
    return QualityModel(
        mu_b=float(np.mean(b)),
        sigma_b=max(float(np.std(b, ddof=1)), min_sigma),
        mu_c=float(np.mean(c)),
        sigma_c=max(float(np.std(c, ddof=1)), min_sigma),
        b_range=(float(min(b)), float(max(b))) if plateau else None,
        c_range=(float(min(c)), float(max(c))) if plateau else None,
        clip_range=(0.0, float(max(s))) if plateau else None,  # one-sided: less clipping is never worse
        sigma_clip=max(float(np.std(s, ddof=1)), min_sigma_clip),
        clip_level=clip_level,
    )
