"""REST API of the running service (FastAPI; OpenAPI and a try-it page at ``/docs``).

Every handler reads the runtime's latest immutable snapshot or hands a command to the runtime; the
runtime's commands are thread-safe and non-blocking and take effect at the next gait tick, so no
request ever waits on the control loops. Bad input (wrong types, unknown modes, speeds beyond the
gait's limits, a corrupt model file) is answered with a 4xx whose ``detail`` names the field, and
changes nothing. ``POST /api/stop`` takes no body and cannot fail validation: stop always works.

Clients must send ``Content-Type: application/json`` with a JSON body (FastAPI does not parse a
body without it). A terrain model is loaded either from a path on the server
(``{"path": "..."}``) or uploaded as the raw file (``Content-Type: application/octet-stream``).
"""

from __future__ import annotations

import asyncio
import json
import math
import tempfile
import time
from pathlib import Path
from typing import Any, Literal

import numpy as np
from fastapi import Body, FastAPI, HTTPException, Query, Request, WebSocket, WebSocketDisconnect
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, Response, StreamingResponse
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel, ConfigDict, Field

from server.resources import STATIC_DIR as _STATIC_DIR
from server.config.settings import Settings
from server.learning.session import LEARNING_ACTIONS
from server.runtime.snapshot import CONTROLLERS, MODES

STATIC_DIR = _STATIC_DIR
FAULT_KINDS = ("lens_covered", "darkness", "overexposure", "no_frames")

Mode = Literal[MODES]  # type: ignore[valid-type]
Controller = Literal[CONTROLLERS]  # type: ignore[valid-type]
FaultKind = Literal[FAULT_KINDS]  # type: ignore[valid-type]


