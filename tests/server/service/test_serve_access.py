"""serve() bound to a non-loopback address (127.0.0.2: only 127.0.0.1, ::1 and localhost count as
loopback) over the fake runtime, over real sockets: the links carry the token, viser listens on
127.0.0.1 only and the dashboard is reached through the REST port, commands need the token."""

from __future__ import annotations

import asyncio
import json
import socket
import threading
import urllib.error
import urllib.request

import pytest
import viser
import websockets
from fake_runtime import FakeRuntime
from websockets.typing import Subprotocol

from server.service.auth import access_token
from server.service.serve import free_port, serve


def _http(method: str, url: str, headers: dict[str, str] | None = None) -> tuple[int, dict[str, str], bytes]:
    req = urllib.request.Request(url, method=method, headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, dict(r.headers), r.read()
    except urllib.error.HTTPError as e:
        return e.code, dict(e.headers), e.read()


def _listening(host: str, port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(1.0)
        return s.connect_ex((host, port)) == 0


@pytest.fixture
def service():
    rt = FakeRuntime()
    token = access_token("127.0.0.2", rt.settings.service)
    assert token
    viser_port = free_port()
    ready: dict[str, dict[str, str]] = {}
    got = threading.Event()

    def on_ready(links: dict[str, str]) -> None:
        ready["links"] = links
        got.set()

    def run() -> None:
        main = serve(
            rt,
            host="127.0.0.2",
            port=0,
            dashboard_port=viser_port,
            rerun_port=None,
            on_ready=on_ready,
            install_signals=False,
            token=token,
        )
        asyncio.run(main)

    t = threading.Thread(target=run, daemon=True)
    t.start()
    assert got.wait(60), "serve() did not come up"
    try:
        yield rt, token, viser_port, ready["links"]
    finally:
        rt.close()  # the runtime ends: serve() returns
        t.join(30)


def test_links_carry_the_token_and_viser_is_on_loopback_only(service):
    _, token, viser_port, links = service
    rest = links["rest"]
    assert rest.startswith("http://127.0.0.2:") and "token" not in rest
    assert links["token"] == token
    for page in ("teleop", "docs", "home"):
        assert links[page].endswith(f"?token={token}"), links[page]
    assert links["dashboard"] == f"{rest}/dashboard/?token={token}"
    assert _listening("127.0.0.1", viser_port) and not _listening("127.0.0.2", viser_port)
    status, _, body = _http("GET", f"{rest}/api/info", {"Authorization": f"Bearer {token}"})
    assert status == 200 and token not in body.decode()  # /api/info shows the links without it


def test_commands_need_the_token_over_http(service):
    rt, token, _, links = service
    rest = links["rest"]
    assert _http("GET", f"{rest}/api/status")[0] == 200
    status, headers, body = _http("POST", f"{rest}/api/start")
    assert status == 401 and headers["www-authenticate"].startswith("Bearer")
    assert "Authorization: Bearer" in json.loads(body)["detail"]
    assert _http("POST", f"{rest}/api/start", {"Authorization": "Bearer not-the-token-00000"})[0] == 401
    assert rt.calls == [] and not rt.running
    assert _http("POST", f"{rest}/api/start", {"Authorization": f"Bearer {token}"})[0] == 200
    assert rt.running


def test_dashboard_through_the_rest_port_with_the_cookie(service):
    links = service[3]
    status, _, _ = _http("GET", links["rest"] + "/dashboard/")
    assert status == 401
    status, headers, page = _http("GET", links["dashboard"])
    assert status == 200 and b"viser" in page.lower()
    cookie = headers["set-cookie"].split(";")[0]
    ws_url = links["rest"].replace("http://", "ws://") + "/dashboard"

    async def connect(extra: dict[str, str]) -> int:
        try:
            protocols = [Subprotocol(f"viser-v{viser.__version__}")]  # as the viser client offers it
            async with websockets.connect(
                ws_url, subprotocols=protocols, additional_headers=extra, max_size=None, proxy=None
            ) as ws:
                return len(await ws.recv())
        except websockets.exceptions.InvalidStatus as e:
            return -e.response.status_code

    assert asyncio.run(connect({})) == -401
    assert asyncio.run(connect({"Cookie": cookie})) > 0
