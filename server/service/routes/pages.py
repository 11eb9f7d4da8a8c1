"""The pages: an index of the viewers, the teleop page."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import FileResponse, HTMLResponse


def router(links: dict[str, str], static_dir: Path) -> APIRouter:
    router = APIRouter()

    @router.get("/", response_class=HTMLResponse, include_in_schema=False)
    async def index() -> str:
        items = [
            ("Teleop (keyboard, gamepad)", "/teleop"),
            ("REST API (OpenAPI)", "/docs"),
            ("Status (JSON)", "/api/status"),
        ]
        items += list(links.items())
        lis = "".join(f'<li><a href="{u}">{n}</a></li>' for n, u in items)
        return f"<!doctype html><title>hexroad</title><h1>hexroad</h1><ul>{lis}</ul>"

    @router.get("/teleop", include_in_schema=False)
    async def teleop_page() -> FileResponse:
        return FileResponse(static_dir / "teleop.html", media_type="text/html")

    return router
