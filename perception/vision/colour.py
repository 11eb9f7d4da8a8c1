"""Colour-based road recognition (§4.3.1, Eq. 4.9) as a 64x64x64 lookup table.

A pixel is road when its HSV colour is closer than a threshold to a learnt road colour, by the
colour distance of Eq. 4.9

    ΔE* = sqrt((H_e - H_l)² + (S_e - S_l)²/4 + (V_e - V_l)²/16).

HSV is OpenCV's 8-bit convention: H in [0, 180) (2° per unit; the hue difference is taken the
short way round the circle), S and V in [0, 255]. The seed precomputes the decision for the whole
RGB cube reduced 4x per channel, so that recognition is one look-up per pixel: cell (r, g, b) of
the table stands for the RGB colours 4r..4r+3, 4g..4g+3, 4b..4b+3 and is evaluated at the
colour (4r+2, 4g+2, 4b+2). Learning sets cells to 1 and never back to 0 (several colours can be
learnt at once); the autonomous refresh starts from an empty table (``learn(None, ...)``).

Images are RGB uint8 (H, W, 3).
"""

from __future__ import annotations

import itertools
import math
from functools import lru_cache

import cv2
import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from perception.vision.image import bottom_centre, check_rgb

CELLS = 64  # the RGB cube reduced 4x: 64 x 64 x 64 cells (§4.3.1)
_SHIFT = 2  # 256 / 64 = 4 = 2**2


def empty_table() -> np.ndarray:
    """A table with no road colour: bool (64, 64, 64) indexed [r >> 2, g >> 2, b >> 2]."""
    return np.zeros((CELLS, CELLS, CELLS), dtype=bool)


@lru_cache(maxsize=1)
def _cell_hsv() -> np.ndarray:
    """HSV (float, OpenCV 8-bit scales) of the representative colour of every table cell, (64³, 3)."""
    c = (np.arange(CELLS, dtype=np.uint8) << _SHIFT) + 2
    r, g, b = np.meshgrid(c, c, c, indexing="ij")
    rgb = np.stack([r, g, b], axis=-1).reshape(-1, 1, 3)
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV).reshape(-1, 3).astype(np.float64)
    hsv.flags.writeable = False
    return hsv


def _scaled(hsv: np.ndarray) -> np.ndarray:
    """HSV scaled so that Euclidean distance is ΔE* of Eq. 4.9: (H, S/2, V/4)."""
    return hsv * np.array([1.0, 0.5, 0.25])


@lru_cache(maxsize=1)
def _cell_scaled() -> np.ndarray:
    """``_scaled(_cell_hsv())``, computed once."""
    out = _scaled(_cell_hsv())
    out.flags.writeable = False
    return out


def delta_e(hsv_e: npt.ArrayLike, hsv_l: npt.ArrayLike) -> np.ndarray:
    """Colour distance ΔE* of Eq. 4.9 between HSV colours (OpenCV 8-bit scales), broadcasting.

    The hue difference is the shorter way round the 180-unit circle.
    """
    he = np.asarray(hsv_e, dtype=np.float64)
    hl = np.asarray(hsv_l, dtype=np.float64)
    dh = np.abs(he[..., 0] - hl[..., 0])
    dh = np.minimum(dh, 180.0 - dh)
    return np.sqrt(dh**2 + (he[..., 1] - hl[..., 1]) ** 2 / 4.0 + (he[..., 2] - hl[..., 2]) ** 2 / 16.0)


@lru_cache(maxsize=4)
def _voxels(threshold: float) -> tuple[np.ndarray, int, tuple[int, int, int]]:
    """Each cell's voxel (flat index) in a grid of the (H, S/2, V/4) space with edges <= threshold,
    H wrapping round; the dilation r (voxels) that covers a ball of radius threshold; grid shape.
    S and V are padded by r voxels on each side, so a roll never wraps them."""
    n_h = max(1, math.ceil(180.0 / threshold))
    edge = 180.0 / n_h  # <= threshold, and a whole number of voxels round the hue circle
    r = math.ceil(threshold / edge)
    c = _cell_scaled()
    ih = np.minimum((c[:, 0] / edge).astype(np.int64), n_h - 1)
    i_s = (c[:, 1] / edge).astype(np.int64) + r
    iv = (c[:, 2] / edge).astype(np.int64) + r
    shape = (n_h, int(i_s.max()) + r + 1, int(iv.max()) + r + 1)
    flat = np.ravel_multi_index((ih, i_s, iv), shape)
    flat.flags.writeable = False
    return flat, r, shape


