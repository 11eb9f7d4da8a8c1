"""The mirror image of a cycle's features (perception/terrain/mirror.py): hand-computed cases."""

import numpy as np
import pytest

from perception.terrain.features import feature_names
from perception.terrain.mirror import mirror_features, mirror_label, with_mirrored_borders

NAMES = feature_names()


def at(name: str) -> int:
    return NAMES.index(name)


def test_lf_coxa_becomes_rf_coxa_half_a_cycle_later_with_its_sign_flipped() -> None:
    x = np.zeros(240)
    for stat, v in {"min": 1.0, "max": 3.0, "mean": 2.0, "median": 2.5, "std": 0.5}.items():
        x[at(f"LF.coxa/BL/{stat}")] = v
    x[at("LF.femur/F/mean")] = 7.0
    x[at("RF.tibia/UP'/max")] = -4.0
    m = mirror_features(x)
    want = {"min": -3.0, "max": -1.0, "mean": -2.0, "median": -2.5, "std": 0.5}
    assert {s: m[at(f"RF.coxa/BL'/{s}")] for s in want} == want
    assert m[at("RF.femur/F'/mean")] == 7.0  # femur: same sign, the other tripod's phase
    assert m[at("LF.tibia/UP/max")] == -4.0
    assert np.count_nonzero(m) == np.count_nonzero(x)


def test_the_mirror_of_the_mirror_is_the_cycle() -> None:
    x = np.random.default_rng(3).normal(size=(5, 240))
    assert np.array_equal(mirror_features(mirror_features(x)), x)
    assert mirror_features(x[0]).shape == (240,)
    with pytest.raises(ValueError, match="240"):
        mirror_features(np.zeros(239))


def test_labels_and_the_augmented_set() -> None:
    assert mirror_label("asphalt-dirt") == "dirt-asphalt" and mirror_label("grass") == "grass"
    x = np.arange(3 * 240, dtype=float).reshape(3, 240)
    xs, labs = with_mirrored_borders(x, ["asphalt", "asphalt-dirt", "grass"])
    assert list(labs) == ["asphalt", "asphalt-dirt", "grass", "dirt-asphalt"]
    assert np.array_equal(xs[:3], x) and np.array_equal(xs[3], mirror_features(x[1]))
    same, labs = with_mirrored_borders(x[:1], ["asphalt"])
    assert np.array_equal(same, x[:1]) and list(labs) == ["asphalt"]
    # Both sides recorded: nothing added, the recorded cycles are the better data.
    both, labs = with_mirrored_borders(x, ["asphalt-dirt", "dirt-asphalt", "asphalt-grass"])
    assert list(labs) == ["asphalt-dirt", "dirt-asphalt", "asphalt-grass", "grass-asphalt"]
    assert np.array_equal(both[3], mirror_features(x[2]))
