"""``/dashboard/``: the viser dashboard through the service's own port, behind its token gate.

viser serves its client build and its websocket on a port of its own and cannot be mounted in the
FastAPI app. When the service needs a token, viser binds 127.0.0.1 only and this router forwards to
it: ``GET /dashboard/...`` fetches the same path from viser (its one-file client build), and a
websocket on ``/dashboard`` (the viser client connects to its page's own URL without the query and
the trailing slash) is joined message by message to a websocket of viser's, with viser's
subprotocol (``viser-v<version>``). The token gate (server.service.auth) sits in front of both.

``upstream`` is filled in by serve() once viser listens (``{"dashboard": "127.0.0.1:PORT"}``);
before that, or with ``--no-dashboard``, the routes answer 503.
"""

from __future__ import annotations

import asyncio
import contextlib
import urllib.error
import urllib.request

from fastapi import APIRouter, HTTPException, Request, WebSocket
from fastapi.responses import Response

PREFIX = "/dashboard"
#: Response headers of viser's HTTP server passed on to the browser.
PASSED_HEADERS = ("content-type", "content-encoding", "cache-control", "etag", "last-modified")
_DIRECT = urllib.request.build_opener(urllib.request.ProxyHandler({}))  # never an HTTP proxy from the environment


def _fetch(url: str, accept_encoding: str) -> tuple[int, dict[str, str], bytes]:
    req = urllib.request.Request(url, headers={"Accept-Encoding": accept_encoding})
    try:
        with _DIRECT.open(req, timeout=10) as r:
            return r.status, {k.lower(): v for k, v in r.headers.items()}, r.read()
    except urllib.error.HTTPError as e:
        return e.code, {k.lower(): v for k, v in e.headers.items()}, e.read()


def router(upstream: dict[str, str]) -> APIRouter:
    """The proxy routes over ``upstream["dashboard"]`` (``host:port`` of viser)."""
    router = APIRouter(include_in_schema=False)

    def target() -> str:
        up = upstream.get("dashboard")
        if not up:
            raise HTTPException(503, detail="dashboard: not running (hexroad serve without --no-dashboard)")
        return up

    @router.get(PREFIX)
    @router.get(PREFIX + "/{path:path}")
    async def page(request: Request, path: str = "") -> Response:
        """viser's file at ``path`` (its client build), as viser serves it."""
        url = f"http://{target()}/{path}"
        try:
            status, headers, body = await asyncio.to_thread(
                _fetch, url, request.headers.get("accept-encoding", "identity")
            )
        except OSError as e:
            raise HTTPException(502, detail=f"dashboard: viser does not answer: {e}") from None
        kept = {k: v for k, v in headers.items() if k in PASSED_HEADERS}
        return Response(body, status_code=status, headers=kept)

    @router.websocket(PREFIX)
    @router.websocket(PREFIX + "/{path:path}")
    async def socket(ws: WebSocket, path: str = "") -> None:
        """The browser's websocket joined to one of viser's."""
        await join(ws, upstream.get("dashboard"))

    return router


async def join(ws: WebSocket, up_addr: str | None) -> None:
    """Accept ``ws`` with viser's subprotocol and pass messages both ways until either side closes."""
    import websockets
    from websockets.asyncio.client import connect
    from websockets.typing import Subprotocol

    if not up_addr:
        await ws.close(code=1013, reason="dashboard not running")
        return
    offered = [Subprotocol(p) for p in ws.scope.get("subprotocols", [])]
    try:
        up = await connect(
            f"ws://{up_addr}/",
            subprotocols=offered or None,
            compression=None,  # viser does not compress; neither does the hop to it
            max_size=None,
            proxy=None,
            open_timeout=10,
            close_timeout=2,
        )
    except (OSError, TimeoutError, websockets.exceptions.InvalidHandshake):
        await ws.close(code=1011, reason="dashboard: viser does not answer")
        return
    await ws.accept(subprotocol=up.subprotocol)

    async def down() -> None:  # viser -> browser
        async for msg in up:
            if isinstance(msg, bytes):
                await ws.send_bytes(msg)
            else:
                await ws.send_text(msg)

    async def upward() -> None:  # browser -> viser
        while True:
            m = await ws.receive()
            if m["type"] == "websocket.disconnect":
                return
            if m.get("bytes") is not None:
                await up.send(m["bytes"])
            elif m.get("text") is not None:
                await up.send(m["text"])

    tasks = [asyncio.create_task(down()), asyncio.create_task(upward())]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for t in tasks:
            t.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        await up.close()
        with contextlib.suppress(Exception):
            await ws.close()
