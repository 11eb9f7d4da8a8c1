"""Class map (Table 5.1, Fig. 5.2/5.3), SVM training and CV report, model (de)serialisation."""

import numpy as np
import pytest
import skops.io as sio

from perception.terrain import classifier as C
from perception.terrain.classes import ClassMap, ClassMapError, TerrainClass
from perception.terrain.features import FEATURE_VERSION, cycle_features
from perception.terrain.report import accuracy_by_turn, confusion_png
from perception.terrain.synthetic import synthetic_cycle

PARK = ["asphalt", "grass", "dirt", "asphalt-grass", "grass-asphalt", "asphalt-dirt", "dirt-asphalt"]


def test_seed_class_map():
    m = ClassMap()
    want = {
        "asphalt": "On",
        "grass": "Off",
        "dirt": "Off",
        "asphalt-grass": "Off_right",
        "grass-asphalt": "Off_left",  # Fig. 5.3
        "asphalt-dirt": "Off_right",
        "dirt-asphalt": "Off_left",
        "wood": "On",
        "pillows": "Off",
        "wood-pillows": "Off_right",
        "pillows-wood": "Off_left",  # Fig. 5.2
        "gravel": "Off",
        "gravel-asphalt": "Off_left",
        "grass-dirt": "Off",
    }
    assert {k: m.generic(k) for k in want} == want


def test_class_map_is_data():
    m = ClassMap(road=frozenset({"gravel"}), overrides={"asphalt": "Off"})
    assert m.generic("gravel-grass") == "Off_right" and m.generic("asphalt") == "Off"
    assert ClassMap.from_dict(m.to_dict()) == m
    for bad in ["", "a-b-c", "asphalt-", None]:
        with pytest.raises(ClassMapError):
            m.generic(bad)  # type: ignore[arg-type]  # None on purpose
    with pytest.raises(ClassMapError, match="not one of"):
        ClassMap(overrides={"x": "Maybe"})


@pytest.fixture(scope="module")
def park():
    rng = np.random.default_rng(7)
    x, y = [], []
    for lab in PARK:
        for i in range(30):
            x.append(cycle_features(synthetic_cycle(lab, rng, index=i)))
            y.append(lab)
    return np.array(x), y


def test_two_fold_cv_on_distinct_terrains(park):
    x, y = park
    r = C.cross_validate(x, y, folds=2)
    assert r.n_cycles == 210 and r.labels == ["On", "Off", "Off_left", "Off_right"]
    assert r.accuracy >= 0.95 and r.sub_accuracy >= 0.9
    assert all(v is not None and v >= 0.9 for v in r.per_class_recall.values())
    assert sum(map(sum, r.confusion)) == 210 and sum(map(sum, r.sub_confusion)) == 210
    assert [sum(row) for row in r.confusion] == [30, 60, 60, 60]
    text = r.to_text()
    assert "per sub-terrain" in text and "asphalt-grass" in text and "Off_right" in text
    assert confusion_png(r).startswith(b"\x89PNG\r\n\x1a\n")
    d = r.to_dict()
    assert {"accuracy", "per_class_recall", "labels", "confusion"} <= d.keys()


def test_cv_does_not_leak_labels(park):
    x, y = park
    shuffled = list(np.random.default_rng(0).permutation(y))
    assert C.cross_validate(x, shuffled, folds=2).sub_accuracy < 0.4  # chance is 1/7


def test_train_predict_and_roundtrip(park):
    x, y = park
    m = C.train(x, y, metadata={"worlds": ["synthetic"]})
    assert set(m.sub_labels) == set(PARK)
    assert m.metadata["cycles_per_label"]["asphalt"] == 30 and m.metadata["worlds"] == ["synthetic"]
    pred = m.predict(x[:40])
    assert [m.predict_one(v).value for v in x[:40]] == pred
    assert m.predict_one(x[0]) is TerrainClass.ON
    m2 = C.loads(C.dumps(m), source="m.skops")
    assert m2.predict(x) == m.predict(x)
    assert m2.class_map == m.class_map and m2.metadata == m.metadata and m2.feature_version == FEATURE_VERSION
    assert sio.get_untrusted_types(data=C.dumps(m)) == []


def test_model_of_another_feature_version_refused(park):
    x, y = park
    m = C.train(x, y)
    m.feature_version = FEATURE_VERSION + 1
    with pytest.raises(
        C.TerrainModelError, match=r"old.skops: model was trained on feature version 2.*computes version 1"
    ):
        C.loads(C.dumps(m), source="old.skops")


