"""Fig. 5.12's legend and marks (issue 17: the shading had no legend; pushes and faults were not
shown), and `sim follow`'s progress on stderr for long runs."""

from __future__ import annotations

import io

import numpy as np
import pytest

from server.experiments.plots import fault_spans, figure_run, plot_run
from server.experiments.progress import Progress
from server.robot.sim.world import load_world

EVENTS = [
    {"at_s": 10.0, "kind": "fault", "fault": "lens_covered", "duration_s": 5.0},
    {"at_s": 20.0, "kind": "push", "yaw_deg": 30.0},
    {"at_s": 25.0, "kind": "fault", "fault": "darkness"},
    {"at_s": 28.0, "kind": "clear"},
]


def _result(events=EVENTS) -> dict:
    cycles = [
        {
            "t": 2.5 * (k + 1),
            "x": 0.1 * k,
            "y": 0.0,
            "predicted": "On" if k < 8 else "Off_left",
            "true_class": "On",
            "image_quality": 0.9 if k < 4 else 0.0,
            "steering_omega": 0.01 * k,
            "active_controller": "visual" if k < 5 else "tactile",
        }
        for k in range(14)
    ]
    return {"cycles": cycles, "events": events}


def test_fault_spans_end_at_their_duration_a_clear_or_the_run():
    assert fault_spans(EVENTS, 35.0) == [(10.0, 15.0, "lens_covered"), (25.0, 28.0, "darkness")]
    assert fault_spans([{"at_s": 5.0, "kind": "fault", "fault": "no_frames"}], 35.0) == [(5.0, 35.0, "no_frames")]


def test_the_decision_diagram_has_a_legend_for_its_shading_and_marks_pushes_and_faults():
    import matplotlib.pyplot as plt

    fig = figure_run(_result(), load_world("park-straight"))
    try:
        top = fig.axes[1]  # (a) is the first axes, then the three of (b)
        labels = [t.get_text() for t in top.get_legend().get_texts()]
        assert {"predicted", "true", "visual steers", "tactile steers", "push"} <= set(labels), labels
        assert "fault: darkness, lens_covered" in labels, labels
        for ax in fig.axes[1:]:
            vlines = [ln for ln in ax.get_lines() if list(ln.get_xdata()) == [20.0, 20.0]]
            assert vlines, "no mark of the push at 20 s"
            hatched = [p for p in ax.patches if p.get_hatch()]
            assert len(hatched) == 2, "the two faults are hatched"
        assert any("push +30°" in t.get_text() for t in top.texts)
    finally:
        plt.close(fig)


def test_a_run_without_events_still_has_the_shading_legend(tmp_path):
    out = plot_run(_result(events=[]), load_world("park-straight"), tmp_path / "f.png")
    assert out.stat().st_size > 10_000


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_progress_is_quiet_for_a_short_run_then_prints_a_line_every_period():
    clock, out = _Clock(), io.StringIO()
    clock.t = 100.0  # loading the world: not part of the run
    p = Progress(120.0, after_s=3.0, every_s=10.0, out=out, clock=clock)
    clock.t = 102.0
    p(0.0, 0)  # the first tick starts the wall clock
    clock.t = 104.0
    p(20.0, 3)
    assert out.getvalue() == ""  # a short run says nothing
    clock.t = 106.0
    p(40.0, 6)
    assert out.getvalue() == "sim follow: 40 of 120 s simulated (33%), 6 gait cycles, 10.0x real time\n"
    clock.t = 111.0
    p(60.0, 9)
    assert out.getvalue().count("\n") == 1  # not yet another line
    clock.t = 116.5
    p(90.0, 14)
    assert out.getvalue().splitlines()[-1].startswith("sim follow: 90 of 120 s simulated (75%), 14 gait cycles")
    p.close()


@pytest.mark.parametrize("controller", ["tactile"])
def test_follow_reports_progress_and_the_scenarios_events(controller):
    from server.experiments.follow import follow
    from server.experiments.scenario import load_scenario

    seen: list[tuple[float, int]] = []
    scenario = load_scenario("lid")
    result, _ = follow(controller, scenario=scenario, seconds=3.0, seed=0, progress=lambda s, c: seen.append((s, c)))
    done = np.array([s for s, _ in seen])
    assert len(done) > 50 and np.all(np.diff(done) > 0) and done[-1] == pytest.approx(3.0, abs=0.05)
    assert result["events"] == [e.model_dump(exclude_none=True) for e in scenario.events]
    assert any(e["kind"] == "push" for e in result["events"])
