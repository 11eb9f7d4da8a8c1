"""Commands and parameters: start, stop, mode, controller, teleop, settings, the terrain model."""

from __future__ import annotations

import asyncio
import json
import tempfile
import time
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, Body, HTTPException, Request
from fastapi.responses import JSONResponse

from server.runtime.interface import RuntimeInterface
from server.service.bodies import (
    ControllerBody,
    ModeBody,
    TeleopBody,
    TerrainModelPath,
    errors,
    field_errors,
    ok,
    teleop_limits,
)


def router(runtime: RuntimeInterface) -> APIRouter:
    router = APIRouter()
    upload_dir = Path(tempfile.mkdtemp(prefix="hexroad-models-"))

    @router.post("/api/start", tags=["commands"])
    async def start() -> dict:
        """Follow the road: from idle or teleop autonomous mode is taken; learning keeps learning."""
        runtime.start()
        return ok("start")

    @router.post("/api/stop", tags=["commands"])
    async def stop() -> dict:
        """Halt the gait within one tick. Takes no body; always accepted."""
        runtime.stop()
        return ok("stop")

    async def set_mode(body: ModeBody) -> dict:
        runtime.set_mode(body.mode)
        return ok("mode", mode=body.mode)

    async def set_controller(body: ControllerBody) -> dict:
        runtime.set_controller(body.controller)
        return ok("controller", controller=body.controller)

    for method in ("PUT", "POST"):  # a route per method: one route for both gives both one operationId
        router.add_api_route("/api/mode", set_mode, methods=[method], tags=["commands"], responses=errors(422))
        router.add_api_route(
            "/api/controller", set_controller, methods=[method], tags=["commands"], responses=errors(422)
        )

    @router.post("/api/teleop", tags=["commands"], responses=errors(422))
    async def teleop(body: TeleopBody) -> dict:
        """Speed and turn rate for teleop mode. Deadman: both fall back to 0 after
        ``service.deadman_s`` without a new command, so a client repeats it while driving."""
        lim = teleop_limits(runtime.settings)
        for name, value, unit in (("speed", body.speed, "m/s"), ("turn_rate", body.turn_rate, "rad/s")):
            if abs(value) > lim[name] * (1 + 1e-9):
                raise HTTPException(
                    422,
                    detail=(
                        f"{name}: {value:g} {unit} is beyond the gait's limit ±{lim[name]:.4g} {unit} "
                        "(gait.max_step_m, gait.max_turn_deg per half cycle)"
                    ),
                )
        runtime.teleop(body.speed, body.turn_rate)
        return ok("teleop", speed=body.speed, turn_rate=body.turn_rate)

    @router.get("/api/params", tags=["parameters"])
    async def get_params() -> dict:
        """Every parameter, by section (see docs/parameters.md)."""
        return runtime.get_params()

    @router.patch("/api/params", tags=["parameters"], responses=errors(422))
    async def patch_params(
        changes: Annotated[dict[str, dict[str, Any]], Body(examples=[{"tactile": {"kp": 0.4}}])],
    ) -> dict:
        """Change parameters: ``{"section": {"field": value}}``, validated as a whole; returns the new values."""
        new = runtime.set_params(changes)
        changed = {sec: {k: new.get(sec, {}).get(k, v) for k, v in fields.items()} for sec, fields in changes.items()}
        return {
            "ok": True,
            "changed": changed,
            "applies": "at the next gait tick (gait and simulator geometry: at the next start of the service)",
        }

    @router.post("/api/terrain-model", tags=["parameters"], response_model=None, responses=errors(413, 415, 422))
    async def terrain_model(request: Request) -> dict[str, Any] | JSONResponse:
        """Load a terrain model: JSON ``{"path": "..."}`` (a file on the server) or the file itself
        as the body with ``Content-Type: application/octet-stream``. A bad file keeps the old model."""
        ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
        if ctype == "application/octet-stream":
            limit = runtime.settings.service.upload_max_bytes
            declared = request.headers.get("content-length", "")
            if declared.isdigit() and int(declared) > limit:  # refused before a byte is read
                raise HTTPException(
                    413, detail=f"file: {declared} bytes, larger than service.upload_max_bytes = {limit}"
                )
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
            return ok("terrain-model", path=str(path), uploaded_bytes=len(data))
        if ctype != "application/json":
            raise HTTPException(415, detail='body: send JSON {"path": ...} or the file as application/octet-stream')
        try:
            raw = await request.json()
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise HTTPException(422, detail=f"body: invalid JSON: {e}") from None
        try:
            body = TerrainModelPath.model_validate(raw)
        except Exception as e:
            detail, errors = field_errors(e.errors(), request_locs=False)  # type: ignore[attr-defined]
            return JSONResponse(status_code=422, content={"detail": detail, "errors": errors})
        await asyncio.to_thread(runtime.load_terrain_model, Path(body.path))
        return ok("terrain-model", path=body.path)

    @router.get("/api/terrain-model", tags=["parameters"])
    async def terrain_model_info() -> dict[str, Any]:
        """The terrain model in use: ``source`` (shipped, file, learned: the wizard's), ``path``,
        ``terrains`` (the sub-terrains it tells apart), ``card`` (what it was trained on, its
        validation accuracy, date, robot, feature version, settings hash: ``card`` "stored", or
        "derived" from an older file's metadata; docs/learning.md); ``{"source": null}`` without one."""
        return runtime.snapshot().terrain_model or {"source": None}

    @router.post("/api/terrain-model/shipped", tags=["parameters"])
    async def terrain_model_shipped() -> dict[str, Any]:
        """Revert to the shipped terrain model (after the wizard's, or a loaded one, replaced it)."""
        await asyncio.to_thread(runtime.load_terrain_model, None)
        return ok("terrain-model", source="shipped")

    return router
