"""The pages: an index of the viewers, the teleop page, the API docs (Swagger UI)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from fastapi import APIRouter, Request
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import FileResponse, HTMLResponse

#: Swagger UI's files (swagger-ui-dist, as the fastapi-swagger package ships them), served by the
#: service at ``SWAGGER_URL`` so that /docs works without internet (FastAPI's own /docs uses a CDN).
SWAGGER_DIR = Path(str(resources.files("fastapi_swagger") / "resources"))
SWAGGER_URL = "/swagger-ui"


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


def docs_router(openapi_url: str, title: str) -> APIRouter:
    """``GET /docs``: Swagger UI over ``openapi_url``, its JS and CSS from ``SWAGGER_URL``."""
    router = APIRouter()

    @router.get("/docs", include_in_schema=False)
    async def docs(request: Request) -> HTMLResponse:
        root = request.scope.get("root_path", "").rstrip("/")
        return get_swagger_ui_html(
            openapi_url=root + openapi_url,
            title=f"{title} - Swagger UI",
            swagger_js_url=f"{root}{SWAGGER_URL}/swagger-ui-bundle.js",
            swagger_css_url=f"{root}{SWAGGER_URL}/swagger-ui.css",
            swagger_favicon_url=f"{root}{SWAGGER_URL}/favicon-32x32.png",
            swagger_ui_parameters={"validatorUrl": None},  # no call to the online validator
        )

    return router
