"""The dashboard's learning wizard (§4.4.4, Fig. 4.6): plan the terrains, start a session, and the
user's steps (place, placed, repeat, more, next, train, cancel), with the session's state as text."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from server.learning.session import world_terrains
from server.runtime.interface import RuntimeInterface
from server.runtime.snapshot import Snapshot
from web.control_state import Enabled
from web.controls import set_enabled

#: The wizard's steps, in the order of their buttons, with what each does.
STEP_HINTS = {
    "place": "the sim puts the robot on the terrain",
    "placed": "the robot stands there: walk and record",
    "repeat": "throw the round away, collect it again",
    "more": "keep the round, another one of the same terrain",
    "next": "keep the round, on to the next terrain",
    "train": "train the SVM on everything kept",
    "cancel": "end the session (the recorded cycles stay)",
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
    lines = [
        f"**{view['state']}** — {view['message']}",
        f"- terrain {min(view['terrain_index'] + 1, len(view['terrains']))} of {len(view['terrains'])}, "
        f"{view['cycles']} cycles each, {view['drive']}",
        f"- kept cycles: {got}" + (f" ({view['discarded']} discarded)" if view["discarded"] else ""),
        f"- into `{view['out']}`",
    ]
    if view.get("result", {}).get("model"):
        lines.append(f"- model `{view['result']['model']}` (2-fold CV {view['result']['cv_accuracy']:.1%})")
    return "\n".join(lines)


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
            drive = gui.add_dropdown("Drive", ["semi-autonomous", "manual"], initial_value=ls.drive)
            self._learn = b_learn = gui.add_button("Start learning")
            names = [n for n in STEP_HINTS if n != "place" or getattr(rt, "is_sim", False)]
            self._steps = {n: gui.add_button(n, hint=STEP_HINTS[n], disabled=True) for n in names}
            self._markdown = gui.add_markdown(learning_markdown(None))

        @b_learn.on_click
        def _(ev: Any) -> None:
            names = [t.strip() for t in terrains.value.split(",") if t.strip()]
            command(rt.start_learning, names, int(cycles.value), drive.value)

        for name, button in self._steps.items():
            button.on_click(lambda ev, name=name: command(rt.learning_action, name))

    def update(self, snap: Snapshot, can: Enabled) -> None:
        """Show the session's state when it changed; enable the steps its state takes."""
        text = learning_markdown(snap.learning)
        if text != self._markdown.content:
            self._markdown.content = text
        set_enabled(self._learn, can.learn_start)
        for name, button in self._steps.items():
            set_enabled(button, name in can.steps)
