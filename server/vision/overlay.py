"""The camera image as a person sees it: the frame with the road mask tinted, the detected path, the
steering and the image quality drawn on it; the dashboard (web/camera_view.py) and the teleop page
(``GET /api/camera.jpg?overlay=true``) show it."""

from __future__ import annotations

import math

import numpy as np

from server.runtime.snapshot import Snapshot

#: Distance of the overlay's text from the image's edges [px] (clear of the dashboard's rounded corners).
OVERLAY_MARGIN_PX = 12


def draw_camera(snap: Snapshot) -> np.ndarray | None:
    """The latest camera frame with the road mask tinted and the detected path drawn on it."""
    import cv2

    if snap.frame is None:
        return None
    img = np.array(snap.frame.rgb, dtype=np.uint8, copy=True)
    v = snap.vision
    if v is not None and v.mask is not None and v.mask.shape[:2] == img.shape[:2]:
        m = v.mask.astype(bool)
        tint = np.array([40, 120, 255], dtype=np.uint16)
        img[m] = ((img[m].astype(np.uint16) * 3 + tint) // 4).astype(np.uint8)
        if len(v.path_rows):
            pts = (
                np.column_stack([np.asarray(v.path_centers, float), np.asarray(v.path_rows, float)])
                .round()
                .astype(np.int32)
            )
            cv2.polylines(img, [pts.reshape(-1, 1, 2)], False, (255, 40, 40), 2, cv2.LINE_AA)
    h, w = img.shape[:2]
    # steering: an arrow from the bottom centre, turned by the commanded turn rate
    omega = snap.steering[1]
    ang = max(-1.2, min(1.2, omega * 4.0))
    base = (w // 2, h - 6)
    tip = (int(base[0] - math.sin(ang) * h * 0.25), int(base[1] - math.cos(ang) * h * 0.25))
    cv2.arrowedLine(img, base, tip, (255, 230, 0), 2, cv2.LINE_AA, tipLength=0.25)
    label = f"q {snap.image_quality:.2f}  {snap.active_controller}"
    # Inside OVERLAY_MARGIN_PX: the dashboard shows the image with rounded corners, which clipped
    # the first character of a label drawn 6 px from the edge.
    pad = OVERLAY_MARGIN_PX
    (_, th), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, 0.5, 1)
    cv2.putText(img, label, (pad, pad + th), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, label, (pad, pad + th), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    if snap.faults:
        cv2.putText(
            img, ",".join(snap.faults), (pad, h - pad), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 80, 80), 1, cv2.LINE_AA
        )
    return img
