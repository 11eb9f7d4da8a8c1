"""From a camera frame to a binary road mask (Alg. 4.3 for the intrinsic image; §4.3.1 for colour).

Intrinsic pipeline (Alg. 4.3), on an RGB uint8 (H, W, 3) frame:

1. Gaussian blur, standard deviation σ_GB (kernel of odd size ``ksize``),
2. invariant image I (Eq. 4.11) by three lookup tables, scaled to 0..255 over its min..max (Alg. 4.1
   line 13),
3. histogram equalisation,
4. threshold:
   - ``"roi"`` (default, beyond the seed): road = |I - μ_R| <= k σ_R, with μ_R, σ_R the mean and
     standard deviation of the invariant in the bottom-centre region the robot stands in front of
     (the assumption of the colour method, §4.3.1) and k = 1/√p_out: by Chebyshev's inequality at
     least 1 - p_out of the road's invariant lies in the band whatever its distribution (the
     outlier bound of the seed's reference [1]; p_out = 5 %, the seed's tail fraction of Alg. 4.2).
     The band is taken on the invariant itself, before equalisation: equalisation is monotone, so
     a band on I *is* a band on the equalised image, but a width counted in equalised levels (a
     fraction of the image's pixels) shrinks to nothing in invariant units exactly where the image
     is dense (grey asphalt next to grey pavement) and changes with what else is in view. The
     seed's fixed τ had to be set by hand per scene (§5.3.2); this needs no per-scene value and
     works whichever side of τ the road falls. Step 3 is then skipped (it does not change the mask).
     With ``memory`` the band is judged against the one the road had (perception/vision/memory.py):
     a region in front of the robot that is not road (astride the verge) is thresholded with the
     remembered band instead of its own.
   - ``"fixed"`` (the seed): road = equalised value <= τ (the seed's road is the dark side, Fig. 4.2e
     shows the thresholded image inverted); ``invert=True`` takes the bright side,
5. morphological opening (erosion then dilation) with an elliptic kernel of size ``open_px``,
6. external contours found and redrawn filled: smooth road edges, holes closed. With
   ``connected_to_roi`` (default) only the contours whose filled region reaches the bottom-centre
   region are redrawn: the road the robot can walk on is connected to where it stands; blobs of a
   road-like invariant elsewhere (walls, sky) are not its road.

The result is uint8 (H, W), 1 road and 0 not road.

Mask models (``IntrinsicParams.mask_model``):

- ``"seed"``: steps 2-4 on the one invariant I of Eq. 4.11, thresholded as ``threshold`` says
  (``"fixed"`` is Alg. 4.3 exactly).
- ``"shadow_pair"`` (default, beyond the seed): two shadow invariants, I and J
  (``intrinsic.shadow_pair_weights``), both blind to the sun/shade change, and the road is the
  pixels inside the bottom-centre region's band on *both*: |I - μ_I| <= k σ_I and
  |J - μ_J| <= k σ_J with k = 1/√(p_out/2). By Chebyshev on each and the union bound, at most
  p_out/2 + p_out/2 = p_out of the region's road falls outside, whatever the distributions (the same
  guarantee as the one-feature band). I alone cannot tell dirt or grass from asphalt when their
  chromaticities differ along the illuminant direction (a warmer surface looks like the road in
  sunlight): in the simulator the one band took the brown dirt verge in as road; J, the brightness
  with the shadow taken out, keeps it out. Measured in docs/vision.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from perception.vision.image import bottom_centre, check_rgb
from perception.vision.intrinsic import invariant_fast, invariant_lut, shadow_pair_fast, shadow_pair_weights
from perception.vision.memory import MemoryParams, RoadMemory

MASK_MODELS = ("shadow_pair", "seed")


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
    roi_outside: float = 0.05  # Chebyshev bound p_out of the road's invariant outside the band: k = 1/√p_out
    open_px: int = 5  # size of the opening's elliptic kernel [px]; 0 = no opening
    connected_to_roi: bool = True  # redraw only the contours reaching the bottom-centre region
    roi_centre: float = 0.5  # the region's middle as a fraction of the width (0.5: centred)
    mask_model: str = "shadow_pair"  # "shadow_pair" (I and J, hexroad) or "seed" (I alone, Eq. 4.11)
    shadow_ratio: float = 5.45  # shadow_pair: log-brightness over log-chromaticity change of a shadow [-]
    memory: MemoryParams | None = None  # roi threshold: the road's band remembered (vision/memory.py); None: per frame


class IntrinsicDetector:
    """Alg. 4.3 with its lookup table and kernel built once; call it on RGB frames."""

    def __init__(self, params: IntrinsicParams):
        self.params = params
        if params.mask_model not in MASK_MODELS:
            raise ValueError(f"mask_model must be one of {MASK_MODELS}, got {params.mask_model!r}")
        self.memory = RoadMemory(params.memory) if params.memory is not None and params.threshold == "roi" else None
        self._lut = invariant_lut(params.theta_deg)
        self._pair = shadow_pair_weights(params.theta_deg, params.shadow_ratio)
        k = int(params.blur_ksize)
        if k and k % 2 == 0:
            raise ValueError(f"blur_ksize must be odd, got {k}")
        self._ksize = (k, k)
        self._kernel = (
            cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (params.open_px, params.open_px))
            if params.open_px > 0
            else None
        )

    def invariant(self, rgb: np.ndarray) -> np.ndarray:
        """Steps 1-2: blurred, invariant, not scaled: float32 (H, W) I of Eq. 4.11 with the seed's
        mask model, (H, W, 3) (I, J, 0) with ``shadow_pair`` (``display`` takes I of either)."""
        rgb = check_rgb(rgb)
        p = self.params
        if p.blur_sigma > 0:
            rgb = cv2.GaussianBlur(rgb, self._ksize, p.blur_sigma)
        if p.mask_model == "shadow_pair" and p.threshold == "roi":
            return shadow_pair_fast(rgb, self._pair)  # the weights are built once, in __init__
        return invariant_fast(rgb, self._lut)

    def equalised(self, rgb: np.ndarray) -> np.ndarray:
        """Steps 1-3: blurred, invariant I, scaled to 0..255 and equalised, uint8 (H, W)."""
        return equalise(display(self.invariant(rgb)))

    def __call__(self, rgb: np.ndarray) -> np.ndarray:
        return self.mask_of(self.invariant(rgb))

    def mask_of(self, inv: np.ndarray) -> np.ndarray:
        """Steps 3-8 on an invariant from ``invariant``: threshold, opening, contours (Alg. 4.3)."""
        p = self.params
        if inv.ndim == 3:  # shadow_pair: a band on I and on J
            binary = threshold_roi_pair(inv, p.roi_width, p.roi_height, p.roi_outside, p.roi_centre, self.memory)
        elif p.threshold == "fixed":
            binary = threshold_fixed(equalise(inv), p.tau, p.invert)
        elif p.threshold == "roi":
            binary = threshold_roi(inv, p.roi_width, p.roi_height, p.roi_outside, p.roi_centre, self.memory)
        else:
            raise ValueError(f"threshold must be 'roi' or 'fixed', got {p.threshold!r}")
        roi = bottom_centre(binary.shape, p.roi_width, p.roi_height, p.roi_centre) if p.connected_to_roi else None
        if roi is not None and self.memory is not None and self.memory.rejected:
            roi = (roi[0], slice(0, binary.shape[1]))  # the region is not road: the road reaches the bottom rows
        return clean(binary, self._kernel, roi)


def display(inv: np.ndarray) -> np.ndarray:
    """The invariant I of ``IntrinsicDetector.invariant``'s output, (H, W): a view, not a copy."""
    return inv[..., 0] if inv.ndim == 3 else inv


