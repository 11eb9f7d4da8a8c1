"""The shared real road photographs (../shared/data/roads): loading, ground truth, IoU evaluation.

The folder is never part of the repository; ``roads_dir()`` is None when it is absent and the
tests using it skip. Run from the repository root for
the table of docs/vision.md:
``.venv/bin/python tests/perception/vision/vision_roads.py [shadow_pair|seed]`` (the mask model).
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[3]

RUGD_PATH = {
    "asphalt": (64, 64, 64),
    "concrete": (101, 101, 11),
    "gravel": (255, 128, 0),
    "dirt": (108, 64, 20),
    "sand": (255, 229, 204),
}
CAMVID_PATH = (3, 4)  # Road, Pavement (MANIFEST.md)
UMICH_PATH = (0, 1, 14, 16)  # road, sidewalk, crosswalk, gravel (MANIFEST.md)


def roads_dir() -> Path | None:
    d = Path(os.environ.get("HEXROAD_ROADS_DIR", REPO / ".." / "shared" / "data" / "roads"))
    return d if (d / "index.csv").is_file() else None


@dataclass(frozen=True)
class RoadImage:
    name: str
    source: str  # rugd, camvid, umich_curly
    image: Path
    mask: Path
    shadowed: bool


def road_images(d: Path) -> list[RoadImage]:
    out = []
    with open(d / "index.csv", newline="") as f:
        for row in csv.DictReader(f):
            if row["role"] != "image" or not row["mask"]:
                continue
            shadow = row["shadow"].strip().lower()
            shadowed = shadow.startswith(("yes", "partial", "cast"))
            out.append(
                RoadImage(Path(row["file"]).stem, row["file"].split("/")[0], d / row["file"], d / row["mask"], shadowed)
            )
    return out


def read_rgb(p: Path) -> np.ndarray:
    bgr = cv2.imread(str(p), cv2.IMREAD_COLOR)
    if bgr is None:
        raise OSError(f"{p}: cannot read")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def ground_truth(r: RoadImage) -> np.ndarray:
    """bool (H, W): path pixels by the MANIFEST's class ids."""
    m = cv2.imread(str(r.mask), cv2.IMREAD_UNCHANGED)
    assert m is not None, f"{r.mask}: cannot read"
    if r.source == "rugd":
        rgb = cv2.cvtColor(m[..., :3], cv2.COLOR_BGR2RGB)
        gt = np.zeros(rgb.shape[:2], bool)
        for col in RUGD_PATH.values():
            gt |= np.all(rgb == col, axis=-1)
        return gt
    if r.source == "camvid":
        return np.isin(m if m.ndim == 2 else m[..., 0], CAMVID_PATH)
    ids = m if m.ndim == 2 else m[..., 0]
    return np.isin(ids, UMICH_PATH)


def iou_lower_half(pred: np.ndarray, gt: np.ndarray) -> float | None:
    """IoU of road masks in the lower half of the image; None when neither has road there."""
    h = gt.shape[0]
    p, g = pred[h // 2 :] > 0, gt[h // 2 :]
    union = np.count_nonzero(p | g)
    if not np.any(g):
        return None
    return np.count_nonzero(p & g) / union


def evaluate(d: Path, settings=None, thetas: dict | None = None) -> list[dict]:
    """Both methods on every image with ground truth; θ calibrated once per source (one camera).

    ``thetas``: source -> θ to skip the calibration (filled in when given empty).
    """
    from server.config.settings import Settings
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
            row = {
                "name": r.name,
                "source": src,
                "shadowed": r.shadowed,
                "theta_deg": theta,
                "has_path": bool(gt[gt.shape[0] // 2 :].any()),
            }
            for method in ("colour", "intrinsic"):
                mask = vis.mask(rgb, method)
                row[method] = iou_lower_half(mask, gt)
                row[method + "_road_frac"] = float(
                    np.count_nonzero(mask[mask.shape[0] // 2 :]) / mask[mask.shape[0] // 2 :].size
                )
            out.append(row)
    return out


def table(rows: list[dict]) -> str:
    lines = ["| images | n | colour IoU | intrinsic IoU |", "|---|---|---|---|"]
    groups = [
        ("shadowed", lambda r: r["shadowed"]),
        ("not shadowed", lambda r: not r["shadowed"]),
        ("all", lambda r: True),
    ]
    for name, sel in groups:
        rs = [r for r in rows if sel(r) and r["has_path"]]
        if rs:
            c = np.mean([r["colour"] for r in rs])
            i = np.mean([r["intrinsic"] for r in rs])
            lines.append(f"| {name} | {len(rs)} | {c:.3f} | {i:.3f} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    import sys

    from server.config.settings import Settings

    d = roads_dir()
    if d is None:
        raise SystemExit("no ../shared/data/roads (set HEXROAD_ROADS_DIR)")
    settings = Settings()
    if len(sys.argv) > 1:  # the intrinsic mask model: shadow_pair (default) or seed
        settings.vision.mask_model = sys.argv[1]
    rows = evaluate(d, settings)
    for r in rows:
        print(
            f"{r['source']:12s} {r['name']:22s} shadow={int(r['shadowed'])} θ={r['theta_deg']:5.1f} "
            f"colour={r['colour'] if r['colour'] is None else round(r['colour'], 3)} "
            f"intrinsic={r['intrinsic'] if r['intrinsic'] is None else round(r['intrinsic'], 3)} "
            f"frac c={r['colour_road_frac']:.2f} i={r['intrinsic_road_frac']:.2f}"
        )
    print(table(rows))
