"""Image quality (§4.4.1, Eq. 4.14-4.17): is the light good enough for visual road following?

- brightness B̄: mean of the HSV V channel (Eq. 4.14), on 0..255;
- RMS contrast C_RMS: standard deviation of the grey-scale intensity (Eq. 4.15-4.16), on 0..255
  (grey = 0.299 R + 0.587 G + 0.114 B, OpenCV's RGB2GRAY);
- a Gaussian for each, mean and variance fitted from images a person marked good, scaled to a
  peak of 1: q_B = exp(-(B̄ - μ_B)² / (2 σ_B²)), q_C likewise;
- q = q_B · q_C in [0, 1] (Eq. 4.17).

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


def brightness(rgb: np.ndarray) -> float:
    """Mean V of HSV, B̄ of Eq. 4.14 [0..255]; V = max(R, G, B)."""
    r, g, b = cv2.split(check_rgb(rgb))
    return float(cv2.mean(cv2.max(cv2.max(r, g), b))[0])


def rms_contrast(rgb: np.ndarray) -> float:
    """RMS contrast C_RMS of Eq. 4.16: std of the grey intensity about its mean Ī (Eq. 4.15) [0..255]."""
    grey = cv2.cvtColor(check_rgb(rgb), cv2.COLOR_RGB2GRAY)
    _, std = cv2.meanStdDev(grey)
    return float(std[0, 0])


@dataclass(frozen=True)
class QualityModel:
    """The two Gaussians of §4.4.1: means and standard deviations of brightness and contrast [0..255]."""

    mu_b: float
    sigma_b: float
    mu_c: float
    sigma_c: float

    def __post_init__(self) -> None:
        if not (self.sigma_b > 0 and self.sigma_c > 0):
            raise ValueError("quality model: sigma_b and sigma_c must be > 0")

    def q_b(self, b: float) -> float:
        return float(np.exp(-((b - self.mu_b) ** 2) / (2 * self.sigma_b**2)))

    def q_c(self, c: float) -> float:
        return float(np.exp(-((c - self.mu_c) ** 2) / (2 * self.sigma_c**2)))

    def quality(self, rgb: np.ndarray) -> float:
        """q = q_B · q_C of Eq. 4.17, in [0, 1]; exactly 0 for a constant image (C_RMS = 0, e.g. all black).

        A constant image (a covered lens, a dead sensor) holds no road at all, whatever the
        Gaussians' tails would give it.
        """
        c = rms_contrast(rgb)
        if c <= 0:
            return 0.0
        return self.q_b(brightness(rgb)) * self.q_c(c)

    def quality_or_zero(self, rgb: object) -> float:
        """``quality``, or 0 for anything that is not a usable image (None, wrong shape, empty)."""
        if rgb is None:
            return 0.0
        try:
            q = self.quality(rgb)  # type: ignore[arg-type]
        except ImageError:
            return 0.0
        return q if np.isfinite(q) else 0.0


def fit(images: Iterable[np.ndarray], min_sigma: float = 1.0) -> QualityModel:
    """Fit the Gaussians from images a person marked good (§4.4.1): sample mean and std (ddof=1).

    ``min_sigma`` [0..255] keeps a Gaussian from collapsing when the images are nearly identical.
    """
    b, c = [], []
    for im in images:
        b.append(brightness(im))
        c.append(rms_contrast(im))
    if len(b) < 2:
        raise ValueError("quality fit: need at least two good images")
    return QualityModel(
        mu_b=float(np.mean(b)),
        sigma_b=max(float(np.std(b, ddof=1)), min_sigma),
        mu_c=float(np.mean(c)),
        sigma_c=max(float(np.std(c, ddof=1)), min_sigma),
    )
