"""REST API over TestClient (httpx2) against a fake runtime with the Runtime contract: good input
changes state, bad input is a 4xx naming the field and changes nothing."""

from __future__ import annotations

import json
import re
import warnings

import pytest
from fake_runtime import FakeRuntime
from fastapi.testclient import TestClient

from server.service.api import create_app, teleop_limits


@pytest.fixture
def rt():
    r = FakeRuntime()
    r.step(0.02)
    return r


@pytest.fixture
def client(rt):
    with TestClient(create_app(rt, links={"dashboard": "http://127.0.0.1:8080"})) as c:
        yield c


def _state(rt):
    return (
        rt.mode,
        rt.controller,
        rt.running,
        rt.teleop_cmd,
        tuple(rt.pose),
        dict(rt.faults),
        rt.model_path,
        rt.settings.model_dump(),
    )


def test_status_has_the_required_fields(client, rt):
    r = client.get("/api/status")
    assert r.status_code == 200
    s = r.json()
    for k in (
        "mode",
        "running",
        "active_controller",
        "terrain",
        "image_quality",
        "steering",
        "pose",
        "gait_cycle",
        "true_terrain",
    ):
        assert k in s
    assert s["mode"] == "idle" and s["running"] is False


def test_start_stop_mode_controller(client, rt):
    assert client.post("/api/start").json()["ok"]
    assert rt.running
    assert client.put("/api/mode", json={"mode": "teleop"}).status_code == 200
    assert rt.mode == "teleop"
    assert client.post("/api/mode", json={"mode": "autonomous"}).status_code == 200
    assert client.put("/api/controller", json={"controller": "tactile"}).status_code == 200
    assert rt.controller == "tactile"
    assert client.post("/api/stop").status_code == 200
    assert not rt.running


def test_start_from_teleop_takes_autonomous_mode(client, rt):
    assert client.put("/api/mode", json={"mode": "teleop"}).status_code == 200
    assert client.post("/api/start").status_code == 200
    assert rt.mode == "autonomous" and rt.running


def test_malformed_json_names_the_body_and_the_character(client, rt):
    before = _state(rt)
    r = client.put("/api/mode", content=b'{"mode": teleop}', headers={"Content-Type": "application/json"})
    assert r.status_code == 422
    assert r.json()["detail"] == "body: invalid JSON at character 9: Expecting value", r.json()
    assert _state(rt) == before


def test_every_operation_has_its_own_id(rt):
    app = create_app(rt)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # FastAPI warns "Duplicate Operation ID"
        paths = app.openapi()["paths"]
    ids = [op["operationId"] for ops in paths.values() for op in ops.values()]
    assert len(ids) == len(set(ids)), sorted(ids)
    assert {"put", "post"} <= set(paths["/api/mode"]) and {"put", "post"} <= set(paths["/api/controller"])


def test_stop_needs_no_body_and_ignores_garbage(client, rt):
    rt.running = True
    r = client.post("/api/stop", content=b"\x00garbage", headers={"Content-Type": "application/json"})
    assert r.status_code == 200 and not rt.running


def test_teleop_within_limits(client, rt):
    lim = teleop_limits(rt.settings)
    r = client.post("/api/teleop", json={"speed": lim["speed"] * 0.5, "turn_rate": -lim["turn_rate"]})
    assert r.status_code == 200, r.text
    assert rt.teleop_cmd == pytest.approx((lim["speed"] * 0.5, -lim["turn_rate"]))


@pytest.mark.parametrize(
    "body, field",
    [
        ({"speed": 5.0, "turn_rate": 0.0}, "speed"),
        ({"speed": -5.0}, "speed"),
        ({"speed": 0.0, "turn_rate": 9.0}, "turn_rate"),
        ({"speed": "fast", "turn_rate": 0.0}, "speed"),
        ({"turn_rate": 0.0}, "speed"),
        ({"speed": 0.01, "turn_rate": 0.0, "boost": 1}, "boost"),
    ],
)
def test_teleop_bad_input_is_422_naming_the_field(client, rt, body, field):
    before = _state(rt)
    r = client.post("/api/teleop", json=body)
    assert r.status_code == 422
    assert r.json()["detail"].startswith(f"{field}:"), r.json()
    assert _state(rt) == before


def test_nan_speed_rejected(client, rt):
    before = _state(rt)
    r = client.post(
        "/api/teleop", content=b'{"speed": NaN, "turn_rate": 0}', headers={"Content-Type": "application/json"}
    )
    assert r.status_code == 422 and _state(rt) == before


