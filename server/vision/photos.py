"""The shared real road photographs (``../shared/data/roads``): the images with ground truth, their
road masks per the folder's MANIFEST.md, and both methods' IoU against them (`hexroad bench photos`).

The folder is never part of the repository: ``HEXROAD_ROADS_DIR`` or ``--roads`` names it, else
``../shared/data/roads`` beside the checkout. The masks go through the public vision entry point
(``server.vision.facade.Vision``), so a change of the mask method shows here as it does in the runtime.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from perception.iou import iou_lower_half, road_fraction_lower_half
from server.config.settings import Settings

REPO = Path(__file__).resolve().parents[2]
DEFAULT_ROADS = REPO / ".." / "shared" / "data" / "roads"
SHOWN_ROADS = "../shared/data/roads"  # how the README names the folder

# path-like classes, MANIFEST.md "Layout and mask conventions"
RUGD_PATH = {
    "asphalt": (64, 64, 64),
    "concrete": (101, 101, 11),
    "gravel": (255, 128, 0),
    "dirt": (108, 64, 20),
    "sand": (255, 229, 204),
}
CAMVID_PATH = (3, 4)  # Road, Pavement
UMICH_PATH = (0, 1, 14, 16)  # road, sidewalk, crosswalk, gravel
METHODS = ("colour", "intrinsic")


@dataclass(frozen=True)
class RoadImage:
    name: str
    source: str  # rugd, camvid, umich_curly
    image: Path
    mask: Path
    shadowed: bool


def roads_dir(given: str | Path | None = None) -> Path:
    """The photographs' folder: ``given``, else HEXROAD_ROADS_DIR, else ../shared/data/roads; an
    OSError naming the folder when it has no index.csv."""
    d = Path(given or os.environ.get("HEXROAD_ROADS_DIR") or DEFAULT_ROADS)
    if not (d / "index.csv").is_file():
        raise OSError(f"{d}: no index.csv of the shared road photographs (give --roads DIR or HEXROAD_ROADS_DIR)")
    return d


def find_roads_dir() -> Path | None:
    """The folder, or None when it is absent (tests skip then)."""
    try:
        return roads_dir()
    except OSError:
        return None


def road_images(d: Path) -> list[RoadImage]:
    """The images of index.csv that have a ground-truth mask."""
    out = []
    with open(d / "index.csv", newline="") as f:
        for k, row in enumerate(csv.DictReader(f), start=2):
            try:
                role, file, mask, shadow = row["role"], row["file"], row["mask"], row["shadow"]
            except KeyError as e:
                raise ValueError(f"{d / 'index.csv'}: line {k} has no column {e}") from None
            if role != "image" or not mask:
                continue
            shadowed = shadow.strip().lower().startswith(("yes", "partial", "cast"))
            out.append(RoadImage(Path(file).stem, file.split("/")[0], d / file, d / mask, shadowed))
    return out


def read_rgb(p: Path) -> np.ndarray:
    bgr = cv2.imread(str(p), cv2.IMREAD_COLOR)
    if bgr is None:
        raise OSError(f"{p}: cannot read the image")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def ground_truth(r: RoadImage) -> np.ndarray:
    """bool (H, W): the path pixels of the image's mask by the MANIFEST's class ids."""
    m = cv2.imread(str(r.mask), cv2.IMREAD_UNCHANGED)
    if m is None:
        raise OSError(f"{r.mask}: cannot read the mask")
    if r.source == "rugd":
        rgb = cv2.cvtColor(m[..., :3], cv2.COLOR_BGR2RGB)
        gt = np.zeros(rgb.shape[:2], bool)
        for col in RUGD_PATH.values():
            gt |= np.all(rgb == col, axis=-1)
        return gt
    ids = m if m.ndim == 2 else m[..., 0]
    if r.source == "camvid":
        return np.isin(ids, CAMVID_PATH)
    if r.source == "umich_curly":
        return np.isin(ids, UMICH_PATH)
    raise ValueError(f"{r.mask}: unknown source {r.source!r} (MANIFEST.md names rugd, camvid, umich_curly)")


def evaluate(d: Path, settings: Settings | None = None, thetas: dict[str, float] | None = None) -> list[dict]:
    """Both methods on every image with ground truth; θ calibrated once per source (one camera).

    ``thetas``: source -> θ to skip the calibration (filled in when given empty)."""
    from server.vision.facade import Vision

    settings = settings or Settings()
    imgs = road_images(d)
    out = []
    for src in sorted({r.source for r in imgs}):
        group = [r for r in imgs if r.source == src]
        rgbs = [read_rgb(r.image) for r in group]
        vis = Vision(settings.vision, settings.quality)
        if thetas is not None and src in thetas:
            vis.theta_deg = theta = thetas[src]
        else:
            theta = vis.calibrate(rgbs)
            if thetas is not None:
                thetas[src] = theta
        for r, rgb in zip(group, rgbs):
            gt = ground_truth(r)
            row: dict[str, Any] = {
                "name": r.name,
                "source": src,
                "shadowed": r.shadowed,
                "theta_deg": theta,
                "has_path": bool(gt[gt.shape[0] // 2 :].any()),
            }
            for method in METHODS:
                mask = vis.mask(rgb, method)
                row[method] = iou_lower_half(mask, gt)
                row[method + "_road_frac"] = road_fraction_lower_half(mask)
            out.append(row)
    return out


def summarise(rows: list[dict]) -> dict[str, dict]:
    """Mean IoU per method over the images with a path: shadowed, not shadowed, all, and per source."""
    groups: dict[str, list[dict]] = {"shadowed": [], "not_shadowed": [], "all": []}
    for r in rows:
        if not r["has_path"]:
            continue
        groups["shadowed" if r["shadowed"] else "not_shadowed"].append(r)
        groups["all"].append(r)
        groups.setdefault(r["source"], []).append(r)
    return {
        name: {"n": len(rs), **{m: round(float(np.mean([r[m] for r in rs])), 3) for m in METHODS}}
        for name, rs in groups.items()
        if rs
    }
