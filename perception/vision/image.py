"""Checks and conversions shared by the vision functions.

Every function of ``perception.vision`` takes images as **RGB** uint8 arrays of shape (H, W, 3),
the convention of the robot's camera interface (``server.robot.interfaces.Frame.rgb``). OpenCV's
``cv2.imread`` gives BGR: the conversion belongs to the I/O boundary (the command line), never here.
"""

from __future__ import annotations

import numpy as np


class ImageError(ValueError):
    """An image that cannot be processed (wrong shape, wrong type, empty); the message says why."""


def check_rgb(rgb: np.ndarray, name: str = "image") -> np.ndarray:
    """``rgb`` as a C-contiguous uint8 (H, W, 3) array, or ImageError naming the problem.

    Accepts any integer or float array with values in 0..255 of the right shape; rejects
    one-channel, four-channel, zero-size and non-numeric input.
    """
    if not isinstance(rgb, np.ndarray):
        raise ImageError(f"{name}: expected a numpy array, got {type(rgb).__name__}")
    if rgb.ndim == 2:
        raise ImageError(f"{name}: one-channel image {rgb.shape}; an RGB image (H, W, 3) is needed")
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ImageError(f"{name}: shape {rgb.shape}; an RGB image (H, W, 3) is needed")
    if rgb.shape[0] == 0 or rgb.shape[1] == 0:
        raise ImageError(f"{name}: zero-size image {rgb.shape}")
    if rgb.dtype != np.uint8:
        if not (np.issubdtype(rgb.dtype, np.integer) or np.issubdtype(rgb.dtype, np.floating)):
            raise ImageError(f"{name}: dtype {rgb.dtype}; uint8 RGB is needed")
        if not np.all(np.isfinite(rgb)):
            raise ImageError(f"{name}: contains NaN or infinite values")
        rgb = np.clip(np.rint(rgb), 0, 255).astype(np.uint8)
    return np.ascontiguousarray(rgb)


def bottom_centre(
    shape: tuple[int, ...], width_frac: float, height_frac: float, centre: float = 0.5
) -> tuple[slice, slice]:
    """Row and column slices of the region at the bottom centre of an image of ``shape``.

    The region the robot stands in front of: ``width_frac`` of the width, centred, and the bottom
    ``height_frac`` of the height (§4.3.1: "the road is in the middle of the lower part of the
    image"). ``centre`` moves it sideways (its middle at that fraction of the width, kept inside
    the image): astride a border the road is beside the robot, not in front of it. Never empty
    for a non-empty image.
    """
    h, w = int(shape[0]), int(shape[1])
    rw = max(1, int(round(w * width_frac)))
    rh = max(1, int(round(h * height_frac)))
    x0 = int(np.clip(np.floor(centre * w - rw / 2), 0, w - rw))  # centre 0.5: (w - rw) // 2
    return slice(h - rh, h), slice(x0, x0 + rw)
