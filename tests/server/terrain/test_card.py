"""A model's card (server/terrain/card.py): stored in the model file and read back; a file without
one (the shipped model, older ones) still loads and says what its metadata knows."""

from __future__ import annotations

import json

import numpy as np

from perception.terrain.classifier import train
from perception.terrain.features import FEATURE_VERSION, cycle_features
from perception.terrain.synthetic import synthetic_cycle
from server.config.settings import Settings
from server.terrain.card import build_card, card_of, card_text, robot_of, settings_hash
from server.terrain.dataset import default_model_path, load_model, save_model


def _model(meta: dict | None = None):
    rng = np.random.default_rng(0)
    labels = ["asphalt"] * 6 + ["grass"] * 5
    x = np.array([cycle_features(synthetic_cycle(lab, rng)) for lab in labels])
    return train(
        x, labels, metadata={"worlds": ["park-straight"], "created_utc": "2026-12-16T00:00:00Z", **(meta or {})}
    )


def test_a_card_is_stored_in_the_model_file_and_read_back(tmp_path):
    model = _model()
    v = {"accuracy": 0.95, "sub_accuracy": 0.9, "cycles_per_label": {"asphalt": 3, "grass": 3}}
    model.metadata["card"] = build_card(model.metadata, Settings(), validation=v, drive="manual")
    path = save_model(model, tmp_path / "m.skops")
    card = card_of(load_model(path))
    assert card["card"] == "stored" and card["terrains"] == ["asphalt", "grass"]
    assert card["cycles_per_terrain"] == {"asphalt": 6, "grass": 5} and card["n_cycles"] == 11
    assert card["validation_accuracy"] == 0.95 and card["validation_cycles_per_terrain"] == {"asphalt": 3, "grass": 3}
    assert card["robot"] == "sim:park-straight" and card["drive"] == "manual" and card["chosen_on"] == "validation walk"
    assert card["feature_version"] == FEATURE_VERSION and card["settings_sha256"] == settings_hash(Settings())
    assert "validation accuracy: 95.0% (by sub-terrain 90.0%)" in card_text(card)
    assert not list(tmp_path.glob(".*.tmp"))  # written by one atomic rename, with the model


def test_a_model_without_a_card_still_loads_and_says_what_it_knows(tmp_path):
    old = load_model(default_model_path())
    old.metadata.pop("card", None)  # as the files written before models carried cards
    shipped = card_of(load_model(save_model(old, tmp_path / "old.skops")))
    assert shipped["card"] == "derived" and shipped["validation_accuracy"] is None
    assert shipped["cycles_per_terrain"] and sum(shipped["cycles_per_terrain"].values()) == shipped["n_cycles"]
    assert shipped["robot"].startswith("sim:") and shipped["feature_version"] == FEATURE_VERSION
    assert "no card in the file" in card_text(shipped)
    json.dumps(shipped)  # REST and --json serve it as it is


def test_the_settings_hash_names_the_settings():
    assert settings_hash(Settings()) == settings_hash(Settings())
    assert settings_hash(Settings(terrain={"svm_c": 3.0})) != settings_hash(Settings())
    assert robot_of(["real"]) == "real" and robot_of(["lab", "park-curved"]) == "sim:lab,park-curved"


def test_the_card_names_the_borders_known_only_from_their_mirror_images():
    rng = np.random.default_rng(1)
    labels = ["asphalt"] * 6 + ["asphalt-grass"] * 6 + ["grass"] * 6
    x = np.array([cycle_features(synthetic_cycle(lab, rng)) for lab in labels])
    model = train(x, labels, mirror=True)
    assert "grass-asphalt" in model.sub_labels and model.metadata["mirrored"] == ["grass-asphalt"]
    card = build_card(model.metadata, Settings())
    assert card["mirrored"] == ["grass-asphalt"] and card["cycles_per_terrain"]["asphalt-grass"] == 6
    assert "mirrored borders (the mirror images of recorded ones): grass-asphalt" in card_text(card)
    plain = build_card(train(x, labels).metadata, Settings())
    assert plain["mirrored"] is None and "mirrored borders (the mirror images of recorded ones): -" in card_text(plain)