def test_corrupt_and_foreign_models_refused():
    with pytest.raises(C.TerrainModelError, match=r"x.skops: not a readable terrain model"):
        C.loads(b"this is not a zip", source="x.skops")
    with pytest.raises(C.TerrainModelError, match=r"y.skops: not a hexroad terrain model"):
        C.loads(sio.dumps({"hello": 1}), source="y.skops")


def test_bad_training_data(park):
    x, y = park
    with pytest.raises(C.TrainingError, match="without a label"):
        C.train(x, y[:-1] + [""])
    bad = x.copy()
    bad[5, 3] = np.nan
    with pytest.raises(C.TrainingError, match=r"NaN.*sample 5"):
        C.train(bad, y)
    few = x[:33], y[:33]  # 30 asphalt + 3 grass
    with pytest.raises(C.TrainingError, match=r"too few cycles: 'grass' has 3; need at least 5"):
        C.train(*few)
    with pytest.raises(C.TrainingError, match="only one sub-terrain"):
        C.train(x[:30], y[:30])
    with pytest.raises(C.TrainingError, match="shape"):
        C.train(x[:, :10], y)
    with pytest.raises(ClassMapError):
        C.train(x, ["a-b-c"] * 30 + y[30:])


def test_accuracy_by_turn_hand_computed():
    turn = [0.0, 0.0, 0.0, 0.05, -0.05, 0.06, 0.2]
    true = ["On", "On", "Off", "On", "Off_left", "On", "Off"]
    pred = ["On", "Off", "Off", "On", "Off", "On", "On"]
    rows = accuracy_by_turn(turn, true, pred, edges=(0.0, 1e-6, 0.055, 0.1, float("inf")))
    assert [(r["lo_rad_s"], r["n"], round(r["accuracy"], 4)) for r in rows] == [
        (0.0, 3, 0.6667),  # straight: 2 of 3
        (1e-6, 2, 0.5),  # |±0.05|: 1 of 2
        (0.055, 1, 1.0),
        (0.1, 1, 0.0),
    ]
    with pytest.raises(ValueError, match="2 turn rates for 1 predictions"):
        accuracy_by_turn([0.0, 0.1], ["On"], ["On"])


def _synthetic(labels, n, seed):
    rng = np.random.default_rng(seed)
    x = np.array([cycle_features(synthetic_cycle(lab, rng)) for lab in labels for _ in range(n)])
    return x, [lab for lab in labels for _ in range(n)]


def test_select_kernel_scores_every_pair_on_the_validation_walk_and_takes_the_best():
    labels = ["asphalt", "grass", "asphalt-grass"]
    x, y = _synthetic(labels, 8, 1)
    xv, yv = _synthetic(labels, 4, 2)  # another walk
    choice = C.select_kernel(x, y, xv, yv, gammas=("scale", 1e-3, 1e-9), cs=(0.01, 10.0))
    assert [(r["gamma"], r["c"]) for r in choice.grid] == [
        ("scale", 0.01), ("scale", 10.0), (1e-3, 0.01), (1e-3, 10.0), (1e-9, 0.01), (1e-9, 10.0)
    ]  # fmt: skip
    # each row is the accuracy of that model on the validation walk (generic class, Eq. 4.1)
    truth = np.array(ClassMap().map(yv))
    for r in choice.grid:
        pred = C.make_pipeline(r["c"], r["gamma"]).fit(x, y).predict(xv)
        assert r["accuracy"] == float(np.mean(np.array(ClassMap().map(pred)) == truth))
        assert r["sub_accuracy"] == float(np.mean(pred == np.array(yv)))
    best = max((r["accuracy"], r["sub_accuracy"]) for r in choice.grid)
    assert (choice.accuracy, choice.sub_accuracy) == best
    # among the pairs that tie with the best, the smoothest: the smallest gamma ("scale" = 1/240), then C
    tied = [r for r in choice.grid if (r["accuracy"], r["sub_accuracy"]) == best]
    width = {"scale": 1 / 240}
    assert min(tied, key=lambda r: (width.get(r["gamma"], r["gamma"]), r["c"])) == next(
        r for r in choice.grid if (r["gamma"], r["c"]) == (choice.gamma, choice.c)
    )


def test_select_kernel_refuses_a_validation_walk_of_a_terrain_never_trained():
    x, y = _synthetic(["asphalt", "grass"], 6, 1)
    xv, yv = _synthetic(["asphalt", "dirt"], 2, 2)
    with pytest.raises(C.TrainingError, match="validation: sub-terrain\\(s\\) dirt not in the training rounds"):
        C.select_kernel(x, y, xv, yv)
