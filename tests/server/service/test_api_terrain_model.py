"""Issue 17: back to the shipped terrain model. The wizard's model (two terrains, say) replaced the
shipped four-class one with no way back; ``POST /api/terrain-model/shipped`` reloads it, and
``GET /api/terrain-model`` (and the status) says which one classifies. On the real runtime
(simulated robot, lockstep), over TestClient."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest
from fastapi.testclient import TestClient

from perception.terrain.classifier import dumps, train
from server.runtime.supervisor import Runtime
from server.service.api import create_app
from server.terrain.dataset import DEFAULT_MODEL_FILE, load_terrain_model


@pytest.fixture()
def client():
    rt = Runtime.for_sim("park-straight", lockstep=True, seed=1, camera=False)
    with TestClient(create_app(rt)) as c:
        c.rt = rt  # type: ignore[attr-defined]
        yield c
    rt.backend.close()


def _tick(rt: Runtime) -> None:
    """Let the runtime apply its commands and publish (a tenth of a second in lockstep)."""
    asyncio.run(rt.run(0.1))


def _two_terrain_model(path):
    rng = np.random.default_rng(0)
    x = np.vstack([rng.normal(0, 1, (8, 240)), rng.normal(3, 1, (8, 240))])
    path.write_bytes(dumps(train(x, ["asphalt"] * 8 + ["grass"] * 8)))
    return path


def test_revert_to_the_shipped_model(client, tmp_path):
    rt = client.rt
    shipped = load_terrain_model(None)
    assert shipped is not None and len(shipped.sub_labels) >= 4
    info = client.get("/api/terrain-model").json()
    assert info["source"] == "shipped" and info["terrains"] == shipped.sub_labels
    assert info["path"] == str(DEFAULT_MODEL_FILE)

    learnt = _two_terrain_model(tmp_path / "learnt.skops")
    assert client.post("/api/terrain-model", json={"path": str(learnt)}).status_code == 200
    _tick(rt)
    info = client.get("/api/terrain-model").json()
    assert {k: info[k] for k in ("source", "path", "terrains")} == {
        "source": "file",
        "path": str(learnt),
        "terrains": ["asphalt", "grass"],
    }
    assert "card" in info  # the model's card (server/terrain/card.py), derived for a cardless file
    assert client.get("/api/status").json()["terrain_model"]["terrains"] == ["asphalt", "grass"]
    assert rt.terrain_model.sub_labels == ["asphalt", "grass"]

    r = client.post("/api/terrain-model/shipped")
    assert r.status_code == 200 and r.json()["source"] == "shipped", r.text
    _tick(rt)
    assert rt.terrain_model.sub_labels == shipped.sub_labels
    info = client.get("/api/terrain-model").json()
    assert info["source"] == "shipped" and info["terrains"] == shipped.sub_labels
    assert any("terrain model shipped" in e for e in rt.events)


def test_the_wizards_model_is_named_learned(client, tmp_path):
    from server.terrain.dataset import model_info

    model = load_terrain_model(_two_terrain_model(tmp_path / "m.skops"))
    sources = [
        (model_info(model, p, learned=lr) or {}).get("source") for p, lr in ((tmp_path, True), (tmp_path, False))
    ]
    assert sources == ["learned", "file"]
    assert (model_info(model, None) or {}).get("source") == "shipped"
    assert model_info(None) is None