@pytest.mark.parametrize(
    "method, path, body, field",
    [
        ("put", "/api/mode", {"mode": "dance"}, "mode"),
        ("put", "/api/mode", {"mode": 3}, "mode"),
        ("put", "/api/mode", {}, "mode"),
        ("put", "/api/controller", {"controller": "magic"}, "controller"),
        ("post", "/api/sim/fault", {"kind": "rain"}, "kind"),
        ("post", "/api/sim/fault", {"kind": "darkness", "seconds": -1}, "seconds"),
        ("post", "/api/sim/push", {"yaw_deg": 720}, "yaw_deg"),
        ("post", "/api/sim/push", {"yaw_deg": "left"}, "yaw_deg"),
        ("post", "/api/sim/place", {"x": 500.0, "y": 0.0}, "x"),
        ("post", "/api/sim/place", {"x": 0.0, "y": -80.0}, "y"),
        ("post", "/api/sim/place", {"x": 0.0}, "y"),
        ("patch", "/api/params", {"tactile": 3}, "tactile"),
        ("patch", "/api/params", {"nosuch": {"a": 1}}, "nosuch"),
        ("patch", "/api/params", {"gait": {"tick_hz": -5}}, "gait.tick_hz"),
        ("patch", "/api/params", {"gait": {"no_field": 1}}, "gait.no_field"),
    ],
)
def test_bad_input_is_4xx_naming_the_field_and_changes_nothing(client, rt, method, path, body, field):
    before = _state(rt)
    r = getattr(client, method)(path, json=body)
    assert r.status_code == 422, r.text
    assert r.json()["detail"].startswith(f"{field}:"), r.json()
    assert _state(rt) == before
    assert client.get("/api/status").status_code == 200  # still serving


def test_json_without_content_type_is_explained(client, rt):
    r = client.put("/api/mode", content=json.dumps({"mode": "teleop"}))
    assert r.status_code == 422
    assert "Content-Type: application/json" in r.json()["detail"]
    assert rt.mode == "idle"


def test_params_get_and_patch(client, rt):
    p = client.get("/api/params").json()
    assert "gait" in p and "service" in p
    r = client.patch("/api/params", json={"tactile": {"kp": 0.4}})
    assert r.status_code == 200, r.text
    assert r.json()["changed"] == {"tactile": {"kp": 0.4}}
    assert rt.settings.tactile.kp == 0.4


def test_teleop_limits_follow_params(client, rt):
    lim = teleop_limits(rt.settings)["speed"]
    assert client.post("/api/teleop", json={"speed": lim * 1.5}).status_code == 422
    client.patch("/api/params", json={"gait": {"max_step_m": rt.settings.gait.max_step_m * 2}})
    assert client.post("/api/teleop", json={"speed": lim * 1.5}).status_code == 200


def test_sim_fault_push_place(client, rt):
    assert client.post("/api/sim/fault", json={"kind": "lens_covered", "seconds": 5}).status_code == 200
    assert "lens_covered" in rt.faults
    assert client.post("/api/sim/fault", json={"kind": None}).status_code == 200
    assert rt.faults == {}
    h0 = rt.pose[2]
    assert client.post("/api/sim/push", json={"yaw_deg": 30}).status_code == 200
    assert rt.pose[2] == pytest.approx(h0 + 0.5236, abs=1e-3)
    assert client.post("/api/sim/place", json={"x": 1.0, "y": 0.2, "heading_deg": 10}).status_code == 200
    assert rt.pose[:2] == [1.0, 0.2]


def test_sim_endpoints_refused_on_hardware():
    rt = FakeRuntime(sim=False)
    with TestClient(create_app(rt)) as c:
        r = c.post("/api/sim/push", json={"yaw_deg": 10})
        assert r.status_code == 409 and r.json()["detail"].startswith("push:")


def test_terrain_model_path_upload_and_corrupt(client, rt, tmp_path):
    good = tmp_path / "m.skops"
    good.write_bytes(b"PK\x03\x04 a zip")
    assert client.post("/api/terrain-model", json={"path": str(good)}).status_code == 200
    assert rt.model_path == str(good)
    bad = tmp_path / "bad.skops"
    bad.write_bytes(b"not a model")
    r = client.post("/api/terrain-model", json={"path": str(bad)})
    assert r.status_code == 422 and "bad.skops" in r.json()["detail"]
    assert rt.model_path == str(good)
    r = client.post("/api/terrain-model", json={"path": str(tmp_path / "missing.skops")})
    assert r.status_code == 422 and "missing.skops" in r.json()["detail"]
    r = client.post("/api/terrain-model", json={"file": "x"})
    assert r.status_code == 422 and r.json()["detail"].startswith(("path:", "file:"))
    # upload
    r = client.post(
        "/api/terrain-model",
        content=b"PK\x03\x04 uploaded",
        headers={"Content-Type": "application/octet-stream", "X-Filename": "up.skops"},
    )
    assert r.status_code == 200, r.text
    assert rt.model_path.endswith("up.skops")
    kept = rt.model_path
    r = client.post("/api/terrain-model", content=b"garbage", headers={"Content-Type": "application/octet-stream"})
    assert r.status_code == 422 and rt.model_path == kept
    assert client.post("/api/terrain-model", content=b"x", headers={"Content-Type": "text/plain"}).status_code == 415