class _Body(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class ModeBody(_Body):
    mode: Mode = Field(description="idle | teleop | autonomous | learning")


class ControllerBody(_Body):
    controller: Controller = Field(description="visual | tactile | fused: what autonomous mode steers with")


class TeleopBody(_Body):
    speed: float = Field(description="Forward speed [m/s], within ± teleop_limits.speed (GET /api/info)")
    turn_rate: float = Field(0.0, description="Turn rate [rad/s], CCW positive, within ± teleop_limits.turn_rate")


class FaultBody(_Body):
    kind: FaultKind | None = Field(description="Camera fault to inject; null clears every fault")
    seconds: float | None = Field(None, gt=0, description="Duration [s]; null = until cleared")


class PushBody(_Body):
    yaw_deg: float = Field(ge=-180, le=180, description="Yaw disturbance [deg], CCW positive (\"turned by hand\")")


class PlaceBody(_Body):
    x: float = Field(description="[m] world frame")
    y: float = Field(description="[m] world frame")
    heading_deg: float = Field(0.0, ge=-360, le=360, description="[deg] CCW from +x")


class LearningStartBody(_Body):
    terrains: list[str] = Field(
        min_length=2, description="Sub-terrain labels in the order they are walked, Table 5.1 naming: 'grass', 'grass-asphalt' (left legs - right legs)"
    )
    cycles: int | None = Field(None, ge=1, description="Straight gait cycles per terrain; null = learning.cycles_per_terrain")
    drive: Literal["semi-autonomous", "manual"] | None = Field(None, description="Who walks the robot; null = learning.drive")
    out: str | None = Field(
        None, min_length=1, description="Session directory under learning.out_root (a relative name, no '..'); null = <world>-<UTC time>"
    )


LearningAction = Literal[LEARNING_ACTIONS]  # type: ignore[valid-type]


class TerrainModelPath(_Body):
    path: str = Field(min_length=1, description="Path of a terrain model file on the server")


def teleop_limits(settings: Settings) -> dict[str, float]:
    """Largest teleop speed [m/s] and turn rate [rad/s] the gait can do: its largest advance and yaw
    per half cycle (gait.max_step_m, gait.max_turn_deg) over the nominal half-cycle duration."""
    from server.config.gait import gait_params

    half = gait_params(settings).half_cycle_s
    return {
        "speed": settings.gait.max_step_m / half,
        "turn_rate": math.radians(settings.gait.max_turn_deg) / half,
    }


def _field_errors(errors: list[dict], request_locs: bool = True) -> tuple[str, list[dict]]:
    """``field: message`` of the first error, and all of them; ``request_locs``: drop the leading
    "body"/"query"/"path" of FastAPI's request validation."""
    out = []
    for e in errors:
        loc = [str(p) for p in e.get("loc", ())]
        if request_locs and loc and loc[0] in ("body", "query", "path", "header"):
            loc = loc[1:]
        field = ".".join(loc) or "body"
        msg = str(e.get("msg", "invalid")).removeprefix("Value error, ")
        out.append({"field": field, "message": msg})
    first = out[0] if out else {"field": "body", "message": "invalid"}
    return f"{first['field']}: {first['message']}", out


def create_app(runtime: Any, *, links: dict[str, str] | None = None, static_dir: Path = STATIC_DIR) -> FastAPI:
    """The FastAPI app over ``runtime`` (a server.runtime.supervisor.Runtime or anything with its contract).

    ``links``: URLs of the other viewers (dashboard, rerun) shown by ``GET /`` and ``/api/info``.
    """
    app = FastAPI(
        title="hexroad",
        summary="Road-following supervisor for a PhantomX hexapod: REST API",
        description=__doc__,
        version="0.1.0",
    )
    app.state.runtime = runtime
    app.state.links = dict(links or {})
    upload_dir = Path(tempfile.mkdtemp(prefix="hexroad-models-"))

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        detail, errors = _field_errors(list(exc.errors()))
        if detail.startswith("body:") and "json" not in request.headers.get("content-type", ""):
            detail += " (send a JSON body with Content-Type: application/json)"
        return JSONResponse(status_code=422, content={"detail": detail, "errors": errors})

    @app.exception_handler(ValueError)
    async def _value_error(request: Request, exc: ValueError) -> JSONResponse:
        return JSONResponse(status_code=422, content={"detail": str(exc)})

    def _sim_only(what: str) -> None:
        if not runtime.is_sim:
            raise HTTPException(409, detail=f"{what}: only on the simulated robot")

    def _ok(command: str, **extra: Any) -> dict:
        return {"ok": True, "command": command, "applies": "at the next gait tick", **extra}

    # -- pages ------------------------------------------------------------------------------
    @app.get("/", response_class=HTMLResponse, include_in_schema=False)
    async def index() -> str:
        items = [("Teleop (keyboard, gamepad)", "/teleop"), ("REST API (OpenAPI)", "/docs"), ("Status (JSON)", "/api/status")]
        items += [(k, v) for k, v in app.state.links.items()]
        lis = "".join(f'<li><a href="{u}">{n}</a></li>' for n, u in items)
        return f"<!doctype html><title>hexroad</title><h1>hexroad</h1><ul>{lis}</ul>"

    @app.get("/teleop", include_in_schema=False)
    async def teleop_page() -> FileResponse:
        return FileResponse(static_dir / "teleop.html", media_type="text/html")

    if static_dir.is_dir():
        app.mount("/static", StaticFiles(directory=static_dir), name="static")

    # -- state ------------------------------------------------------------------------------
    @app.get("/api/status", tags=["state"])
    async def status() -> dict:
        """The latest snapshot's summary: mode, running, active_controller, terrain, image_quality,
        steering, pose, gait_cycle, loops, faults and, in sim, true_terrain."""
        return runtime.snapshot().status()

    @app.get("/api/info", tags=["state"])
    async def info() -> dict:
        """What this service is: backend, world, teleop limits, the deadman, viewer links."""
        s = runtime.settings
        return {
            "backend": "sim" if runtime.is_sim else "serial",
            "world": getattr(runtime.world, "name", None),
            "modes": list(MODES),
            "controllers": list(CONTROLLERS),
            "faults": list(FAULT_KINDS) if runtime.is_sim else [],
            "teleop_limits": teleop_limits(s),
            "deadman_s": s.service.deadman_s,
            "links": app.state.links,
        }

    @app.get("/api/camera.jpg", tags=["state"], response_class=Response)
    def camera_jpeg() -> Response:
        """The latest camera frame as JPEG (404 before the first frame)."""
        import cv2

        frame = runtime.snapshot().frame
        if frame is None:
            raise HTTPException(404, detail="camera: no frame yet")
        ok, buf = cv2.imencode(".jpg", np.ascontiguousarray(frame.rgb[..., ::-1]), [cv2.IMWRITE_JPEG_QUALITY, runtime.settings.service.jpeg_quality])
        return Response(buf.tobytes(), media_type="image/jpeg", headers={"X-Frame-Index": str(frame.index)})

    # -- commands ---------------------------------------------------------------------------
    @app.post("/api/start", tags=["commands"])
    async def start() -> dict:
        """Start walking in the current mode."""
        runtime.start()
        return _ok("start")

    @app.post("/api/stop", tags=["commands"])
    async def stop() -> dict:
        """Halt the gait within one tick. Takes no body; always accepted."""
        runtime.stop()
        return _ok("stop")

    @app.api_route("/api/mode", methods=["PUT", "POST"], tags=["commands"])
    async def set_mode(body: ModeBody) -> dict:
        runtime.set_mode(body.mode)
        return _ok("mode", mode=body.mode)

    @app.api_route("/api/controller", methods=["PUT", "POST"], tags=["commands"])
    async def set_controller(body: ControllerBody) -> dict:
        runtime.set_controller(body.controller)
        return _ok("controller", controller=body.controller)

    @app.post("/api/teleop", tags=["commands"])
    async def teleop(body: TeleopBody) -> dict:
        """Speed and turn rate for teleop mode. Deadman: both fall back to 0 after
        ``service.deadman_s`` without a new command, so a client repeats it while driving."""
        lim = teleop_limits(runtime.settings)
        for name, value, unit in (("speed", body.speed, "m/s"), ("turn_rate", body.turn_rate, "rad/s")):
            if abs(value) > lim[name] * (1 + 1e-9):
                raise HTTPException(
                    422, detail=f"{name}: {value:g} {unit} is beyond the gait's limit ±{lim[name]:.4g} {unit} (gait.max_step_m, gait.max_turn_deg per half cycle)"
                )
        runtime.teleop(body.speed, body.turn_rate)
        return _ok("teleop", speed=body.speed, turn_rate=body.turn_rate)

    # -- parameters -------------------------------------------------------------------------
    @app.get("/api/params", tags=["parameters"])
    async def get_params() -> dict:
        """Every parameter, by section (see docs/parameters.md)."""
        return runtime.get_params()

    @app.patch("/api/params", tags=["parameters"])
    async def patch_params(changes: dict[str, dict[str, Any]] = Body(examples=[{"tactile": {"kp": 0.4}}])) -> dict:
        """Change parameters: ``{"section": {"field": value}}``, validated as a whole; returns the new values."""
        new = runtime.set_params(changes)
        changed = {sec: {k: new.get(sec, {}).get(k, v) for k, v in fields.items()} for sec, fields in changes.items()}
        return {"ok": True, "changed": changed, "applies": "at the next gait tick (gait and simulator geometry: at the next start of the service)"}

    @app.post("/api/terrain-model", tags=["parameters"])
    async def terrain_model(request: Request) -> dict:
        """Load a terrain model: JSON ``{"path": "..."}`` (a file on the server) or the file itself
        as the body with ``Content-Type: application/octet-stream``. A bad file keeps the old model."""
        ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
        if ctype == "application/octet-stream":
            limit = runtime.settings.service.upload_max_bytes
            data = bytearray()
            async for chunk in request.stream():
                data += chunk
                if len(data) > limit:
                    raise HTTPException(413, detail=f"file: larger than service.upload_max_bytes = {limit}")
            if not data:
                raise HTTPException(422, detail="file: empty upload")
            name = request.headers.get("x-filename", "upload.skops")
            path = upload_dir / f"{int(time.time() * 1000)}-{Path(name).name}"
            path.write_bytes(bytes(data))
            try:
                await asyncio.to_thread(runtime.load_terrain_model, path)
            except ValueError:
                path.unlink(missing_ok=True)
                raise
            return _ok("terrain-model", path=str(path), uploaded_bytes=len(data))
        if ctype != "application/json":
            raise HTTPException(415, detail="body: send JSON {\"path\": ...} or the file as application/octet-stream")
        try:
            raw = await request.json()
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise HTTPException(422, detail=f"body: invalid JSON: {e}") from None
        try:
            body = TerrainModelPath.model_validate(raw)
        except Exception as e:
            detail, errors = _field_errors(e.errors(), request_locs=False)  # type: ignore[attr-defined]
            return JSONResponse(status_code=422, content={"detail": detail, "errors": errors})
        await asyncio.to_thread(runtime.load_terrain_model, Path(body.path))
        return _ok("terrain-model", path=body.path)

    # -- learning (§4.4.4) ------------------------------------------------------------------
    @app.get("/api/learning", tags=["learning"])
    async def learning_state() -> dict:
        """The learning wizard: state (place, collect, ask, ready, training, done, failed,
        cancelled), terrain, progress, message, files; ``{"state": null}`` before the first session."""
        session = getattr(runtime, "learning", None)
        return session.view() if session is not None else {"state": None}

    @app.post("/api/learning/start", tags=["learning"])
    async def learning_start(body: LearningStartBody) -> dict:
        """Start a session: the robot stands until it is placed on the first terrain."""
        out = None
        if body.out is not None:  # a client may name a session, not write anywhere on the server
            rel = Path(body.out)
            if rel.is_absolute() or ".." in rel.parts:
                raise HTTPException(422, detail=f"out: {body.out!r} must be a relative name under learning.out_root, without '..'")
            out = Path(runtime.settings.learning.out_root) / rel
        view = await asyncio.to_thread(runtime.start_learning, body.terrains, body.cycles, body.drive, out)
        return {"ok": True, "learning": view}

    @app.post("/api/learning/{action}", tags=["learning"])
    async def learning_action(action: LearningAction) -> dict:
        """The user's step: ``placed`` (the robot stands on the terrain: walk and record), ``place``
        (sim: put it there), ``repeat`` (discard the round), ``more`` (keep it, another round of the
        same terrain), ``next``, ``train``, ``cancel``."""
        view = await asyncio.to_thread(runtime.learning_action, action)
        return {"ok": True, "learning": view}

    # -- simulation -------------------------------------------------------------------------
    @app.post("/api/sim/fault", tags=["simulation"])
    async def sim_fault(body: FaultBody) -> dict:
        """Inject a camera fault (lens_covered, darkness, overexposure, no_frames) or clear (kind null)."""
        _sim_only("fault")
        runtime.inject_fault(body.kind, body.seconds)
        return _ok("fault", kind=body.kind, seconds=body.seconds)

    @app.post("/api/sim/push", tags=["simulation"])
    async def sim_push(body: PushBody) -> dict:
        """Turn the robot by hand: a yaw disturbance [deg]."""
        _sim_only("push")
        runtime.push(body.yaw_deg)
        return _ok("push", yaw_deg=body.yaw_deg)

    @app.post("/api/sim/place", tags=["simulation"])
    async def sim_place(body: PlaceBody) -> dict:
        """Put the robot at (x, y) with a heading; must be on the map."""
        _sim_only("place")
        world = runtime.world
        if world is not None and not world.contains(body.x, body.y):
            x0, y0, x1, y1 = world.bounds
            field = "x" if not (x0 <= body.x <= x1) else "y"
            raise HTTPException(422, detail=f"{field}: ({body.x}, {body.y}) is off the map x {x0:.2f}..{x1:.2f}, y {y0:.2f}..{y1:.2f}")
        runtime.place(body.x, body.y, body.heading_deg)
        return _ok("place", x=body.x, y=body.y, heading_deg=body.heading_deg)

    # -- streams ----------------------------------------------------------------------------
    def _period(hz: float | None) -> float:
        top = runtime.settings.service.status_hz
        return 1.0 / min(hz or top, top)

    @app.websocket("/api/stream")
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

    @app.get("/api/events", tags=["state"])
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

    return app
