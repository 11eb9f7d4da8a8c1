"""Gait-phase features (§2.2.3) on hand-made signals with known statistics."""

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from perception.records import GaitCycle, ServoSample
from perception.terrain.features import (
    FEATURE_VERSION,
    N_FEATURES,
    CycleWindow,
    FeatureError,
    _resample,
    combine_cycles,
    cycle_features,
    feature_names,
    features,
)
from perception.terrain.synthetic import synthetic_cycle

# 20 Hz ticks, 8 phases of 0.2 s (4 ticks each): t = 0, 0.05, ..., 1.55
T = np.arange(32) * 0.05
PH = np.repeat(np.arange(8), 4)


def stats(f, servo, phase):
    i = (servo * 8 + phase) * 5
    return dict(zip(("min", "max", "mean", "median", "std"), f[i : i + 5]))


def signals():
    e = np.zeros((32, 6))
    e[:, 0] = T  # a ramp: PCHIP reproduces lines exactly
    e[:, 1] = 3.0  # a constant
    e[:, 2] = -2 * T + 1
    e[:, 3] = 10 * T
    e[:, 4] = 0.0
    e[:, 5] = 5.0
    return e


def test_layout_and_version():
    assert N_FEATURES == 240 and isinstance(FEATURE_VERSION, int)
    names = feature_names()
    assert len(names) == 240 and len(set(names)) == 240
    assert names[:6] == [
        "LF.coxa/BL/min",
        "LF.coxa/BL/max",
        "LF.coxa/BL/mean",
        "LF.coxa/BL/median",
        "LF.coxa/BL/std",
        "LF.coxa/UP/min",
    ]
    assert names[(4 * 8 + 7) * 5 + 4] == "RF.femur/D'/std"


def test_known_statistics_of_a_ramp_and_a_constant():
    f = features(T, PH, signals())
    assert not np.isnan(f).any()
    # phase 0 covers the 100 Hz instants 0.00 .. 0.19 of the ramp e = t
    g = np.arange(20) * 0.01
    s = stats(f, 0, 0)
    assert s["min"] == pytest.approx(0.0, abs=1e-12)
    assert s["max"] == pytest.approx(0.19)
    assert s["mean"] == pytest.approx(0.095)
    assert s["median"] == pytest.approx(0.095)
    assert s["std"] == pytest.approx(0.01 * np.sqrt((20**2 - 1) / 12))  # population std of 20 steps
    assert s["std"] == pytest.approx(g.std())
    # phase 3 (D): 0.60 .. 0.79
    s = stats(f, 0, 3)
    assert (s["min"], s["max"], s["mean"]) == pytest.approx((0.60, 0.79, 0.695))
    # the last phase D' runs to the last tick: 1.40 .. 1.55, 16 instants
    s = stats(f, 0, 7)
    assert (s["min"], s["max"], s["mean"]) == pytest.approx((1.40, 1.55, 1.475))
    for p in range(8):
        assert stats(f, 1, p) == pytest.approx({"min": 3, "max": 3, "mean": 3, "median": 3, "std": 0})
    s = stats(f, 2, 1)  # e = 1 - 2t over 0.20 .. 0.39
    assert (s["min"], s["max"]) == pytest.approx((1 - 0.78, 1 - 0.40))
    s = stats(f, 3, 2)  # e = 10 t over 0.40 .. 0.59
    assert (s["min"], s["max"], s["median"]) == pytest.approx((4.0, 5.9, 4.95))


def test_missing_reads_are_interpolated_and_held_at_the_ends():
    e = signals()
    full = features(T, PH, e)
    e2 = e.copy()
    e2[1:-1:2, 0] = np.nan  # LF coxa read only every other tick (10 Hz): a line is still a line
    e2[1:-1:3, 3] = np.nan
    got = features(T, PH, e2)
    assert got == pytest.approx(full, abs=1e-9)
    e3 = e.copy()
    e3[:10, 0] = np.nan  # first read at t = 0.5: held constant before it
    f = features(T, PH, e3)
    assert stats(f, 0, 0) == pytest.approx({"min": 0.5, "max": 0.5, "mean": 0.5, "median": 0.5, "std": 0.0})
    assert stats(f, 0, 7) == pytest.approx(stats(full, 0, 7))


