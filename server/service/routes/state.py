"""The robot's state: status, info, the camera frame, and the status as a stream (WebSocket, SSE)."""

from __future__ import annotations

import asyncio
import json

import numpy as np
from fastapi import APIRouter, HTTPException, Query, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import Response, StreamingResponse

from control.fusion import Controller
from server.robot.interfaces import CameraFault
from server.runtime.interface import RuntimeInterface
from server.runtime.snapshot import Mode
from server.service.bodies import errors, teleop_limits
from server.vision.overlay import draw_camera


def router(runtime: RuntimeInterface, links: dict[str, str]) -> APIRouter:
    router = APIRouter()

    @router.get("/api/status", tags=["state"])
    async def status() -> dict:
        """The latest snapshot's summary: mode, running, active_controller, terrain, image_quality,
        steering, pose, gait_cycle, loops, faults and, in sim, true_terrain."""
        return runtime.snapshot().status()

    @router.get("/api/info", tags=["state"])
    async def info() -> dict:
        """What this service is: backend, world, teleop limits, the deadman, viewer links."""
        s = runtime.settings
        return {
            "backend": "sim" if runtime.is_sim else "serial",
            "world": getattr(runtime.world, "name", None),
            "modes": [m.value for m in Mode],
            "controllers": [c.value for c in Controller],
            "faults": [f.value for f in CameraFault] if runtime.is_sim else [],
            "teleop_limits": teleop_limits(s),
            "deadman_s": s.service.deadman_s,
            "links": links,
        }

    @router.get(
        "/api/camera.jpg",
        tags=["state"],
        response_class=Response,
        responses={200: {"content": {"image/jpeg": {}}}, **errors(404, 422)},
    )
    def camera_jpeg(
        overlay: bool = Query(False, description="draw the road mask, path and steering on it"),
    ) -> Response:
        """The latest camera frame as JPEG (404 before the first frame); ``overlay=true``: with the road
        mask (blue tint), the detected path (red), the steering (yellow) and the image quality."""
        import cv2

        snap = runtime.snapshot()
        frame = snap.frame
        if frame is None:
            raise HTTPException(404, detail="camera: no frame yet")
        rgb = draw_camera(snap) if overlay else frame.rgb
        _, buf = cv2.imencode(
            ".jpg",
            np.ascontiguousarray(np.asarray(rgb)[..., ::-1]),
            [cv2.IMWRITE_JPEG_QUALITY, runtime.settings.service.jpeg_quality],
        )
        return Response(buf.tobytes(), media_type="image/jpeg", headers={"X-Frame-Index": str(frame.index)})

    def _period(hz: float | None) -> float:
        top = runtime.settings.service.status_hz
        return 1.0 / min(hz or top, top)

    @router.websocket("/api/stream")
    async def stream(ws: WebSocket, hz: float | None = Query(None, gt=0)) -> None:
        """WebSocket: the status JSON each time the snapshot changed, at most ``hz`` (≤ service.status_hz)."""
        await ws.accept()
        period = _period(hz)
        last = None
        try:
            while True:
                snap = runtime.snapshot()
                if snap is not last:
                    last = snap
                    await ws.send_text(json.dumps(snap.status()))
                await asyncio.sleep(period)
        except (WebSocketDisconnect, RuntimeError, ConnectionError):
            return

    @router.get(
        "/api/events",
        tags=["state"],
        response_class=StreamingResponse,
        responses={200: {"content": {"text/event-stream": {}}}, **errors(422)},
    )
    async def events(request: Request, hz: float | None = Query(None, gt=0)) -> StreamingResponse:
        """Server-sent events: ``data: <status JSON>`` each time the snapshot changed (≤ service.status_hz)."""
        period = _period(hz)

        async def gen():
            last = None
            while not await request.is_disconnected():
                snap = runtime.snapshot()
                if snap is not last:
                    last = snap
                    yield f"data: {json.dumps(snap.status())}\n\n"
                await asyncio.sleep(period)

        return StreamingResponse(gen(), media_type="text/event-stream", headers={"Cache-Control": "no-cache"})

    return router
