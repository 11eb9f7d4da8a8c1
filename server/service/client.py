"""A small client of a running service's REST API, for the command line, benches and tests: it sends
the access token (``Authorization: Bearer``) when one is given, as ``--token`` or in
``HEXROAD_SERVICE__TOKEN`` (the variable `hexroad serve` reads its own token from)."""

from __future__ import annotations

import json
import os
import urllib.error
import urllib.request
from typing import Any

TOKEN_ENV = "HEXROAD_SERVICE__TOKEN"


def client_token(given: str | None = None) -> str | None:
    """The token to send: ``given`` (``--token``), else ``$HEXROAD_SERVICE__TOKEN``, else None."""
    return given or os.environ.get(TOKEN_ENV) or None


def auth_headers(token: str | None) -> dict[str, str]:
    """The header that carries ``token`` (none without one)."""
    return {"Authorization": f"Bearer {token}"} if token else {}


def request(
    method: str, url: str, body: Any = None, *, token: str | None = None, timeout: float = 10.0
) -> tuple[int, Any]:
    """``method url`` with a JSON ``body``; returns (status, the decoded JSON or None). The token is
    ``token`` or the environment's (client_token)."""
    data = None if body is None else json.dumps(body).encode()
    headers = {"Content-Type": "application/json", **auth_headers(client_token(token))}
    req = urllib.request.Request(url, data=data, method=method, headers=headers)
    try:
        with urllib.request.urlopen(req, timeout=timeout) as r:
            raw = r.read()
            status = r.status
    except urllib.error.HTTPError as e:
        raw, status = e.read(), e.code
    try:
        return status, json.loads(raw) if raw else None
    except ValueError:
        return status, None
