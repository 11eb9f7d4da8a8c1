"""Intersection over union of road masks (the figure of the real-photo and simulated-frame benches)."""

from __future__ import annotations

import numpy as np


def iou_lower_half(pred: np.ndarray, truth: np.ndarray) -> float | None:
    """IoU of two road masks (non-zero = road) in the lower half of the image; None when the ground
    truth has no road there (an image without a path has no IoU: it is a negative)."""
    if pred.shape[:2] != truth.shape[:2]:
        raise ValueError(f"mask shapes differ: {pred.shape[:2]} vs {truth.shape[:2]}")
    h = truth.shape[0]
    p, g = pred[h // 2 :] > 0, truth[h // 2 :] > 0
    if not np.any(g):
        return None
    return np.count_nonzero(p & g) / np.count_nonzero(p | g)


def road_fraction_lower_half(mask: np.ndarray) -> float:
    """The fraction of the lower half's pixels a mask calls road."""
    low = mask[mask.shape[0] // 2 :]
    return float(np.count_nonzero(low) / low.size)
