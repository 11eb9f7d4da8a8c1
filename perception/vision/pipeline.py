"""From a camera frame to a binary road mask (Alg. 4.3 for the intrinsic image; §4.3.1 for colour).

Intrinsic pipeline (Alg. 4.3), on an RGB uint8 (H, W, 3) frame:

1. Gaussian blur, standard deviation σ_GB (kernel of odd size ``ksize``),
2. invariant image I (Eq. 4.11) by three lookup tables, scaled to 0..255 over its min..max (Alg. 4.1
   line 13),
3. histogram equalisation,
4. threshold:
   - ``"roi"`` (default, beyond the seed): road = equalised values inside the band
     [P_lo - margin, P_hi + margin] of the percentiles of the bottom-centre region the robot stands
     in front of (the assumption of the colour method, §4.3.1). The seed's fixed τ had to be set by
     hand per scene (§5.3.2); this needs no per-scene value and works whichever side of τ the road
     falls.
   - ``"fixed"`` (the seed): road = equalised value <= τ (the seed's road is the dark side, Fig. 4.2e
     shows the thresholded image inverted); ``invert=True`` takes the bright side,
5. morphological opening (erosion then dilation) with an elliptic kernel of size ``open_px``,
6. external contours found and redrawn filled: smooth road edges, holes closed.

The result is uint8 (H, W), 1 road and 0 not road.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from perception.vision.image import bottom_centre, check_rgb
from perception.vision.intrinsic import invariant_fast, invariant_lut


@dataclass(frozen=True)
class IntrinsicParams:
    """Parameters of Alg. 4.3; the service fills them from ``VisionSettings``."""

    theta_deg: float
    blur_sigma: float = 1.0  # σ_GB [px]
    blur_ksize: int = 5  # Gaussian kernel size [px], odd; 0 = from σ
    threshold: str = "roi"  # "roi" (adaptive, bottom centre) or "fixed" (τ)
    tau: float = 128.0  # fixed threshold τ on the equalised invariant [0..255]
    invert: bool = False  # fixed τ: road is the bright side (> τ) instead of the dark side
    roi_width: float = 1 / 3  # bottom-centre region: fraction of the width
    roi_height: float = 1 / 6  # bottom-centre region: fraction of the height
    roi_low_pct: float = 5.0  # lower percentile of the region's equalised invariant [%]
    roi_high_pct: float = 95.0  # upper percentile [%]
    roi_margin: float = 24.0  # widening of the band on each side [levels of 0..255]
    open_px: int = 5  # size of the opening's elliptic kernel [px]; 0 = no opening


class IntrinsicDetector:
    """Alg. 4.3 with its lookup table and kernel built once; call it on RGB frames."""

    def __init__(self, params: IntrinsicParams):
        self.params = params
        self._lut = invariant_lut(params.theta_deg)
        k = int(params.blur_ksize)
        if k and k % 2 == 0:
            raise ValueError(f"blur_ksize must be odd, got {k}")
        self._ksize = (k, k)
        self._kernel = (
            cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (params.open_px, params.open_px))
            if params.open_px > 0
            else None
        )

    def equalised(self, rgb: np.ndarray) -> np.ndarray:
        """Steps 1-3: blurred, invariant, scaled to 0..255 and equalised, uint8 (H, W)."""
        rgb = check_rgb(rgb)
        p = self.params
        if p.blur_sigma > 0:
            rgb = cv2.GaussianBlur(rgb, self._ksize, p.blur_sigma)
        inv = invariant_fast(rgb, self._lut)
        u8 = cv2.normalize(inv, None, 0, 255, cv2.NORM_MINMAX, cv2.CV_8U)
        return cv2.equalizeHist(u8)

    def __call__(self, rgb: np.ndarray) -> np.ndarray:
        eq = self.equalised(rgb)
        p = self.params
        if p.threshold == "fixed":
            binary = threshold_fixed(eq, p.tau, p.invert)
        elif p.threshold == "roi":
            binary = threshold_roi(eq, p.roi_width, p.roi_height, p.roi_low_pct, p.roi_high_pct, p.roi_margin)
        else:
            raise ValueError(f"threshold must be 'roi' or 'fixed', got {p.threshold!r}")
        return clean(binary, self._kernel)


def threshold_fixed(eq: np.ndarray, tau: float, invert: bool = False) -> np.ndarray:
    """Seed threshold (Alg. 4.3 line 5): 1 where eq <= τ (road dark), or eq > τ with ``invert``."""
    if invert:
        return (eq > tau).astype(np.uint8)
    return (eq <= tau).astype(np.uint8)


def threshold_roi(
    eq: np.ndarray, width_frac: float, height_frac: float, low_pct: float, high_pct: float, margin: float
) -> np.ndarray:
    """Adaptive threshold: 1 where eq lies in the bottom-centre region's percentile band ± margin."""
    rows, cols = bottom_centre(eq.shape, width_frac, height_frac)
    hist = cv2.calcHist([np.ascontiguousarray(eq[rows, cols])], [0], None, [256], [0, 256]).ravel()
    cum = np.cumsum(hist)
    lo = int(np.searchsorted(cum, cum[-1] * low_pct / 100.0, side="left"))
    hi = int(np.searchsorted(cum, cum[-1] * high_pct / 100.0, side="left"))
    lo_v = max(0.0, lo - margin)
    hi_v = min(255.0, hi + margin)
    return cv2.inRange(eq, lo_v, hi_v) // 255


def clean(binary: np.ndarray, kernel: np.ndarray | None) -> np.ndarray:
    """Alg. 4.3 lines 6-8: opening, then the external contours redrawn filled; uint8 0/1."""
    if kernel is not None:
        binary = cv2.morphologyEx(binary, cv2.MORPH_OPEN, kernel)
    contours, _ = cv2.findContours(binary, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    out = np.zeros_like(binary)
    if contours:
        cv2.drawContours(out, contours, -1, 1, thickness=cv2.FILLED)
    return out
