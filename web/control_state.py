"""Which of the dashboard's buttons can act now, and what is busy: pure functions of the runtime's
status (``Snapshot.status()``), so the rules are unit tests away from viser.

A button is enabled only when pressing it would do something the runtime accepts: Start when the
robot is not already following the road or learning, Stop when anything moves or a mode is set,
the wizard's steps that its state takes (control.learning.ACTIONS_IN_STATE), "Revert to the shipped
model" when another model classifies. Work that takes time (the wizard's training, a model load)
is shown as busy, and the buttons it would race are disabled meanwhile.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from control.learning import ACTIONS_IN_STATE, LearningState
from server.runtime.snapshot import Mode

#: Wizard states in which a session is over: a new one may start.
_ENDED = (LearningState.DONE.value, LearningState.CANCELLED.value)


@dataclass(frozen=True)
class Enabled:
    """For each of the dashboard's buttons (or group of buttons): can it act now."""

    start: bool
    stop: bool
    teleop: bool
    learn_start: bool
    steps: frozenset[str]  # the wizard's steps that can act
    revert_model: bool
    clear_faults: bool


def enabled(status: dict[str, Any], *, sim: bool, loading_model: bool = False) -> Enabled:
    """The buttons that can act in ``status``; ``loading_model``: a model load the dashboard started is running."""
    mode, running = status["mode"], status["running"]
    learning = status.get("learning") or None
    state = learning["state"] if learning else None
    training = state == LearningState.TRAINING.value
    steps = frozenset(ACTIONS_IN_STATE[LearningState(state)]) if state else frozenset()
    if not sim:
        steps -= {"place"}
    model = status.get("terrain_model") or {}
    return Enabled(
        start=mode in (Mode.IDLE, Mode.TELEOP) or (mode == Mode.AUTONOMOUS and not running),
        stop=running or mode != Mode.IDLE,
        teleop=mode != Mode.LEARNING or (learning is not None and learning.get("drive") == "manual"),
        learn_start=state is None or state in _ENDED,
        steps=steps,
        revert_model=bool(model) and model.get("source") != "shipped" and not loading_model and not training,
        clear_faults=sim and bool(status.get("faults")),
    )


def busy(status: dict[str, Any], *, loading_model: bool = False) -> str:
    """What is taking time now, for a person ("" when nothing is)."""
    learning = status.get("learning") or {}
    if loading_model:
        return "⏳ loading the shipped terrain model…"
    if learning.get("state") == LearningState.TRAINING.value:
        n = sum(learning.get("collected", {}).values())
        doing = str(learning.get("message", "")).removeprefix("training: ").removesuffix("; wait")
        return f"⏳ training the terrain model on {n} cycles: {doing}…"
    return ""


def fitted_on_walk(card: dict[str, Any] | None) -> bool:
    """Whether a model's card says it was fitted on its validation walk too (learning.refit_with_validation)."""
    return (card or {}).get("fitted_on") == "training rounds and validation walk"


def model_markdown(status: dict[str, Any]) -> str:
    """The terrain model that classifies, for a person."""
    model = status.get("terrain_model")
    if not model:
        return "terrain model: none (the tactile controller sees On)"
    terrains = ", ".join(model["terrains"])
    text = f"terrain model: **{model['source']}** ({len(model['terrains'])} sub-terrains: {terrains})"
    card = model.get("card") or {}
    if not card:
        return text
    per = card.get("cycles_per_terrain") or {}
    val = card.get("validation_accuracy")
    lines = [
        text,
        f"- {card.get('n_cycles') or sum(per.values()) or '?'} training cycles"
        + (f" ({', '.join(f'{k} {v}' for k, v in per.items())})" if per else "")
        + (" of the rounds and the validation walk" if fitted_on_walk(card) else ""),
        "- validation walk: "
        + (f"**{val:.1%}**" if val is not None else "none")
        + (f", gamma {card.get('svm_gamma')}, C {card.get('svm_c')}" if card.get("svm_c") is not None else ""),
        f"- {card.get('robot') or 'robot unknown'}, {card.get('created_utc') or 'date unknown'}, "
        f"feature version {card.get('feature_version')}"
        + (f", settings {card['settings_sha256']}" if card.get("settings_sha256") else "")
        + (" (no card in the file: from its metadata)" if card.get("card") == "derived" else ""),
    ]
    return "\n".join(lines)
