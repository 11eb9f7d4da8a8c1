"""REST of the learning wizard over TestClient, on the real runtime (simulated robot, lockstep, not
running: the wizard answers at once): a session started, steps out of turn refused with the state
named, bad bodies refused with the field named."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from server.runtime.supervisor import Runtime
from server.service.api import create_app


@pytest.fixture()
def client():
    rt = Runtime.for_sim("park-straight", lockstep=True, seed=1, camera=False)
    with TestClient(create_app(rt)) as c:
        c.rt = rt  # type: ignore[attr-defined]  # the tests reach the runtime through the client
        yield c
    rt.backend.close()


def test_start_state_and_steps(client, tmp_path):
    assert client.get("/api/learning").json() == {"state": None}
    client.rt.settings.learning.out_root = str(tmp_path)
    r = client.post(
        "/api/learning/start",
        json={"terrains": ["asphalt", "grass-asphalt"], "cycles": 8, "drive": "manual", "out": "s"},
    )
    assert r.status_code == 200, r.text
    v = r.json()["learning"]
    assert v["state"] == "place" and v["terrain"] == "asphalt" and v["cycles"] == 8 and v["drive"] == "manual"
    assert (tmp_path / "s").is_dir()
    assert client.get("/api/learning").json()["state"] == "place"
    r = client.post("/api/learning/next")
    assert r.status_code == 422 and r.json()["detail"] == "next: only in state ask (state is place)"
    r = client.post("/api/learning/place")
    assert r.status_code == 200  # the sim's hand: a pose on asphalt
    r = client.post("/api/learning/placed")
    assert r.status_code == 200 and r.json()["learning"]["state"] == "collect"
    r = client.post("/api/learning/start", json={"terrains": ["asphalt", "grass"]})
    assert r.status_code == 422 and "a session is running (state collect)" in r.json()["detail"]
    assert client.post("/api/learning/cancel").json()["learning"]["state"] == "cancelled"


@pytest.mark.parametrize(
    "body, field",
    [
        ({"terrains": ["asphalt"]}, "terrains:"),
        ({"terrains": ["asphalt", "grass"], "cycles": 0}, "cycles:"),
        ({"terrains": ["asphalt", "grass"], "drive": "joystick"}, "drive:"),
        ({"terrains": ["asphalt", "grass"], "speed": 1}, "speed:"),
        ({"terrains": ["asphalt", "a-b-c"]}, "terrains: 'a-b-c'"),
        ({"terrains": ["asphalt", "grass"], "cycles": 3}, "cycles: at least 5"),
        ({"terrains": ["asphalt", "wet asphalt"]}, "terrains: 'wet asphalt': use letters"),
        ({"terrains": ["asphalt", "grass"], "out": "/etc/x"}, "out: '/etc/x' must be a relative name"),
        ({"terrains": ["asphalt", "grass"], "out": "a/../../x"}, "out: 'a/../../x' must be a relative name"),
    ],
)
def test_bad_bodies_name_the_field(client, body, field, tmp_path):
    client.rt.settings.learning.out_root = str(tmp_path)
    r = client.post("/api/learning/start", json=body)
    assert r.status_code == 422 and r.json()["detail"].startswith(field), r.json()
    assert client.get("/api/learning").json() == {"state": None}  # nothing started


def test_unknown_action_is_refused(client):
    r = client.post("/api/learning/jump")
    assert r.status_code == 422 and r.json()["detail"].startswith("action:")
    r = client.post("/api/learning/placed")
    assert r.status_code == 422 and "no session" in r.json()["detail"]


def test_accept_is_refused_out_of_review_and_the_model_in_use_shows_its_card(client, tmp_path):
    client.rt.settings.learning.out_root = str(tmp_path)
    r = client.post("/api/learning/start", json={"terrains": ["asphalt", "grass"], "validation_cycles": 5})
    assert r.status_code == 200 and r.json()["learning"]["validate_cycles"] == 5
    assert r.json()["learning"]["phase"] == "train" and r.json()["learning"]["round_cycles"] == 30
    r = client.post("/api/learning/accept", params={"confirm": "true"})
    assert r.status_code == 422 and r.json()["detail"] == "accept: only in state review (state is place)"
    r = client.post("/api/learning/accept", params={"confirm": "perhaps"})
    assert r.status_code == 422 and r.json()["detail"].startswith("confirm:")
    r = client.post("/api/learning/start", json={"terrains": ["asphalt", "grass"], "validation_cycles": -1})
    assert r.status_code == 422 and r.json()["detail"].startswith("validation_cycles:")
    card = client.get("/api/terrain-model").json()["card"]
    # the shipped model (bench terrain-model since 834950b) carries the card it was written with
    assert card["card"] == "stored" and card["n_cycles"] == 1240 and "asphalt" in card["terrains"]


def test_extend_and_merge_name_directories_under_the_learning_root(client, tmp_path):
    client.rt.settings.learning.out_root = str(tmp_path)
    for body, field in (
        ({"extend": "/etc"}, "extend: '/etc' must be a relative name"),
        ({"merge": ["ok", "../x"]}, "merge.1: '../x' must be a relative name"),
        ({"extend": "nothing-here"}, "extend: "),
    ):
        r = client.post("/api/learning/start", json={"terrains": ["asphalt", "grass"], **body})
        assert r.status_code == 422 and r.json()["detail"].startswith(field), r.json()
    assert client.get("/api/learning").json() == {"state": None}
