"""The dashboard behind the token (server/service/dashboard_proxy.py): a real viser Dashboard over the
fake runtime, reached through the REST app's /dashboard/ proxy. Without the token neither its page
nor its websocket opens, so its Start button cannot be pressed and the robot does not move; with
the token the page is viser's own and a click on Start, sent through the proxied websocket as the
viser client sends it, starts the robot."""

from __future__ import annotations

import time

import msgspec
import pytest
import viser
from fake_runtime import FakeRuntime
from fastapi.testclient import TestClient
from starlette.testclient import WebSocketDenialResponse

from server.service.api import create_app
from web.dashboard import Dashboard

TOKEN = "dashboard-proxy-token-0123456789"
PROTOCOL = f"viser-v{viser.__version__}"


@pytest.fixture
def rt():
    r = FakeRuntime()
    r.step(0.02)
    return r


@pytest.fixture
def dash(rt):
    d = Dashboard(rt, host="127.0.0.1", port=0, teleop_url="/teleop")
    d.start()
    try:
        yield d
    finally:
        d.stop()


@pytest.fixture
def client(rt, dash):
    app = create_app(rt, token=TOKEN, upstream={"dashboard": f"127.0.0.1:{dash.port}"})
    with TestClient(app) as c:
        yield c


def _button(dash: Dashboard, label: str) -> str:
    handles = dash.server.gui._gui_input_handle_from_uuid  # viser's own map of the inputs it listens to
    return next(u for u, h in handles.items() if getattr(h, "label", None) == label)


def _camera(ws) -> None:
    """The viser client's first message: its camera (viser registers a client when it arrives)."""
    cam = {
        "type": "ViewerCameraMessage",
        "wxyz": [1.0, 0.0, 0.0, 0.0],
        "position": [0.0, 0.0, 3.0],
        "fov": 1.0,
        "near": 0.01,
        "far": 100.0,
        "image_height": 480,
        "image_width": 640,
        "look_at": [0.0, 0.0, 0.0],
        "up_direction": [0.0, 0.0, 1.0],
    }
    ws.send_bytes(msgspec.msgpack.encode(cam))


def _click(ws, uuid: str) -> None:
    """What the viser client sends when a button is clicked."""
    ws.send_bytes(msgspec.msgpack.encode({"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": True}}))


def _wait(pred, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.05)
    return False


def test_without_the_token_the_dashboard_and_its_controls_are_refused(client, dash, rt):
    assert client.get("/dashboard/").status_code == 401
    assert client.get("/dashboard/?token=wrong-token-000000000").status_code == 401
    for headers in ({}, {"Authorization": "Bearer wrong-token-000000000"}):
        with (
            pytest.raises(WebSocketDenialResponse) as e,
            client.websocket_connect("/dashboard", subprotocols=[PROTOCOL], headers=headers),
        ):
            pass
        assert e.value.status_code == 401
    time.sleep(0.3)
    assert rt.calls == [] and not rt.running
    assert not dash.server.get_clients()  # nothing reached viser


def test_with_the_token_the_page_is_visers_and_start_starts(client, dash, rt):
    page = client.get(f"/dashboard/?token={TOKEN}")
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    assert "viser" in page.text.lower() and len(page.content) > 100_000  # the one-file client build
    with client.websocket_connect("/dashboard", subprotocols=[PROTOCOL]) as ws:  # the page's cookie
        assert ws.accepted_subprotocol == PROTOCOL
        assert isinstance(ws.receive_bytes(), bytes)  # viser's first batch of messages
        _camera(ws)
        assert _wait(lambda: len(dash.server.get_clients()) == 1, 5)
        _click(ws, _button(dash, "Start"))
        assert _wait(lambda: ("start",) in rt.calls, 5), rt.calls
        assert rt.running and rt.mode == "autonomous"
        _click(ws, _button(dash, "Stop"))
        assert _wait(lambda: not rt.running, 5)
        ws.close()  # the browser leaves: the proxy closes its socket to viser
        assert _wait(lambda: not dash.server.get_clients(), 5)
        time.sleep(0.2)  # the handler returns before TestClient cancels it


def test_the_proxy_says_so_when_viser_is_not_running(rt):
    with TestClient(create_app(rt, token=TOKEN)) as c:
        r = c.get("/dashboard/", headers={"Authorization": f"Bearer {TOKEN}"})
        assert r.status_code == 503 and r.json()["detail"].startswith("dashboard: not running")
