"""Uploaded terrain models (POST /api/terrain-model, application/octet-stream) through the real model
loader (skops with its default trusted types only): a file larger than service.upload_max_bytes, a
pickle, and a skops file with a type skops does not trust are refused with a 4xx naming what is
wrong, and the running model is kept."""

from __future__ import annotations

import collections
import pickle
from pathlib import Path

import pytest
import skops.io as sio
from fake_runtime import FakeRuntime
from fastapi.testclient import TestClient

from server.config.settings import Settings
from server.service.api import create_app
from server.terrain.dataset import DEFAULT_MODEL_FILE, load_terrain_model

OCTET = {"Content-Type": "application/octet-stream"}


class LoadingRuntime(FakeRuntime):
    """The fake runtime with the real runtime's loading: the file is read and checked by
    server.terrain.dataset.load_terrain_model before the model is swapped."""

    def load_terrain_model(self, path) -> None:
        self.model = load_terrain_model(Path(path))  # raises (TerrainModelError, a ValueError) first
        self.model_path = str(path)


@pytest.fixture
def rt():
    return LoadingRuntime(settings=Settings(service={"upload_max_bytes": 2 * DEFAULT_MODEL_FILE.stat().st_size}))


@pytest.fixture
def client(rt):
    with TestClient(create_app(rt)) as c:
        yield c


def _upload(client, data: bytes, name: str = "up.skops"):
    return client.post("/api/terrain-model", content=data, headers={**OCTET, "X-Filename": name})


def _kept(client, rt) -> str:
    r = _upload(client, DEFAULT_MODEL_FILE.read_bytes(), "good.skops")
    assert r.status_code == 200, r.text
    assert rt.model_path and rt.model_path.endswith("good.skops")
    return rt.model_path


def test_a_pickle_is_refused_and_the_model_kept(client, rt):
    kept = _kept(client, rt)
    r = _upload(client, pickle.dumps({"pipeline": "anything"}), "evil.pkl")
    assert r.status_code == 422 and "evil.pkl" in r.json()["detail"]
    assert "not a readable terrain model" in r.json()["detail"]
    assert rt.model_path == kept


def test_a_skops_file_with_an_untrusted_type_is_refused_and_the_model_kept(client, rt):
    kept = _kept(client, rt)
    data = sio.dumps({"format": "hexroad-terrain-model", "pipeline": collections.Counter(a=1)})
    r = _upload(client, data, "untrusted.skops")
    assert r.status_code == 422
    detail = r.json()["detail"]
    assert "untrusted.skops" in detail and "not trusted" in detail and "collections.Counter" in detail
    assert rt.model_path == kept


def test_an_upload_over_the_size_limit_is_refused_and_the_model_kept(client, rt):
    kept = _kept(client, rt)
    limit = rt.settings.service.upload_max_bytes
    r = _upload(client, b"PK" + b"\0" * limit, "big.skops")
    assert r.status_code == 413 and "service.upload_max_bytes" in r.json()["detail"]
    assert rt.model_path == kept

    def chunks():  # no Content-Length: counted while it arrives
        for _ in range(3):
            yield b"\0" * (limit // 2 + 1)

    r = client.post("/api/terrain-model", content=chunks(), headers=OCTET)
    assert r.status_code == 413 and rt.model_path == kept
