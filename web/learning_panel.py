"""The dashboard's learning wizard (§4.4.4, Fig. 4.6): plan the terrains, start a session, and the
user's steps (place, placed, repeat, more, next, train, accept, cancel), with the session's state
as text: what to do next, the round's progress and time left, and after training the validation
walk's accuracy and confusion matrix (a picture) for the user to judge before accepting the model."""

from __future__ import annotations

import io
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from server.learning.session import world_terrains
from server.runtime.interface import RuntimeInterface
from server.runtime.snapshot import Snapshot
from web.control_state import Enabled, fitted_on_walk
from web.controls import set_enabled

#: The wizard's steps, in the order of their buttons, with what each does.
STEP_HINTS = {
    "place": "the sim puts the robot on the terrain",
    "placed": "the robot stands there: walk and record",
    "repeat": "throw the round away, collect it again",
    "more": "keep the round, another one of the same terrain",
    "next": "keep the round, on to the next terrain (after the last: the validation walk, then training)",
    "train": "train the SVM on everything kept (gamma and C chosen on the validation walk)",
    "accept": "load the trained model (below the minimum validation accuracy: tick Confirm first)",
    "cancel": "end the session (the recorded cycles stay; a trained model is not loaded)",
}


def default_terrains(world: Any) -> list[str]:
    """What to learn by default: the world's road, verges and borders; on the real robot a park's."""
    if world is None:
        return ["asphalt", "grass", "grass-asphalt", "asphalt-grass"]
    return list(world_terrains(world))


def learning_markdown(view: dict | None) -> str:
    """The wizard's state for a person: what to do now, and what has been collected."""
    if not view:
        return "No session. Start one: the robot then waits to be placed on the first terrain."
    got = ", ".join(f"{k} {v}" for k, v in view["collected"].items())
    walk = "validation walk" if view.get("phase") == "validate" else "training rounds"
    lines = [
        f"**{view['state']}** — {view['message']}",
        f"- {walk}: terrain {min(view['terrain_index'] + 1, len(view['terrains']))} of {len(view['terrains'])}, "
        f"{view['cycles']} cycles each"
        + (f", validation walk {view['validate_cycles']} each" if view.get("validate_cycles") else "")
        + f", {view['drive']}",
        f"- kept cycles: {got}" + (f" ({view['discarded']} discarded)" if view["discarded"] else ""),
    ]
    earlier = view.get("earlier") or {}
    if earlier.get("cycles") or earlier.get("validation_cycles"):
        lines.append(
            "- with earlier data: "
            + ", ".join(f"{k} {v}" for k, v in earlier.get("cycles", {}).items())
            + (
                "; validation " + ", ".join(f"{k} {v}" for k, v in earlier["validation_cycles"].items())
                if earlier.get("validation_cycles")
                else ""
            )
        )
    if view.get("validated"):
        lines.append("- validation cycles: " + ", ".join(f"{k} {v}" for k, v in view["validated"].items()))
    if view["state"] == "collect":
        eta = view.get("eta_s")
        lines.append(
            f"- this round: {view['in_round']} of {view['round_cycles']} cycles"
            + (f", about {eta:.0f} s left" if eta is not None else "")
        )
    lines.append(f"- into `{view['out']}`")
    result = view.get("result") or {}
    if result.get("model"):
        lines.append(f"- model `{result['model']}` (2-fold CV {result['cv_accuracy']:.1%})")
    if result.get("validation_accuracy") is not None:
        low = view.get("below_minimum")
        lines.append(
            f"- **validation walk {result['validation_accuracy']:.1%}** on {result['validation_cycles']} cycles "
            f"(minimum {view['min_validation_accuracy']:.0%}{': BELOW, confirm to load it' if low else ''}); "
            f"gamma {result['svm_gamma']}, C {result['svm_c']:g} chosen on it"
            + ("; the model then fitted on the rounds and the walk" if fitted_on_walk(result.get("card")) else "")
        )
    return "\n".join(lines)


def png_pixels(path: str | Path) -> np.ndarray | None:
    """The RGB pixels of a PNG file (the validation confusion matrix), None if it cannot be read."""
    try:
        from PIL import Image

        with Image.open(io.BytesIO(Path(path).read_bytes())) as im:
            return np.asarray(im.convert("RGB"))
    except (OSError, ValueError):
        return None


class LearningPanel:
    """The "Learning" folder on ``gui``; commands go through ``command`` (the control panel's)."""

    def __init__(self, gui: Any, runtime: RuntimeInterface, command: Callable[..., None]) -> None:
        rt = runtime
        ls = rt.settings.learning
        with gui.add_folder("Learning", expand_by_default=False):
            terrains = gui.add_text(
                "Terrains",
                ", ".join(default_terrains(rt.world)),
                hint="sub-terrains in walking order; 'left-right' for a border (Table 5.1)",
            )
            cycles = gui.add_number("Cycles per terrain", ls.cycles_per_terrain, min=5, max=1000, step=1)
            validate = gui.add_number(
                "Validation cycles",
                ls.validation_cycles,
                min=0,
                max=1000,
                step=1,
                hint="per terrain, walked after the training rounds; gamma and C are chosen on them (0: none)",
            )
            drive = gui.add_dropdown("Drive", ["semi-autonomous", "manual"], initial_value=ls.drive)
            self._learn = b_learn = gui.add_button("Start learning")
            names = [n for n in STEP_HINTS if n != "place" or getattr(rt, "is_sim", False)]
            self._steps = {n: gui.add_button(n, hint=STEP_HINTS[n], disabled=True) for n in names}
            self._confirm = gui.add_checkbox(
                "Confirm below the minimum",
                False,
                hint="accept loads the model even if its validation accuracy is below learning.min_validation_accuracy",
            )
            self._markdown = gui.add_markdown(learning_markdown(None))
            self._image = gui.add_image(np.zeros((8, 8, 3), dtype=np.uint8), label="validation walk", visible=False)
        self._png = ""

        @b_learn.on_click
        def _(ev: Any) -> None:
            names = [t.strip() for t in terrains.value.split(",") if t.strip()]
            command(rt.start_learning, names, int(cycles.value), drive.value, None, int(validate.value))

        for name, button in self._steps.items():
            if name == "accept":
                button.on_click(lambda ev: command(rt.learning_action, "accept", bool(self._confirm.value)))
            else:
                button.on_click(lambda ev, name=name: command(rt.learning_action, name))

    def update(self, snap: Snapshot, can: Enabled) -> None:
        """Show the session's state when it changed; enable the steps its state takes."""
        text = learning_markdown(snap.learning)
        if text != self._markdown.content:
            self._markdown.content = text
        set_enabled(self._learn, can.learn_start)
        for name, button in self._steps.items():
            set_enabled(button, name in can.steps)
        png = str(((snap.learning or {}).get("result") or {}).get("validation_png") or "")
        if png != self._png:  # a new validation picture (or none: a new session)
            self._png = png
            pixels = png_pixels(png) if png else None
            if pixels is not None:
                self._image.image = pixels
            self._image.visible = pixels is not None
