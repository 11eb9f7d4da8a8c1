"""The dashboard's camera image (the frame with the road mask, detected path and steering drawn on
it, sent at ``service.dashboard_image_hz`` at most) and the state as markdown."""

from __future__ import annotations

from typing import Any

import numpy as np

from server.runtime.interface import RuntimeInterface
from server.runtime.snapshot import Snapshot
from server.vision.overlay import OVERLAY_MARGIN_PX, draw_camera

__all__ = ["OVERLAY_MARGIN_PX", "CameraView", "StatusView", "draw_camera", "status_markdown"]


def status_markdown(snap: Snapshot) -> str:
    """The runtime's state as a markdown list: mode, controllers, terrain, steering, pose, loops."""
    s = snap.status()
    pose = s["pose"]
    loops = " · ".join(
        f"{k} {v['rate_hz']:.1f}/{v['target_hz']:.0f} Hz (late p99 {v['lateness_p99_ms']:.1f} ms)"
        + (f", world at {v['real_time_factor']:.2f}x real time" if v.get("real_time_factor", 1.0) < 0.95 else "")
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
