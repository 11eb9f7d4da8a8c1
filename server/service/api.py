"""REST API of the running service (FastAPI; OpenAPI and a try-it page at ``/docs``, which works offline).

Every handler reads the runtime's latest immutable snapshot or hands a command to the runtime; the
runtime's commands are thread-safe and non-blocking and take effect at the next gait tick, so no
request ever waits on the control loops. Bad input (wrong types, unknown modes, speeds beyond the
gait's limits, a corrupt model file) is answered with a 4xx whose ``detail`` names the field, and
changes nothing. ``POST /api/stop`` takes no body and cannot fail validation: stop always works.

Clients must send ``Content-Type: application/json`` with a JSON body (FastAPI does not parse a
body without it). A terrain model is loaded either from a path on the server
(``{"path": "..."}``) or uploaded as the raw file (``Content-Type: application/octet-stream``).

Access (server/service/auth.py): open on loopback; bound elsewhere, every request but
``GET /api/status`` needs the token, as ``Authorization: Bearer <token>`` or the cookie a page opened
with ``?token=<token>`` sets.
"""

from __future__ import annotations

from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.exception_handlers import http_exception_handler
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from fastapi.staticfiles import StaticFiles
from starlette.exceptions import HTTPException as StarletteHTTPException

from server.resources import STATIC_DIR
from server.runtime.interface import RuntimeInterface
from server.service import dashboard_proxy
from server.service.auth import TokenGate
from server.service.bodies import field_errors, teleop_limits
from server.service.routes import commands, learning, pages, sim, state

__all__ = ["STATIC_DIR", "create_app", "teleop_limits"]


def create_app(
    runtime: RuntimeInterface,
    *,
    links: dict[str, str] | None = None,
    static_dir: Path = STATIC_DIR,
    token: str | None = None,
    upstream: dict[str, str] | None = None,
) -> FastAPI:
    """The FastAPI app over ``runtime`` (server.runtime.interface.RuntimeInterface).

    ``links``: URLs of the other viewers (dashboard, rerun) shown by ``GET /`` and ``/api/info``;
    the service fills it in once they listen. ``token``: every request but ``GET /api/status`` needs
    it (server.service.auth.TokenGate); None = open (loopback). ``upstream``: where the
    ``/dashboard/`` proxy finds viser (server.service.dashboard_proxy), filled in once it listens.
    """
    app = FastAPI(
        title="hexroad",
        summary="Road-following supervisor for a PhantomX hexapod: REST API",
        description=__doc__,
        version="0.1.0",
        docs_url=None,  # pages.docs_router: Swagger UI from the service's own files, not a CDN
        redoc_url=None,  # ReDoc would load from a CDN: one offline docs page is enough
    )
    app.state.runtime = runtime
    app.state.links = links if links is not None else {}
    app.state.upstream = upstream if upstream is not None else {}

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        detail, errors = field_errors(list(exc.errors()))
        if detail.startswith("body:") and "json" not in request.headers.get("content-type", ""):
            detail += " (send a JSON body with Content-Type: application/json)"
        return JSONResponse(status_code=422, content={"detail": detail, "errors": errors})

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(request: Request, exc: StarletteHTTPException) -> Response:
        if exc.status_code == 400 and exc.detail == "There was an error parsing the body":
            # FastAPI's answer to a body that is not UTF-8 (or not readable): a 422 naming the body,
            # as for any other malformed JSON
            return JSONResponse(status_code=422, content={"detail": "body: invalid JSON: not UTF-8 text"})
        return await http_exception_handler(request, exc)

    @app.exception_handler(ValueError)
    async def _value_error(request: Request, exc: ValueError) -> JSONResponse:
        return JSONResponse(status_code=422, content={"detail": str(exc)})

    app.include_router(pages.router(app.state.links, static_dir))
    if static_dir.is_dir():
        app.mount("/static", StaticFiles(directory=static_dir), name="static")
    app.include_router(pages.docs_router(app.openapi_url or "/openapi.json", app.title))
    app.mount(pages.SWAGGER_URL, StaticFiles(directory=pages.SWAGGER_DIR), name="swagger-ui")
    app.include_router(state.router(runtime, app.state.links))
    app.include_router(commands.router(runtime))
    app.include_router(learning.router(runtime))
    app.include_router(sim.router(runtime))
    app.include_router(dashboard_proxy.router(app.state.upstream))
    if token is not None:
        app.add_middleware(TokenGate, token=token)  # outermost: before routing, for every route and mount
    return app
