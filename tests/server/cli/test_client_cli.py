"""`hexroad status` and `hexroad stop` against a live service on loopback (uvicorn serving the REST
API over the fake runtime, behind a bearer-token check like the service's auth), and with nothing
listening: one line naming the address."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import uvicorn
from fake_runtime import FakeRuntime
from starlette.middleware.base import BaseHTTPMiddleware
from starlette.responses import JSONResponse

from server.cli.main import main
from server.service.api import create_app

ROOT = Path(__file__).resolve().parents[3]
TOKEN = "s3cret-token-0123456789"  # service.token: at least 16 characters


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def service():
    """(runtime, port, seen Authorization headers) of a REST service on 127.0.0.1 that wants TOKEN."""
    rt = FakeRuntime()
    app = create_app(rt)
    seen: list[str | None] = []

    async def check(request, call_next):
        auth = request.headers.get("authorization")
        seen.append(auth)
        if auth != f"Bearer {TOKEN}":
            return JSONResponse({"detail": "authorization: a valid bearer token is required"}, status_code=401)
        return await call_next(request)

    app.add_middleware(BaseHTTPMiddleware, dispatch=check)
    port = _free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    end = time.monotonic() + 30
    while not server.started:
        assert time.monotonic() < end and thread.is_alive(), "uvicorn did not start"
        time.sleep(0.02)
    try:
        yield rt, port, seen
    finally:
        server.should_exit = True
        thread.join(timeout=10)


def test_status_with_a_token_flag(service, capsys):
    _, port, seen = service
    assert main(["status", "--port", str(port), "--token", TOKEN]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and out[0].startswith("idle, standing, controller fused"), out
    assert seen == [f"Bearer {TOKEN}"]


def test_status_json_and_the_token_from_the_environment(service, capsys, monkeypatch):
    _, port, seen = service
    monkeypatch.setenv("HEXROAD_SERVICE__TOKEN", TOKEN)
    monkeypatch.setenv("HEXROAD_SERVICE__PORT", str(port))  # the port from the settings
    assert main(["status", "--json"]) == 0
    import json

    st = json.loads(capsys.readouterr().out)
    assert st["mode"] == "idle" and st["backend"] == "sim"
    assert seen == [f"Bearer {TOKEN}"]


def test_stop_halts_the_robot(service, capsys):
    rt, port, _ = service
    rt.start()
    assert rt.running
    assert main(["stop", "--host", "127.0.0.1", "--port", str(port), "--token", TOKEN]) == 0
    assert rt.calls[-1] == ("stop",) and not rt.running
    assert "stop sent" in capsys.readouterr().out


def test_a_refused_token_is_one_line(service, capsys, monkeypatch):
    _, port, seen = service
    monkeypatch.delenv("HEXROAD_SERVICE__TOKEN", raising=False)
    assert main(["status", "--port", str(port)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "401" in err[0] and "--token" in err[0], err
    assert seen == [None]  # no header without a token


def test_nothing_listening_is_one_line_naming_the_address():
    port = _free_port()  # bound and released: nothing listens there
    env = {k: v for k, v in os.environ.items() if k not in ("HEXROAD_DEBUG", "HEXROAD_SERVICE__TOKEN")}
    for verb in ("status", "stop"):
        r = subprocess.run(
            [sys.executable, "-m", "server.cli.main", verb, "--port", str(port)],
            cwd=ROOT,
            env=env,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert r.returncode == 2, (r.stdout, r.stderr)
        assert r.stderr.splitlines() == [
            f"hexroad: error: no hexroad service at http://127.0.0.1:{port} (Connection refused); "
            "start one with `hexroad serve`"
        ], r.stderr
