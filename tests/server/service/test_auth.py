"""The token gate (server/service/auth.py) over the REST app and a fake runtime: off loopback every
route that changes anything, the streams and the pages need the token; with it they work, a wrong
one is refused, a page's ?token= sets the cookie that then lets the page's own calls through."""

from __future__ import annotations

import pytest
from fake_runtime import FakeRuntime
from fastapi.testclient import TestClient
from starlette.testclient import WebSocketDenialResponse

from server.config.settings import ServiceSettings
from server.service import auth
from server.service.api import create_app

TOKEN = "s3cret-token-for-the-tests_0123"
BEARER = {"Authorization": f"Bearer {TOKEN}"}
SAFE = {"GET", "HEAD", "OPTIONS"}


@pytest.fixture
def rt():
    r = FakeRuntime()
    r.step(0.02)
    return r


@pytest.fixture
def app(rt):
    return create_app(rt, token=TOKEN)


@pytest.fixture
def client(app):
    with TestClient(app) as c:
        yield c


def _moved(rt: FakeRuntime) -> tuple:
    """Whether the fake robot moved or took a command: it walks only when running."""
    before = tuple(rt.pose)
    for _ in range(20):
        rt.step(0.02)
    return rt.running, rt.calls, tuple(rt.pose) != before


def _changing_routes(app) -> list[tuple[str, str]]:
    """Every (method, path) of the app's API that is not GET/HEAD/OPTIONS, path parameters filled in."""
    import re

    return [
        (m.upper(), re.sub(r"\{[^}]*\}", "x", path))
        for path, ops in app.openapi()["paths"].items()
        for m in ops
        if m.upper() not in SAFE
    ]


@pytest.mark.parametrize(
    "host, loopback",
    [("127.0.0.1", True), ("localhost", True), ("::1", True), ("[::1]", True), ("127.0.0.2", False),
     ("0.0.0.0", False), ("192.168.1.20", False), ("::", False), ("robot.local", False)],
)  # fmt: skip
def test_only_the_loopback_addresses_are_open(host, loopback):
    assert auth.is_loopback(host) is loopback
    token = auth.access_token(host, ServiceSettings())
    assert (token is None) is loopback


def test_the_token_is_the_given_one_or_generated_and_require_token_forces_it():
    assert auth.access_token("127.0.0.1", ServiceSettings(require_token=True, token=TOKEN)) == TOKEN
    other = "another-token-0123456"
    assert auth.access_token("0.0.0.0", ServiceSettings(token=TOKEN), other) == other
    a = auth.access_token("0.0.0.0", ServiceSettings())
    b = auth.access_token("127.0.0.1", ServiceSettings(require_token=True))
    assert a and b and a != b and len(a) >= 40  # secrets.token_urlsafe(32)
    assert auth.access_token("127.0.0.1", ServiceSettings(token=TOKEN)) is None  # loopback: open, as before
    with pytest.raises(ValueError, match="at least 16 characters"):
        auth.access_token("0.0.0.0", ServiceSettings(), "short")
    with pytest.raises(ValueError, match="only letters"):
        ServiceSettings(token="has space and ; semicolon")


def test_without_the_token_no_changing_route_is_reached_and_the_robot_does_not_move(app, client, rt):
    routes = _changing_routes(app)
    assert ("POST", "/api/start") in routes and ("PATCH", "/api/params") in routes and len(routes) >= 14
    for method, path in routes:
        r = client.request(method, path, json={})
        assert r.status_code == 401, (method, path, r.status_code)
        assert r.headers["www-authenticate"].startswith("Bearer")
        assert "Authorization: Bearer <token>" in r.json()["detail"]
    assert _moved(rt) == (False, [], False)
    assert rt.mode == "idle"


def test_a_route_added_later_is_gated_without_edits(app, client, rt):
    app.router.add_api_route("/api/new-command", lambda: rt.start(), methods=["POST"])
    app.router.add_api_route("/api/new-page", lambda: {"secret": 1}, methods=["GET"])
    assert client.post("/api/new-command").status_code == 401
    assert client.get("/api/new-page").status_code == 401
    assert rt.calls == []
    assert client.post("/api/new-command", headers=BEARER).status_code == 200 and rt.running


@pytest.mark.parametrize(
    "path", ["/", "/teleop", "/docs", "/openapi.json", "/static/teleop.js", "/api/info", "/api/params",
             "/api/events", "/api/camera.jpg", "/dashboard/", "/no-such-page"],
)  # fmt: skip
def test_pages_streams_and_reads_need_the_token(client, path):
    assert client.get(path).status_code == 401


def test_the_websocket_streams_need_the_token(client):
    for path in ("/api/stream", "/dashboard"):
        with pytest.raises(WebSocketDenialResponse) as e, client.websocket_connect(path):
            pass
        assert e.value.status_code == 401
    with client.websocket_connect("/api/stream", headers=BEARER) as ws:
        assert "mode" in ws.receive_json()
    with client.websocket_connect(f"/api/stream?token={TOKEN}") as ws:
        assert "mode" in ws.receive_json()


