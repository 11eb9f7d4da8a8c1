"""The seed's experiments in lockstep (§5.4): what the switch does when the camera is covered,
and what vision alone does when it cannot see or is fooled. Minutes of simulated time each."""

import pytest

from server.experiments.follow import follow
from server.experiments.scenario import load_scenario

pytestmark = pytest.mark.slow


def test_lid_fused_hands_over_to_touch_while_the_lens_is_covered():
    result, _ = follow("fused", scenario=load_scenario("lid"), seconds=130, seed=0)
    cycles = result["cycles"]
    covered = [c for c in cycles if 101.0 < c["t"] <= 130.0]
    assert covered, "no gait cycle while the lens was covered"
    assert all(c["image_quality"] < 0.01 for c in covered)
    assert all(c["active_controller"] == "tactile" for c in covered)  # quality < low threshold (§4.4.1)
    before = [c for c in cycles if c["t"] < 95.0]
    assert sum(c["active_controller"] == "visual" for c in before) > 0.8 * len(before)
    assert result["switches"] >= 1


def test_lid_visual_alone_walks_off_the_road_after_the_push():
    result, _ = follow("visual", scenario=load_scenario("lid"), seconds=200, seed=0)
    assert not result["ended_on_road"]
    assert result["max_lateral_m"] > 1.0
    assert all(c["active_controller"] == "visual" for c in result["cycles"])


def test_false_positive_fools_vision_alone_onto_the_gravel():
    result, _ = follow("visual", scenario=load_scenario("false-positive"), seed=0)
    assert not result["ended_on_road"]
    assert result["on_road_fraction"] < 0.5
    # it walked onto the road-coloured verge, on the left: touch feels it, vision does not
    true = {c["true_sub_terrain"] for c in result["cycles"]}
    assert "gravel" in true or any(s.startswith("gravel") for s in true)


def test_false_positive_fused_recovers_from_the_gravel():
    """Fig. 5.12: vision leads the robot onto the road-coloured gravel, touch feels it, takes over,
    steers back, and hands back to vision on the road."""
    result, _ = follow("fused", scenario=load_scenario("false-positive"), seed=0)
    cycles = result["cycles"]
    on_gravel = [i for i, c in enumerate(cycles) if c["true_sub_terrain"] and "gravel" in c["true_sub_terrain"]]
    assert on_gravel, "vision did not lead the robot onto the gravel"
    tactile = [i for i, c in enumerate(cycles) if c["active_controller"] == "tactile"]
    assert tactile and tactile[0] >= on_gravel[0]  # touch took over once the feet were on it
    assert cycles[-1]["active_controller"] == "visual" and result["switches"] >= 2
    assert result["ended_on_road"] and abs(result["final_heading_error_deg"]) < 20
