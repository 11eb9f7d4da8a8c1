"""A terrain model's card: what it was trained on and how well it held on a walk it was not fitted to.

The card is stored *inside* the model file, in the skops file's metadata (``metadata["card"]``,
JSON): it is written with the model by one atomic rename (``server.terrain.dataset.save_model``),
so a kill leaves the old file or the new one with its card, never a model beside a stale sidecar,
and it loads as safely as the model (skops runs no code). A model without a card (the shipped one,
older files) still loads: :func:`card_of` then says what its training metadata knows and marks
the card ``derived``.

Fields: ``terrains``, ``cycles_per_terrain`` (training), ``validation_cycles_per_terrain``,
``validation_accuracy`` (generic class, on the validation walk; None without one), ``cv_accuracy``,
``svm_gamma``/``svm_c`` (and whether they were ``chosen_on`` the validation walk), ``fitted_on``
(the training rounds, or with ``learning.refit_with_validation`` the rounds and the walk: then the
cycles per terrain count both), ``mirrored`` (the borders known only from the mirror images of
recorded ones, ``terrain.mirror_borders``; None: not trained so), ``created_utc``,
``robot`` (``sim:<world>`` or ``real``), ``drive``, ``feature_version``, ``settings_sha256`` (of
the whole settings, service secrets masked: the same settings give the same hash).
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

from perception.terrain.classifier import TerrainModel
from perception.terrain.features import FEATURE_VERSION
from server.config.settings import Settings

CARD_VERSION = 1


def settings_hash(settings: Settings) -> str:
    """sha256 (hex, first 16) of the settings as JSON with sorted keys (secrets masked by pydantic)."""
    text = json.dumps(settings.model_dump(mode="json"), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def robot_of(worlds: list[str]) -> str:
    """``sim:<world>[,<world>...]`` for simulated worlds, ``real`` for the robot (world "real")."""
    sims = [w for w in worlds if w != "real"]
    if not sims:
        return "real"
    return "sim:" + ",".join(sims) + (" + real" if len(sims) < len(worlds) else "")


def build_card(
    metadata: dict[str, Any],
    settings: Settings,
    *,
    validation: dict[str, Any] | None = None,
    drive: str | None = None,
) -> dict[str, Any]:
    """The card of a model about to be saved, from its training metadata (classifier.train +
    training.train_dataset) and, with a validation walk, its result."""
    v = validation or {}
    return {
        "card_version": CARD_VERSION,
        "terrains": sorted(metadata.get("cycles_per_label", {})),
        "cycles_per_terrain": dict(sorted(metadata.get("cycles_per_label", {}).items())),
        "n_cycles": metadata.get("n_cycles"),
        "validation_cycles_per_terrain": v.get("cycles_per_label"),
        "validation_accuracy": v.get("accuracy"),
        "validation_sub_accuracy": v.get("sub_accuracy"),
        "cv_accuracy": metadata.get("cv_accuracy"),
        "svm_gamma": metadata.get("svm_gamma"),
        "svm_c": metadata.get("svm_c"),
        "chosen_on": "validation walk" if v else "settings (terrain.svm_gamma, terrain.svm_c)",
        "fitted_on": v.get("fitted_on", "training rounds"),
        "mirrored": metadata.get("mirrored"),
        "created_utc": metadata.get("created_utc"),
        "robot": robot_of(list(metadata.get("worlds", []))),
        "drive": drive,
        "feature_version": FEATURE_VERSION,
        "settings_sha256": settings_hash(settings),
    }


def card_of(model: TerrainModel) -> dict[str, Any]:
    """The model's card: stored (``"card": "stored"``), or what its metadata knows (``"derived"``;
    fields it cannot know are None)."""
    meta = model.metadata or {}
    stored = meta.get("card")
    if isinstance(stored, dict):
        return {**stored, "feature_version": model.feature_version, "card": "stored"}
    per_label = meta.get("cycles_per_label") or {}
    learning = meta.get("learning") or {}
    worlds = list(meta.get("worlds") or ([learning["world"]] if learning.get("world") else []))
    return {
        "card_version": None,
        "terrains": sorted(per_label) or list(model.sub_labels),
        "cycles_per_terrain": dict(sorted(per_label.items())) or None,
        "n_cycles": meta.get("n_cycles"),
        "validation_cycles_per_terrain": None,
        "validation_accuracy": None,
        "validation_sub_accuracy": None,
        "cv_accuracy": meta.get("cv_accuracy"),
        "svm_gamma": meta.get("svm_gamma"),
        "svm_c": meta.get("svm_c"),
        "chosen_on": None,
        "fitted_on": None,
        "mirrored": meta.get("mirrored"),
        "created_utc": meta.get("created_utc"),
        "robot": robot_of(worlds) if worlds else None,
        "drive": learning.get("drive"),
        "feature_version": model.feature_version,
        "settings_sha256": None,
        "card": "derived",
    }


def card_text(card: dict[str, Any]) -> str:
    """The card for a person, one field a line."""

    def pct(v: Any) -> str:
        return "-" if v is None else f"{v:.1%}"

    per = card.get("cycles_per_terrain") or {}
    val = card.get("validation_cycles_per_terrain") or {}
    lines = [
        f"card: {card.get('card')}"
        + ("" if card.get("card") == "stored" else " (no card in the file: what its metadata knows)"),
        f"terrains: {', '.join(card.get('terrains') or []) or '-'}",
        "cycles per terrain: " + (", ".join(f"{k} {n}" for k, n in per.items()) or "-"),
        "validation cycles per terrain: " + (", ".join(f"{k} {n}" for k, n in val.items()) or "-"),
        f"validation accuracy: {pct(card.get('validation_accuracy'))}"
        + (
            f" (by sub-terrain {pct(card.get('validation_sub_accuracy'))})"
            if card.get("validation_sub_accuracy") is not None
            else ""
        ),
        f"cross-validation accuracy: {pct(card.get('cv_accuracy'))}",
        f"kernel: gamma {card.get('svm_gamma')}, C {card.get('svm_c')}"
        + (f" (chosen on the {card['chosen_on']})" if card.get("chosen_on") == "validation walk" else ""),
        f"fitted on: {card.get('fitted_on') or '-'}",
        "mirrored borders (the mirror images of recorded ones): "
        + ("-" if card.get("mirrored") is None else ", ".join(card["mirrored"]) or "none new"),
        f"created: {card.get('created_utc') or '-'}",
        f"robot: {card.get('robot') or '-'}" + (f", drive {card['drive']}" if card.get("drive") else ""),
        f"feature version: {card.get('feature_version')}",
        f"settings sha256: {card.get('settings_sha256') or '-'}",
    ]
    return "\n".join(lines) + "\n"
