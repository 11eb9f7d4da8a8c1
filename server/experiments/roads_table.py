"""The road-keeping table of `hexroad bench roads` from its rows: one line per scenario, controller
(and grid point), the figures of the seed's §5.4 runs. Pure functions of the rows."""

from __future__ import annotations

from collections.abc import Sequence


def _grid_label(row: dict) -> str:
    return " ".join(f"{k}={v}" for k, v in sorted((row.get("grid") or {}).items()))


def summarise(rows: Sequence[dict]) -> list[dict]:
    """Per (scenario, controller, settings file, grid point), in first-seen order, runs sorted by seed:

    on_road mean and worst (the smallest on_road_fraction), max lateral mean and worst (the
    largest), ended on road (count of n), and per seed the switches and the final heading error."""
    groups: dict[tuple[str, str, str, str], list[dict]] = {}
    for r in rows:
        groups.setdefault((r["scenario"], r["controller"], r.get("config", "default"), _grid_label(r)), []).append(r)
    out = []
    for (scenario, controller, config, grid), runs in groups.items():
        runs = sorted(runs, key=lambda r: r["seed"])
        on = [float(r["on_road_fraction"]) for r in runs]
        lat = [float(r["max_lateral_m"]) for r in runs]
        n = len(runs)
        out.append(
            {
                "scenario": scenario,
                "controller": controller,
                "config": config,
                "grid": grid,
                "runs": n,
                "seeds": [r["seed"] for r in runs],
                "on_road_mean": round(sum(on) / n, 4),
                "on_road_worst": min(on),
                "max_lateral_mean_m": round(sum(lat) / n, 4),
                "max_lateral_worst_m": max(lat),
                "ended_on_road": sum(bool(r["ended_on_road"]) for r in runs),
                "switches": [r["switches"] for r in runs],
                "final_heading_error_deg": [r["final_heading_error_deg"] for r in runs],
            }
        )
    return out


def markdown(summary: Sequence[dict]) -> str:
    """The summary as a Markdown table (a config column only when some line is not of the default
    settings, a grid column only when some line has grid values)."""
    with_grid = any(g["grid"] for g in summary)
    with_config = any(g.get("config", "default") != "default" for g in summary)
    head = ["scenario", "controller"] + (["config"] if with_config else []) + (["grid"] if with_grid else [])
    head += [
        "runs (seeds)",
        "on_road mean (worst)",
        "max lateral m mean (worst)",
        "ended on road",
        "switches",
        "final heading error °",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for g in summary:
        cells = [g["scenario"], g["controller"]] + ([g.get("config", "default")] if with_config else [])
        cells += [g["grid"] or "-"] if with_grid else []
        cells += [
            f"{g['runs']} ({', '.join(str(s) for s in g['seeds'])})",
            f"{g['on_road_mean']:.2f} ({g['on_road_worst']:.2f})",
            f"{g['max_lateral_mean_m']:.2f} ({g['max_lateral_worst_m']:.2f})",
            f"{g['ended_on_road']}/{g['runs']}",
            ", ".join(str(s) for s in g["switches"]),
            ", ".join(f"{e:+.0f}" for e in g["final_heading_error_deg"]),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