def test_status_stays_open_read_only(client, rt):
    assert client.get("/api/status").json()["mode"] == "idle"
    assert client.head("/api/status").status_code != 401  # past the gate (the route itself has no HEAD: 405)
    assert client.post("/api/status").status_code == 401  # only the safe methods


def test_with_the_bearer_token_commands_work_and_the_robot_walks(client, rt):
    assert client.post("/api/start", headers=BEARER).json()["ok"] is True
    running, calls, moved = _moved(rt)
    assert running and calls == [("start",)] and moved
    assert client.put("/api/mode", json={"mode": "teleop"}, headers=BEARER).status_code == 200
    assert client.post("/api/stop", headers=BEARER).status_code == 200 and not rt.running


@pytest.mark.parametrize(
    "headers",
    [{"Authorization": "Bearer wrong-token-0123456789"}, {"Authorization": f"Bearer {TOKEN[:-1]}"},
     {"Authorization": f"Bearer {TOKEN}x"}, {"Authorization": f"Basic {TOKEN}"}, {"Authorization": TOKEN},
     {"Cookie": "hexroad_token_80=wrong-token-0123456789"}, {"X-Token": TOKEN}],
)  # fmt: skip
def test_a_wrong_token_is_refused(client, rt, headers):
    r = client.post("/api/start", headers=headers)
    assert r.status_code == 401
    if "Authorization" in headers:
        assert r.json()["detail"].startswith("token: wrong token")
        assert 'error="invalid_token"' in r.headers["www-authenticate"]
    assert rt.calls == [] and not rt.running


def test_the_query_token_is_for_pages_not_for_commands(client, rt):
    assert client.post(f"/api/start?token={TOKEN}").status_code == 401
    assert rt.calls == []


def test_comparison_is_constant_time(client, monkeypatch):
    seen = []
    real = auth.hmac.compare_digest

    def spy(a, b):
        seen.append((a, b))
        return real(a, b)

    monkeypatch.setattr(auth.hmac, "compare_digest", spy)
    assert client.post("/api/stop", headers=BEARER).status_code == 200
    assert (TOKEN.encode(), TOKEN.encode()) in seen


def test_page_token_sets_an_httponly_strict_cookie_that_the_page_then_uses(app, rt):
    with TestClient(app) as c:
        r = c.get(f"/teleop?token={TOKEN}")
        assert r.status_code == 200 and "<html" in r.text.lower()
        cookie = r.headers["set-cookie"]
        name = auth.cookie_name({"server": ("testserver", 80)})
        assert cookie.startswith(f"{name}={TOKEN};")
        assert "HttpOnly" in cookie and "SameSite=Strict" in cookie and "Path=/" in cookie
        # the page's own calls, with the cookie only (the client keeps it, as a browser does)
        assert c.get("/static/teleop.js").status_code == 200
        assert c.post("/api/start").status_code == 200 and rt.running
        with c.websocket_connect("/api/stream") as ws:
            assert "running" in ws.receive_json()
        assert c.get("/api/info").status_code == 200
        assert "set-cookie" not in c.get("/api/info").headers  # set once, from the URL's token
    with TestClient(app) as fresh:  # another browser: no cookie, refused
        assert fresh.post("/api/stop").status_code == 401
    with TestClient(app) as bad:
        assert bad.get("/teleop?token=not-the-token-0000").status_code == 401
        assert "set-cookie" not in bad.get("/teleop?token=not-the-token-0000").headers


def test_a_cookie_of_another_port_is_not_this_services(app):
    with TestClient(app) as c:
        c.cookies.set("hexroad_token_8001", TOKEN)  # the same host's other service
        assert c.post("/api/stop").status_code == 401


def test_open_on_loopback_as_before(rt):
    with TestClient(create_app(rt)) as c:  # token None: what `hexroad serve` on 127.0.0.1 builds
        assert c.post("/api/start").status_code == 200 and rt.running
        assert c.get("/teleop").status_code == 200


def test_urls_with_token():
    assert auth.with_token("http://h:1/teleop", "abc") == "http://h:1/teleop?token=abc"
    assert auth.with_token("http://h:1/?x=1", "abc") == "http://h:1/?x=1&token=abc"
    assert auth.with_token("http://h:1/", None) == "http://h:1/"


def test_a_websocket_without_the_denial_extension_is_closed_with_1008():
    import asyncio

    reached = []

    async def app(scope, receive, send):
        reached.append(scope)

    sent = []

    async def send(message):
        sent.append(message)

    async def receive():
        return {"type": "websocket.connect"}

    gate = auth.TokenGate(app, TOKEN)
    scope = {"type": "websocket", "path": "/api/stream", "headers": [], "query_string": b"", "server": ("h", 1)}
    asyncio.run(gate(scope, receive, send))
    assert reached == [] and sent == [{"type": "websocket.close", "code": 1008, "reason": "token required"}]


def test_a_malformed_cookie_header_is_as_if_none_were_sent(client, rt):
    r = client.post("/api/start", headers={"Cookie": 'hexroad_token_80="unterminated; \x7f=;;'})
    assert r.status_code == 401 and rt.calls == []
    assert client.post("/api/start", headers={**BEARER, "Cookie": "garbage=\x7f"}).status_code == 200
