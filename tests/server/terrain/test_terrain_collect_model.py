"""The shipped terrain model: it loads, and it classifies fresh simulated gait cycles correctly.

Fresh = a simulator seed the model was not trained on (its datasets used seeds 1, 2, 3 and 5), so the
bumps, stones and read noise are new. Each case walks straight a few cycles from a placement and
takes the majority of the per-cycle predictions of the mean of the last 3 cycles (the runtime's
CycleWindow, §4.2.2).
"""

from collections import Counter

import pytest

from perception.terrain.features import FEATURE_VERSION, CycleWindow, cycle_features
from server.config.settings import Settings
from server.terrain.dataset import default_model_path, load_model

FRESH_SEED = 2024


def test_default_model_is_shipped_small_and_loads():
    path = default_model_path()
    assert path.name == "terrain_default.skops" and path.exists()
    assert path.stat().st_size < 500_000  # a few hundred KB at most (1240 cycles: 430 KB)
    model = load_model(path)
    assert model.feature_version == FEATURE_VERSION
    assert {"asphalt", "wood"} <= model.class_map.road
    assert model.class_map.generic("gravel") == "Off"  # grey like the road, but off it
    subs = set(model.sub_labels)
    for lab in (
        "asphalt",
        "grass",
        "dirt",
        "grass-asphalt",
        "asphalt-dirt",
        "gravel",
        "gravel-asphalt",
        "asphalt-grass",
        "wood",
        "pillows",
        "pillows-wood",
        "wood-pillows",
    ):
        assert lab in subs, lab
    assert model.metadata["cv_accuracy"] >= 0.962


def walk_and_classify(world_name: str, side: int, from_edge_m: float, cycles: int = 5) -> tuple[list[str], list[str]]:
    """Walk straight along the road, the body axis ``from_edge_m`` beyond the road edge on ``side``
    (+1 left, -1 right; 0: on the centre line); the cycles the runtime classifies (not the first)."""
    from server.experiments.walk import ConstantWalk
    from server.robot.sim.world import load_world
    from server.terrain.stations import Station, station_pose

    settings = Settings()
    model = load_model(default_model_path())
    world = load_world(world_name)
    lateral_m = side * (world.half_width + from_edge_m)
    window = CycleWindow(3, min_cycles=1)
    predicted, truth = [], []

    def on_cycle(ev, cycle_truth) -> None:
        if not ev.classifiable:  # the first step from rest is not steady
            return
        window.push(cycle_features(ev.cycle))
        predicted.append(str(model.predict_one(window.combined())))
        truth.append(cycle_truth.terrain_class)
        if len(predicted) == cycles:
            w.rt.close()

    start = station_pose(world, Station("test", 4.0, lateral_m, 0.0))
    w = ConstantWalk.start(world, settings, start=start, seed=FRESH_SEED, on_cycle=on_cycle)
    try:
        w.run(10.0 * (cycles + 2))
    finally:
        w.close()
    return predicted, truth


@pytest.mark.slow
@pytest.mark.parametrize(
    "world, side, from_edge_m, expected",
    [
        ("park-straight", 0, 0.0, "On"),  # asphalt
        ("park-straight", 1, 0.45, "Off"),  # grass
        ("park-straight", 1, 0.0, "Off_left"),  # grass-asphalt: astride the left edge
        ("park-straight", -1, 0.0, "Off_right"),  # asphalt-dirt
        ("park-gravel", 1, 0.0, "Off_left"),  # gravel-asphalt: road-grey, but soft and higher
    ],
)
def test_shipped_model_classifies_fresh_sim_cycles(world, side, from_edge_m, expected):
    predicted, truth = walk_and_classify(world, side, from_edge_m)
    assert all(t == expected for t in truth), truth  # the placement is what the case says
    top, n = Counter(predicted).most_common(1)[0]
    assert top == expected and n > len(predicted) / 2, predicted
