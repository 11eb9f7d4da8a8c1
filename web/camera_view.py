"""The dashboard's camera image (the frame with the road mask, detected path and steering drawn on
it, sent at ``service.dashboard_image_hz`` at most) and the state as markdown."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from server.runtime.interface import RuntimeInterface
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


def status_markdown(snap: Snapshot) -> str:
    """The runtime's state as a markdown list: mode, controllers, terrain, steering, pose, loops."""
    s = snap.status()
    pose = s["pose"]
    loops = " · ".join(
        f"{k} {v['rate_hz']:.1f}/{v['target_hz']:.0f} Hz (late p99 {v['lateness_p99_ms']:.1f} ms)"
        for k, v in s["loops"].items()
    )
    rows = [
        ("mode", f"**{s['mode']}** ({s['controller']})" + (" — walking" if s["running"] else " — halted")),
        ("active controller", f"**{s['active_controller']}**"),
        (
            "terrain predicted / true",
            f"**{s['terrain']}** / {s['true_terrain'] or '–'} ({s['true_sub_terrain'] or '–'})",
        ),
        ("image quality", f"{s['image_quality']:.2f}"),
        (
            "steering",
            f"v {s['steering']['v']:.3f} m/s, ω {s['steering']['omega']:+.3f} rad/s "
            f"(tactile {s['tactile_steering']:+.3f})",
        ),
        ("pose", "–" if pose is None else f"x {pose['x']:.2f} m, y {pose['y']:.2f} m, {pose['heading_deg']:.0f}°"),
        ("gait", f"cycle {s['gait_cycle']}, phase {s['phase'] or '–'}, bus {s['bus_health']}"),
        ("loops", loops or "–"),
        ("faults", ", ".join(s["faults"]) or "none"),
    ]
    return "\n".join(f"- {k}: {v}" for k, v in rows)


class CameraView:
    """The "Camera" folder's image, rate-limited, drawn only for a new frame."""

    def __init__(self, gui: Any, runtime: RuntimeInterface) -> None:
        cam = runtime.settings.camera
        self._period = 1.0 / runtime.settings.service.dashboard_image_hz
        self._last_frame = -1
        self._last_image = 0.0
        with gui.add_folder("Camera"):
            self._image = gui.add_image(
                np.zeros((cam.height, cam.width, 3), np.uint8),
                label="camera: road mask (blue), path (red), steering (yellow)",
                format="jpeg",
                jpeg_quality=runtime.settings.service.jpeg_quality,
            )

    def update(self, snap: Snapshot, now: float) -> bool:
        """Send the snapshot's frame if it is new and the last one is old enough; True if sent."""
        if snap.frame is None or snap.frame.index == self._last_frame or now - self._last_image < self._period:
            return False
        img = draw_camera(snap)
        if img is None:
            return False
        self._image.image = img
        self._last_frame = snap.frame.index
        self._last_image = now
        return True


class StatusView:
    """The "State" folder: ``status_markdown`` of each snapshot, sent when it changed."""

    def __init__(self, gui: Any) -> None:
        with gui.add_folder("State"):
            self._status = gui.add_markdown("")

    def update(self, snap: Snapshot) -> None:
        """Show the snapshot's state when its text changed."""
        text = status_markdown(snap)
        if text != self._status.content:
            self._status.content = text