def equalise(inv: np.ndarray) -> np.ndarray:
    """Alg. 4.1 line 13 and Alg. 4.3 line 4: the invariant scaled to 0..255 over min..max, equalised."""
    inv = np.ascontiguousarray(inv)
    return cv2.equalizeHist(cv2.normalize(inv, None, 0, 255, cv2.NORM_MINMAX, cv2.CV_8U))


def threshold_fixed(eq: np.ndarray, tau: float, invert: bool = False) -> np.ndarray:
    """Seed threshold (Alg. 4.3 line 5): 1 where eq <= τ (road dark), or eq > τ with ``invert``."""
    if invert:
        return (eq > tau).astype(np.uint8)
    return (eq <= tau).astype(np.uint8)


def threshold_roi(
    inv: np.ndarray,
    width_frac: float,
    height_frac: float,
    outside: float,
    centre: float = 0.5,
    memory: RoadMemory | None = None,
) -> np.ndarray:
    """Adaptive threshold: 1 where |I - μ_R| <= σ_R / √outside, μ_R, σ_R of the bottom-centre region.

    Chebyshev: P(|X - μ| >= k σ) <= 1/k², so with k = 1/√outside at least 1 - outside of the
    region's invariant is inside the band, for any distribution. A constant region (σ_R = 0) gives
    the pixels of exactly that value. ``memory``: as in ``threshold_roi_pair``.
    """
    if not 0 < outside <= 1:
        raise ValueError(f"roi_outside must be in (0, 1], got {outside}")
    rows, cols = bottom_centre(inv.shape, width_frac, height_frac, centre)
    mean, std = cv2.meanStdDev(np.ascontiguousarray(inv[rows, cols]))
    mu, half = float(mean[0, 0]), float(std[0, 0]) / np.sqrt(outside)
    if memory is not None:
        m, hw = memory.band(np.array([mu]), np.array([float(std[0, 0])]), 1 / np.sqrt(outside))
        mu, half = float(m[0]), float(hw[0])
    return cv2.inRange(inv, mu - half, mu + half) // 255


