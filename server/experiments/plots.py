"""The seed's Fig. 5.12 for a run: (a) the track coloured by predicted terrain, (b) the decision
diagram: predicted terrain, image quality and steering over time, the background coloured by the
active controller (in the legend), the scenario's pushes (dashed lines) and camera faults (hatched)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from control.fusion import ActiveController

if TYPE_CHECKING:
    from server.robot.sim.world import World

#: Fig. 5.12a colours: On blue, Off red, Off_left orange, Off_right green.
TERRAIN_COLOURS = {"On": "#1f5fd6", "Off": "#d62728", "Off_left": "#ff8c1a", "Off_right": "#2ca02c"}
CONTROLLER_COLOURS = {ActiveController.VISUAL: "#dfe9f7", ActiveController.TACTILE: "#f7e3d9"}
TERRAIN_LEVELS = ["Off_right", "On", "Off_left", "Off"]
PUSH_COLOUR = "#7b2cbf"
FAULT_HATCH = "////"


def fault_spans(events: list[dict], end_s: float) -> list[tuple[float, float, str]]:
    """(start, end, kind) of each camera fault of a scenario's events: until its duration, the next
    clear, or the end of the run."""
    spans = []
    for i, e in enumerate(events):
        if e["kind"] != "fault":
            continue
        stop = e["at_s"] + e["duration_s"] if e.get("duration_s") else end_s
        clears = [c["at_s"] for c in events[i + 1 :] if c["kind"] == "clear" and c["at_s"] >= e["at_s"]]
        spans.append((e["at_s"], min([stop, end_s, *clears]), str(e["fault"])))
    return spans


def plot_run(result: dict, world: World, path: str | Path, title: str | None = None) -> Path:
    """Draw Fig. 5.12 of ``result`` (server.experiments.follow) into the PNG ``path``."""
    import matplotlib.pyplot as plt

    fig = figure_run(result, world, title)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def figure_run(result: dict, world: World, title: str | None = None) -> Any:
    """Fig. 5.12 of ``result`` as a matplotlib Figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    cycles = result["cycles"]
    t = np.array([c["t"] for c in cycles], dtype=float)
    fig = plt.figure(figsize=(12, 5.2), constrained_layout=True)
    gs = fig.add_gridspec(3, 2, width_ratios=[1.1, 1.4])
    ax = fig.add_subplot(gs[:, 0])
    # (a) the road and the track
    line = world.polyline
    d = np.diff(line, axis=0)
    n = np.column_stack([-d[:, 1], d[:, 0]]) / np.linalg.norm(d, axis=1)[:, None]
    n = np.vstack([n, n[-1:]])
    for side in (1, -1):
        edge = line + side * world.half_width * n
        ax.plot(edge[:, 0], edge[:, 1], color="0.45", lw=1)
    ax.plot(line[:, 0], line[:, 1], color="0.75", lw=0.8, ls="--")
    xs = np.array([c["x"] for c in cycles], dtype=float)
    ys = np.array([c["y"] for c in cycles], dtype=float)
    for k in range(1, len(cycles)):
        ax.plot(xs[k - 1 : k + 1], ys[k - 1 : k + 1], color=TERRAIN_COLOURS.get(cycles[k]["predicted"], "k"), lw=2.5)
    if len(xs):
        ax.plot(xs[0], ys[0], "ko", ms=5)
        pad = 1.0
        ax.set_xlim(xs.min() - pad, xs.max() + pad)
        ax.set_ylim(ys.min() - pad, ys.max() + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("(a) track, coloured by predicted terrain")
    for name, col in TERRAIN_COLOURS.items():
        ax.plot([], [], color=col, lw=3, label=name)
    ax.legend(loc="best", fontsize=8)
    # (b) decision diagram
    axes = [fig.add_subplot(gs[i, 1]) for i in range(3)]
    for a in axes:
        for k in range(len(cycles)):
            t0 = t[k - 1] if k else 0.0
            a.axvspan(t0, t[k], color=CONTROLLER_COLOURS.get(cycles[k]["active_controller"], "white"), lw=0)
    level = {name: i for i, name in enumerate(TERRAIN_LEVELS)}
    axes[0].step(t, [level.get(c["predicted"], np.nan) for c in cycles], where="post", color="k", label="predicted")
    axes[0].step(
        t, [level.get(c["true_class"], np.nan) for c in cycles], where="post", color="0.6", ls=":", label="true"
    )
    axes[0].set_yticks(range(len(TERRAIN_LEVELS)), TERRAIN_LEVELS)
    end_s = max(t[-1] if len(t) else 1.0, 1.0)
    events = result.get("events", [])
    for a in axes:
        for e in events:
            if e["kind"] == "push":
                a.axvline(e["at_s"], color=PUSH_COLOUR, ls="--", lw=1.2)
        for t0, t1, _ in fault_spans(events, end_s):
            a.axvspan(t0, t1, facecolor="none", edgecolor="0.35", hatch=FAULT_HATCH, lw=0)
    for e in events:
        if e["kind"] == "push":
            axes[0].annotate(
                f"push {e['yaw_deg']:+.0f}°",
                (e["at_s"], 1.0),
                xycoords=("data", "axes fraction"),
                xytext=(2, -10),
                textcoords="offset points",
                fontsize=7,
                color=PUSH_COLOUR,
            )
    handles, _ = axes[0].get_legend_handles_labels()
    handles += [Patch(color=CONTROLLER_COLOURS[c], label=f"{c.value} steers") for c in ActiveController]
    if any(e["kind"] == "push" for e in events):
        handles.append(plt.Line2D([], [], color=PUSH_COLOUR, ls="--", label="push"))
    faults = sorted({k for _, _, k in fault_spans(events, end_s)})
    if faults:
        handles.append(
            Patch(facecolor="none", edgecolor="0.35", hatch=FAULT_HATCH, label=f"fault: {', '.join(faults)}")
        )
    axes[0].legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, borderaxespad=0)
    axes[0].set_title(title or "(b) decision diagram")
    axes[1].plot(t, [c["image_quality"] for c in cycles], color="#444")
    axes[1].set_ylabel("image quality")
    axes[1].set_ylim(-0.05, 1.05)
    axes[2].plot(t, [c["steering_omega"] for c in cycles], color="#1f5fd6")
    axes[2].axhline(0, color="0.7", lw=0.8)
    axes[2].set_ylabel("ω [rad/s]")
    axes[2].set_xlabel("time [s]")
    for a in axes:
        a.set_xlim(0, end_s)
    return fig