def test_info_and_pages(client, rt):
    info = client.get("/api/info").json()
    assert info["teleop_limits"]["speed"] > 0 and info["deadman_s"] == rt.settings.service.deadman_s
    assert "dashboard" in client.get("/").text
    t = client.get("/teleop")
    assert t.status_code == 200 and "teleop.js" in t.text
    assert client.get("/static/teleop.js").status_code == 200
    assert client.get("/docs").status_code == 200
    assert "/api/teleop" in client.get("/openapi.json").json()["paths"]


def test_docs_work_offline(client):
    """/docs (Swagger UI) loads its JS and CSS from the service, not from a CDN: a robot's computer
    is often offline."""
    html = client.get("/docs").text
    urls = re.findall(r"https?://[^\s\"'<>)]+", html)
    assert [u for u in urls if not u.startswith(str(client.base_url))] == []
    assets = [u for u in re.findall(r"(?:src|href)=[\"']([^\"']+)", html) if u.endswith((".js", ".css"))]
    assert {a.rsplit(".", 1)[1] for a in assets} == {"js", "css"}
    for a in assets:
        r = client.get(a)
        assert r.status_code == 200 and len(r.content) > 10_000, a
    assert "SwaggerUIBundle" in client.get(next(a for a in assets if a.endswith(".js"))).text


def test_camera_jpeg(client, rt):
    r = client.get("/api/camera.jpg")
    assert r.status_code == 200 and r.content[:2] == b"\xff\xd8"


def test_camera_jpeg_with_the_mask_and_path_for_the_teleop_page(client, rt):
    import cv2
    import numpy as np

    plain, drawn = (client.get("/api/camera.jpg", params=p) for p in ({}, {"overlay": "true"}))
    assert drawn.status_code == 200 and drawn.content[:2] == b"\xff\xd8", drawn.text
    a, b = (np.asarray(cv2.imdecode(np.frombuffer(r.content, np.uint8), cv2.IMREAD_COLOR), int) for r in (plain, drawn))
    assert a.shape == b.shape and np.abs(a - b).max(axis=2).mean() > 5  # the mask tints a good part of it
    page = client.get("/teleop").text
    assert 'id="camera"' in page and "/api/camera.jpg?overlay=true" in client.get("/static/teleop.js").text


def test_websocket_stream(client, rt):
    with client.websocket_connect("/api/stream?hz=50") as ws:
        a = json.loads(ws.receive_text())
        rt.step(0.02)
        b = json.loads(ws.receive_text())
    assert b["t"] > a["t"]


def test_fault_kinds_are_the_camera_faults(client):
    from server.robot.interfaces import CameraFault

    faults = client.get("/api/info").json()["faults"]
    assert faults == [f.value for f in CameraFault] == ["lens_covered", "darkness", "overexposure", "no_frames"]


def test_info_and_index_show_the_viewer_links_the_service_adds_after_start(rt):
    """serve() fills in the links once the viewers listen (after the app exists): the app must show
    them, not a copy taken at creation (GET /api/info had "links": {})."""
    links: dict[str, str] = {}
    with TestClient(create_app(rt, links=links)) as c:
        assert c.get("/api/info").json()["links"] == {}
        links["dashboard"] = "http://127.0.0.1:18080"
        assert c.get("/api/info").json()["links"] == {"dashboard": "http://127.0.0.1:18080"}
        assert "http://127.0.0.1:18080" in c.get("/").text


def test_a_body_that_is_not_utf8_is_a_422_naming_the_body(client, rt):
    # found by schemathesis (tests/server/service/test_api_fuzz.py): FastAPI answered 400, undocumented
    before = _state(rt)
    r = client.put("/api/mode", content=b"X\xff", headers={"Content-Type": "application/json"})
    assert r.status_code == 422, r.text
    assert r.json()["detail"].startswith("body: invalid JSON"), r.json()
    assert _state(rt) == before


def test_every_4xx_is_documented_with_the_error_body(rt):
    paths = create_app(rt).openapi()["paths"]
    for path, ops in paths.items():
        for method, op in ops.items():
            for code, resp in op["responses"].items():
                if code.startswith("4"):
                    ref = resp["content"]["application/json"]["schema"]["$ref"]
                    assert ref.endswith("/ErrorBody"), (method, path, code, ref)
    assert "422" in paths["/api/teleop"]["post"]["responses"]
    assert {"413", "415", "422"} <= set(paths["/api/terrain-model"]["post"]["responses"])
