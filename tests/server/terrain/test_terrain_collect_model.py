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
    assert path.stat().st_size < 400_000  # a few hundred KB at most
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
    (+1 left, -1 right; 0: on the centre line)."""
    from server.robot.sim.simulator import SimRobot
    from server.robot.sim.world import load_world
    from server.runtime.lockstep import LockstepWalker
    from server.terrain.collect import Station, station_pose

    settings = Settings()
    model = load_model(default_model_path())
    world = load_world(world_name)
    lateral_m = side * (world.half_width + from_edge_m)
    robot = SimRobot(world, settings, seed=FRESH_SEED)
    robot.place(*station_pose(world, Station("test", 4.0, lateral_m, 0.0)))
    walker = LockstepWalker(robot, settings)
    walker.gait.command(settings.gait.default_speed_m_s, 0.0)
    window = CycleWindow(3, min_cycles=1)
    predicted, truth = [], []
    while len(walker.cycles) < cycles + 1:
        out = walker.tick()
        if out.cycle is None or len(walker.cycles) == 1:  # the first step from rest is not steady
            continue
        window.push(cycle_features(out.cycle))
        predicted.append(str(model.predict_one(window.combined())))
        truth.append(walker.truths[-1].terrain_class)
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
