"""Helpers of the tests that talk to a live `hexroad serve` (a subprocess) over HTTP."""

from __future__ import annotations

import json
import time
import urllib.error
import urllib.request
from collections.abc import Callable
from typing import Any

from server.service.client import auth_headers, client_token


def wait_for(pred: Callable[[], Any], timeout: float, what: str, period: float = 0.25) -> Any:
    """``pred()``'s first truthy value within ``timeout`` seconds, else AssertionError naming ``what``."""
    end = time.monotonic() + timeout
    last = None
    while time.monotonic() < end:
        last = pred()
        if last:
            return last
        time.sleep(period)
    raise AssertionError(f"timed out waiting for {what} (last: {last!r})")


def rest(method: str, url: str, body: dict | None = None) -> tuple[int, dict]:
    """(status, JSON answer) of a REST call; with HEXROAD_SERVICE__TOKEN set it is sent as the bearer."""
    data = None if body is None else json.dumps(body).encode()
    headers = {"Content-Type": "application/json", **auth_headers(client_token())}
    req = urllib.request.Request(url, data=data, method=method, headers=headers)
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())
