"""Access: one token gate over the whole app, keyed on method and path.

Bound to loopback (``127.0.0.1``, ``::1``, ``localhost``) the service is open, as it always was.
Bound to any other address (and on loopback with ``service.require_token``) every request needs the
token, except ``GET``/``HEAD``/``OPTIONS`` of the paths in ``OPEN_PATHS`` (``/api/status``, read-only,
for health checks). Every other method, every other path (pages, docs, static files, the status
streams, the dashboard proxy, and any route added later) and every websocket is gated by default.

A request shows the token as ``Authorization: Bearer <token>`` (REST clients), as the cookie that a
page opened with ``?token=<token>`` receives (``HttpOnly; SameSite=Strict``; browsers send it with
the page's own fetches and websockets), or, on ``GET``/``HEAD`` and websocket handshakes only, as
``?token=``. Tokens are compared in constant time (``hmac.compare_digest``). A refused request gets
401 with a JSON ``detail`` saying what to send and ``WWW-Authenticate: Bearer``; a refused websocket
handshake gets the same 401 as its HTTP response (or close code 1008 where the server cannot send one).
"""

from __future__ import annotations

import hmac
import ipaddress
import json
import secrets
from collections.abc import Awaitable, Callable, MutableMapping
from http.cookies import SimpleCookie
from typing import Any
from urllib.parse import parse_qsl

from server.config.settings import ServiceSettings, check_token

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]

#: Addresses that count as loopback: only these, so 127.0.0.2 or a LAN address needs the token.
LOOPBACK_HOSTS = frozenset({"127.0.0.1", "::1", "localhost"})
#: Read-only paths open to GET/HEAD/OPTIONS without the token.
OPEN_PATHS = frozenset({"/api/status"})
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
COOKIE_PREFIX = "hexroad_token_"
TOKEN_HELP = (
    "send the header 'Authorization: Bearer <token>' (REST), or open the page with ?token=<token> once "
    "(it sets a cookie); the token is the one `hexroad serve` printed, or --token / HEXROAD_SERVICE__TOKEN"
)


def is_loopback(host: str) -> bool:
    """Whether ``host`` is one of the loopback addresses the service may serve without a token."""
    h = host.strip().strip("[]").lower()
    if h in LOOPBACK_HOSTS:
        return True
    try:
        return ipaddress.ip_address(h) == ipaddress.ip_address("::1")
    except ValueError:
        return False


def access_token(host: str, service: ServiceSettings, given: str | None = None) -> str | None:
    """The token the service bound to ``host`` requires, or None (open: loopback without
    ``service.require_token``). ``given`` (``--token``) wins over ``service.token``; with neither
    one is generated (``secrets.token_urlsafe``)."""
    if is_loopback(host) and not service.require_token:
        return None
    if given is not None:
        return check_token(given)
    return service.token_value() or secrets.token_urlsafe(32)


def with_token(url: str, token: str | None) -> str:
    """``url`` with ``?token=`` (or ``&token=``) added when there is a token."""
    if not token:
        return url
    return f"{url}{'&' if '?' in url else '?'}token={token}"


def cookie_name(scope: Scope) -> str:
    """The cookie of the service on this port (cookies do not tell ports apart; two services on one
    host must not take each other's)."""
    server = scope.get("server") or ("", 0)
    return f"{COOKIE_PREFIX}{server[1] if server[1] is not None else 0}"


def _matches(candidate: str | None, token: bytes) -> bool:
    return candidate is not None and hmac.compare_digest(candidate.encode("utf-8", "surrogateescape"), token)


class TokenGate:
    """ASGI middleware: the token check of the module docstring in front of ``app``."""

    def __init__(self, app: ASGIApp, token: str) -> None:
        if not token:
            raise ValueError("TokenGate: empty token")
        self.app = app
        self.token = token.encode()

    def _credentials(self, scope: Scope) -> tuple[list[str | None], bool]:
        """The tokens the request shows (header, cookie, query) and whether the query's matched."""
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers", [])}
        shown: list[str | None] = []
        auth = headers.get("authorization")
        if auth is not None:
            kind, _, value = auth.partition(" ")
            shown.append(value.strip() if kind.lower() == "bearer" else "")
        if "cookie" in headers:
            jar: SimpleCookie = SimpleCookie()
            try:
                jar.load(headers["cookie"])
            except Exception:  # a malformed cookie header: as if none were sent
                jar = SimpleCookie()
            morsel = jar.get(cookie_name(scope))
            if morsel is not None:
                shown.append(morsel.value)
        method = scope.get("method", "GET")
        from_query = False
        if scope["type"] == "websocket" or method in ("GET", "HEAD"):
            query = dict(parse_qsl(scope.get("query_string", b"").decode("latin-1")))
            if "token" in query:
                shown.append(query["token"])
                from_query = _matches(query["token"], self.token)
        return shown, from_query

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        if scope["type"] == "http" and scope["method"] in SAFE_METHODS and scope["path"] in OPEN_PATHS:
            await self.app(scope, receive, send)
            return
        shown, from_query = self._credentials(scope)
        if not any(_matches(t, self.token) for t in shown):
            await self._refuse(scope, send, wrong=bool(shown))
            return
        if not from_query or scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        cookie = f"{cookie_name(scope)}={self.token.decode()}; HttpOnly; SameSite=Strict; Path=/"

        async def send_with_cookie(message: Message) -> None:
            if message["type"] == "http.response.start":
                message["headers"] = [*message.get("headers", []), (b"set-cookie", cookie.encode())]
            await send(message)

        await self.app(scope, receive, send_with_cookie)

    async def _refuse(self, scope: Scope, send: Send, *, wrong: bool) -> None:
        detail = ("token: wrong token; " if wrong else "token required: ") + TOKEN_HELP
        body = json.dumps({"detail": detail}).encode()
        challenge = b'Bearer error="invalid_token"' if wrong else b'Bearer realm="hexroad"'
        headers = [
            (b"content-type", b"application/json"),
            (b"content-length", str(len(body)).encode()),
            (b"www-authenticate", challenge),
        ]
        if scope["type"] == "websocket":
            if "websocket.http.response" not in scope.get("extensions", {}):
                await send({"type": "websocket.close", "code": 1008, "reason": "token required"})
                return
            start, body_type = "websocket.http.response.start", "websocket.http.response.body"
        else:
            start, body_type = "http.response.start", "http.response.body"
        await send({"type": start, "status": 401, "headers": headers})
        await send({"type": body_type, "body": body})
