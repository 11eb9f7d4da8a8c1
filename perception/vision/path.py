"""Path search in a binary road mask (§4.3.3, Alg. 4.4) in four modes.

The mask (uint8 or bool (H, W), non-zero = road, origin top left) is searched row by row from the
bottom row up to the middle row (y = H-1 .. H/2). In each row a cursor walks from the current
path centre to the right and then to the left; a non-road pixel increases the column noise
counter ε, a road pixel resets it; when ε reaches ε_max the side's border is set ε_max pixels back
(the last road pixel before the gap). A row whose width right - left is below w_min is a row
without a path and increases the row noise counter δ; a row with a path resets δ. The search ends
when δ reaches δ_max. The next row starts from the centre of the last row with a path.

Modes (Alg. 4.4 and the text after it):

- ``road``: as above.
- ``off_road``: the tests of lines 11 and 26 inverted: the noise is *road* pixels, so the "path" is
  the non-road region ahead.
- ``left_border`` / ``right_border``: the search direction reversed, from the image side towards
  the other side. For ``left_border`` a cursor walks from the left edge to the right through
  non-road pixels until ε_max consecutive road pixels: the road's left border; from there a road
  cursor (as in ``road``) walks right to the road's far edge. The path centre of the row is the
  border itself (the robot then walks with its left legs off the road, terrain class Off_left)
  and the width is that of the road beyond it. ``right_border`` mirrors it.

Fixes to the listing of Alg. 4.4, which as printed cannot run as meant: the left border starts
at 0 (not width - 1), δ is reset on a row *with* a path (not inside the narrow-row branch), and the
path length is the number of rows from the bottom to the last row with a path (the listing's
``I.height/2 - y`` is negative).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

MODES = ("road", "off_road", "left_border", "right_border")
STARTS = ("middle", "nearest")


@dataclass(frozen=True)
class Path:
    """Result of the path search; x in pixels from the left edge, rows counted from the bottom.

    ``centers[i]`` / ``widths[i]`` belong to image row ``rows[i]`` (rows with a path only).
    ``center_px`` is the path centre in the last row with a path (NaN-free: the image middle when
    no row has a path), ``length_rows`` the number of rows from the bottom row to that row
    (0 = no path), ``searched_rows`` the rows the search may cover (H - H//2).
    """

    width_px: int
    center_px: float
    length_rows: int
    searched_rows: int
    rows: np.ndarray = field(repr=False)
    centers: np.ndarray = field(repr=False)
    widths: np.ndarray = field(repr=False)

    @property
    def offset(self) -> float:
        """Centre offset from the image middle, normalised to [-1, 1]; positive = path to the left."""
        half = self.width_px / 2.0
        return float(np.clip((half - self.center_px) / half, -1.0, 1.0)) if half > 0 else 0.0

    @property
    def mean_offset(self) -> float:
        """The mean over the path's rows of their centres' offsets (as ``offset``): the near rows carry
        where the robot stands on the road, the far ones where the road goes."""
        half = self.width_px / 2.0
        if half <= 0 or not len(self.centers):
            return 0.0
        return float(np.clip((half - float(np.mean(self.centers))) / half, -1.0, 1.0))

    @property
    def length(self) -> float:
        """Path length as a fraction [0, 1] of the searched rows."""
        return self.length_rows / self.searched_rows if self.searched_rows else 0.0

    @property
    def found(self) -> bool:
        return self.length_rows > 0


def _runs(noise: np.ndarray, eps: int) -> tuple[bytes, bytes]:
    """Rows of a 0/1 ``noise`` image as bytes: 1 where a run of eps noise pixels ends (x-eps+1..x all
    noise), and 1 where one starts (x..x+eps-1); the row scans of Alg. 4.4 become bytes.find/rfind."""
    k = np.ones((1, eps), np.uint8)
    end = cv2.erode(noise, k, anchor=(eps - 1, 0), borderType=cv2.BORDER_CONSTANT, borderValue=0)
    start = cv2.erode(noise, k, anchor=(0, 0), borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return end.tobytes(), start.tobytes()


def start_column(road: np.ndarray, w_min: int) -> int:
    """The column the search starts from (``start = "nearest"``): the image middle if the bottom row is
    road there, else the middle of the bottom row's road run of at least ``w_min`` pixels nearest to it
    (the middle if there is none). Astride a border the road is beside the robot, not in front of it:
    started from the middle, the search of Alg. 4.4 finds no path there, and the robot stops."""
    row = road[-1]
    w = row.size
    if row[w // 2]:
        return w // 2
    edges = np.flatnonzero(np.diff(np.concatenate(([0], row.astype(np.int8), [0]))))
    runs = [(a, b) for a, b in zip(edges[::2], edges[1::2], strict=True) if b - a >= max(w_min, 1)]
    if not runs:
        return w // 2
    a, b = min(runs, key=lambda r: min(abs(r[0] - w // 2), abs(r[1] - 1 - w // 2)))
    return int((a + b - 1) // 2)


def find_path(
    mask: np.ndarray,
    eps_max: int,
    delta_max: int,
    w_min: int,
    mode: str = "road",
    start: str = "middle",
    top: float = 0.5,
) -> Path:
    """Alg. 4.4: search the path in ``mask`` from the bottom row to the middle row (``top`` = 0.5).

    eps_max: largest gap of noise pixels inside a row [px] (ε_max >= 1); delta_max: rows without a
    path that end the search (δ_max >= 1); w_min: narrowest traversable path [px]; start: the first
    row's cursor, ``"middle"`` (Alg. 4.4) or ``"nearest"`` (``start_column``; road mode only);
    top: the last row searched, a fraction of the height from the top (0.5: the middle row; less
    looks further ahead, toward the horizon).
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    if start not in STARTS:
        raise ValueError(f"start must be one of {STARTS}, got {start!r}")
    if eps_max < 1 or delta_max < 1:
        raise ValueError("eps_max and delta_max must be >= 1")
    if not 0 <= top < 1:
        raise ValueError(f"top must be in [0, 1), got {top}")
    m = np.asarray(mask)
    if m.ndim != 2 or m.size == 0:
        raise ValueError(f"mask must be a non-empty (H, W) array, got shape {m.shape}")
    h, w = m.shape
    y_end = min(int(h * top), h - 1)  # rows h-1 .. y_end; top 0.5: h//2 (Alg. 4.4: "from the bottom to the half")
    sub = (m[y_end:] != 0).astype(np.uint8)  # the searched rows only
    searched = sub.shape[0]
    if mode == "off_road":
        sub = 1 - sub
    notroad = np.ascontiguousarray(1 - sub)
    # gaps of non-road pixels end a road run
    gap_next, gap_prev = _runs(notroad, eps_max)
    if mode in ("left_border", "right_border"):
        road_next, road_prev = _runs(np.ascontiguousarray(sub), eps_max)
    rows, centers, widths = [], [], []
    center = start_column(sub, w_min) if (start == "nearest" and mode == "road") else w // 2
    delta = 0
    length = 0
    one = b"\x01"
    for i in range(searched - 1, -1, -1):
        base = i * w
        if mode in ("road", "off_road"):
            # right: first gap of eps_max noise pixels lying in [center, ...]
            x = center + eps_max - 1
            r_end = gap_next.find(one, base + x, base + w) if x < w else -1
            right = r_end - base - eps_max if r_end >= 0 else w - 1
            # left: last gap lying in [..., center]
            x = center - eps_max + 1
            l_start = gap_prev.rfind(one, base, base + x + 1) if x >= 0 else -1
            left = l_start - base + eps_max if l_start >= 0 else 0
            c = (right + left) / 2.0
        elif mode == "left_border":
            r = road_next.find(one, base + eps_max - 1, base + w) if eps_max - 1 < w else -1
            if r < 0:
                left = right = 0
            else:
                left = r - base - eps_max + 1  # first road pixel of the run
                x = left + eps_max - 1
                r_end = gap_next.find(one, base + x, base + w) if x < w else -1
                right = r_end - base - eps_max if r_end >= 0 else w - 1
            c = float(left)
        else:  # right_border
            s = road_prev.rfind(one, base, base + w - eps_max + 1) if w - eps_max >= 0 else -1
            if s < 0:
                left = right = w - 1
            else:
                right = s - base + eps_max - 1  # last road pixel of the run
                x = right - eps_max + 1
                l_start = gap_prev.rfind(one, base, base + x + 1) if x >= 0 else -1
                left = l_start - base + eps_max if l_start >= 0 else 0
            c = float(right)
        width = right - left
        if width < w_min:
            delta += 1
            if delta >= delta_max:
                break
            continue
        delta = 0
        rows.append(y_end + i)
        centers.append(c)
        widths.append(width)
        length = searched - i
        if mode in ("road", "off_road"):
            center = (right + left) // 2
    center_px = centers[-1] if centers else w / 2.0
    return Path(
        width_px=w,
        center_px=float(center_px),
        length_rows=int(length),
        searched_rows=int(searched),
        rows=np.asarray(rows, dtype=np.int32),
        centers=np.asarray(centers, dtype=np.float64),
        widths=np.asarray(widths, dtype=np.int32),
    )