def threshold_roi_pair(
    ij: np.ndarray,
    width_frac: float,
    height_frac: float,
    outside: float,
    centre: float = 0.5,
    memory: RoadMemory | None = None,
) -> np.ndarray:
    """Road = inside the bottom-centre region's band on I *and* on J, each |x - μ| <= σ / √(outside/2).

    Chebyshev on each feature bounds the region's pixels outside its band by outside/2; by the
    union bound at most ``outside`` of them fall outside either (``threshold_roi`` with two
    features). ``ij``: (H, W, 3) int16 or float32, I, J and a channel that is not looked at.
    ``memory``: the band the road had (``perception.vision.memory``) judges the region's.
    """
    if not 0 < outside <= 1:
        raise ValueError(f"roi_outside must be in (0, 1], got {outside}")
    rows, cols = bottom_centre(ij.shape[:2], width_frac, height_frac, centre)
    mean, std = cv2.meanStdDev(np.ascontiguousarray(ij[rows, cols]))
    half = std.ravel()[:2] / np.sqrt(outside / 2)
    mu = mean.ravel()[:2]
    if memory is not None:
        mu, half = memory.band(mu, std.ravel()[:2], 1 / np.sqrt(outside / 2))
    lo = (float(mu[0] - half[0]), float(mu[1] - half[1]), -1e9)
    hi = (float(mu[0] + half[0]), float(mu[1] + half[1]), 1e9)
    return cv2.inRange(ij, lo, hi) // 255


def clean(binary: np.ndarray, kernel: np.ndarray | None, roi: tuple[slice, slice] | None = None) -> np.ndarray:
    """Alg. 4.3 lines 6-8: opening, then the external contours redrawn filled; uint8 0/1.

    ``roi`` (row and column slices): redraw only the contours whose filled region reaches it.
    """
    if kernel is not None:
        binary = cv2.morphologyEx(binary, cv2.MORPH_OPEN, kernel)
    contours, _ = cv2.findContours(binary, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    out = np.zeros_like(binary)
    if contours and roi is not None:
        contours = [c for c in contours if _reaches(c, roi)]
    if contours:
        cv2.drawContours(out, contours, -1, 1, thickness=cv2.FILLED)
    return out


def _reaches(contour: np.ndarray, roi: tuple[slice, slice]) -> bool:
    """Whether the filled ``contour`` has a pixel in the rectangle ``roi`` (row, column slices)."""
    rows, cols = roi
    x, y, w, h = cv2.boundingRect(contour)
    if x >= cols.stop or x + w <= cols.start or y >= rows.stop or y + h <= rows.start:
        return False
    canvas = np.zeros((rows.stop - rows.start, cols.stop - cols.start), np.uint8)
    cv2.drawContours(canvas, [contour], -1, 1, thickness=cv2.FILLED, offset=(-cols.start, -rows.start))
    return bool(canvas.any())