def _candidates(keys: np.ndarray, threshold: float) -> np.ndarray:
    """Cells that can lie within ΔE* < threshold of a learnt cell: those in a voxel at most r voxels
    (per axis) from a learnt cell's voxel (each term of Eq. 4.9 is at most ΔE*). A superset of the
    answer, so the exact query on it gives the same table as on all 64³ cells, several times faster."""
    flat, r, shape = _voxels(float(threshold))
    occ = np.zeros(shape, dtype=bool)
    occ.reshape(-1)[flat[keys]] = True
    grown = occ.copy()
    for dh, ds, dv in itertools.product(range(-r, r + 1), repeat=3):
        if dh or ds or dv:
            grown |= np.roll(occ, (dh, ds, dv), axis=(0, 1, 2))
    return np.flatnonzero(grown.reshape(-1)[flat])


def learn(table: np.ndarray | None, rgb_pixels: np.ndarray, threshold: float) -> np.ndarray:
    """A new table: ``table`` (None = empty) plus every cell within ΔE* < threshold of a learnt colour.

    ``rgb_pixels``: learnt road colours, any shape (..., 3) uint8 RGB (pixels a person clicked, or
    the bottom-centre region). Learnt pixels are reduced to their table cells' representative
    colour first (the table's own 4x resolution), then every cell's distance to the nearest
    learnt colour is found exactly (a k-d tree in the (H, S/2, V/4) space where Eq. 4.9 is
    Euclidean, with the learnt hues copied at ±180 for the wrap-around).
    """
    out = empty_table() if table is None else table.copy()
    px = np.asarray(rgb_pixels, dtype=np.uint8).reshape(-1, 3)
    if px.size == 0 or threshold <= 0:
        return out
    q = px >> _SHIFT
    keys = np.unique((q[:, 0].astype(np.int64) << 12) | (q[:, 1].astype(np.int64) << 6) | q[:, 2])
    cells = _cell_scaled()
    learnt = cells[keys]
    cand = _candidates(keys, threshold)
    wrapped = np.concatenate([learnt, learnt + [180.0, 0, 0], learnt - [180.0, 0, 0]])
    d, _ = cKDTree(wrapped).query(cells[cand], k=1, distance_upper_bound=threshold)
    out.reshape(-1)[cand[d < threshold]] = True
    return out


def learn_bottom_centre(rgb: np.ndarray, threshold: float, width_frac: float, height_frac: float) -> np.ndarray:
    """Autonomous learning (§4.3.1): a fresh table from the bottom-centre region of ``rgb``.

    The seed resets the table to zeros every N frames and relearns from the region the robot
    stands in front of; this is that reset-and-learn step.
    """
    rgb = check_rgb(rgb)
    rows, cols = bottom_centre(rgb.shape, width_frac, height_frac)
    return learn(None, rgb[rows, cols], threshold)


def colour_mask(rgb: np.ndarray, table: np.ndarray) -> np.ndarray:
    """Road mask by table look-up: uint8 (H, W), 1 road, 0 not road."""
    rgb = check_rgb(rgb)
    q = rgb >> _SHIFT
    idx = q[..., 0].astype(np.int32)  # (r << 12) | (g << 6) | b, in place
    idx <<= 6
    idx |= q[..., 1]
    idx <<= 6
    idx |= q[..., 2]
    return np.take(table.reshape(-1).view(np.uint8), idx)


class AutonomousColour:
    """Colour recognition with the autonomous refresh: relearn from the bottom centre every N frames.

    The only state is the table and a frame counter (no clock): frame 0 learns, then every
    ``every_n`` frames the table is reset and relearnt (§4.3.1).
    """

    def __init__(self, threshold: float, every_n: int, width_frac: float, height_frac: float):
        if every_n < 1:
            raise ValueError("every_n must be >= 1")
        self.threshold, self.every_n = threshold, every_n
        self.width_frac, self.height_frac = width_frac, height_frac
        self.table = empty_table()
        self._count = 0

    def __call__(self, rgb: np.ndarray) -> np.ndarray:
        if self._count % self.every_n == 0:
            self.table = learn_bottom_centre(rgb, self.threshold, self.width_frac, self.height_frac)
        self._count += 1
        return colour_mask(rgb, self.table)