def test_resampling_is_scipy_pchip():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.02, 0.05, 80))
    e = rng.normal(0, 5, (80, 6))
    e[rng.random((80, 6)) < 0.4] = np.nan
    at = np.linspace(t[0] - 0.05, t[-1] + 0.05, 400)
    got = _resample(t, e, at, "x")
    for k in range(6):
        v = ~np.isnan(e[:, k])
        ref = PchipInterpolator(t[v], e[v, k])(np.clip(at, t[v][0], t[v][-1]))
        np.testing.assert_allclose(got[:, k], ref, atol=1e-9)
    # two reads: linear
    e2 = np.full((80, 6), np.nan)
    e2[[5, 50], :] = [[0.0] * 6, [9.0] * 6]
    mid = np.array([(t[5] + t[50]) / 2])
    assert _resample(t, e2, mid, "x")[0] == pytest.approx([4.5] * 6)


def test_phase_shorter_than_a_resampling_step_uses_its_tick():
    t = np.array([0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.603, 0.607, 0.7, 0.8, 0.9])
    ph = np.array([0, 1, 2, 2, 2, 2, 3, 4, 5, 6, 7])
    e = np.tile(t[:, None], (1, 6))
    f = features(t, ph, e)
    assert not np.isnan(f).any()
    s = stats(f, 0, 3)
    assert s == pytest.approx({"min": 0.603, "max": 0.603, "mean": 0.603, "median": 0.603, "std": 0.0})


def test_bad_cycles_raise_clear_errors():
    e = signals()
    with pytest.raises(FeatureError, match=r"no samples in gait phase\(s\) D'"):
        features(T[:28], PH[:28], e[:28])
    bad = e.copy()
    bad[:, 4] = np.nan
    bad[7, 4] = 1.0
    with pytest.raises(FeatureError, match=r"servo 4 \(RF.femur\) has 1 valid reads"):
        features(T, PH, bad, where="gait cycle 7")
    with pytest.raises(FeatureError, match="strictly increasing"):
        features(T[::-1], PH, e)
    bad = e.copy()
    bad[3, 0] = np.inf
    with pytest.raises(FeatureError, match="inf"):
        features(T, PH, bad)
    with pytest.raises(FeatureError, match="servos"):
        features(T, PH, e[:, :3])
    with pytest.raises(FeatureError, match="phase index"):
        features(T, PH + 1, e)


def _cycle(err, t=T, ph=PH):
    samples = []
    for i in range(len(t)):
        goal = np.full(18, 500.0)
        present = np.full(18, np.nan)
        present[[0, 1, 2, 9, 10, 11]] = goal[[0, 1, 2, 9, 10, 11]] + err[i]
        samples.append(ServoSample(float(t[i]), int(ph[i]), goal, present, np.ones(6, bool)))
    return GaitCycle(3, float(t[0]), float(t[-1]), tuple(samples), 0.04, 0.0)


def test_gait_cycle_input_equals_arrays():
    e = signals()
    assert cycle_features(_cycle(e)) == pytest.approx(features(T, PH, e))
    c = synthetic_cycle("asphalt-grass", np.random.default_rng(0))
    f = cycle_features(c)
    assert f.shape == (240,) and np.isfinite(f).all()


def test_three_cycles_are_averaged():
    a, b, c = np.zeros(240), np.ones(240), np.full(240, 5.0)
    assert combine_cycles([a, b, c]) == pytest.approx(np.full(240, 2.0))
    assert combine_cycles(b) == pytest.approx(b)
    with pytest.raises(FeatureError):
        combine_cycles(np.zeros((2, 10)))
    w = CycleWindow(3)
    for v in (a, b):
        w.push(v)
    assert not w.ready
    w.push(c)
    w.push(b)  # a drops out
    assert w.ready and len(w) == 3
    assert w.combined() == pytest.approx(np.full(240, 7 / 3))
    w.clear()
    with pytest.raises(FeatureError):
        w.combined()
