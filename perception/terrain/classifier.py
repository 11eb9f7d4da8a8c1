"""Terrain classifier: standard scaling + SVM over the gait-phase features (§2.2.3, §4.2.1).

The SVM is trained on the **sub-terrain** labels of the dataset (asphalt, grass, asphalt-grass, …)
and its answer is mapped to the generic class of T_C (Eq. 4.1) through the model's ClassMap
(Table 5.1, Fig. 5.2, 5.3). Training on sub-terrains rather than directly on the four generic
classes follows Table 5.1 (a sub-terrain × sub-terrain confusion matrix) and keeps each SVM class
compact: Off merges grass and dirt, which lie far apart in feature space. Confusions between two
sub-terrains of the same generic class (asphalt-dirt vs asphalt-grass) cost nothing for road
following and show only in the per-sub-terrain matrix.

One sample = the features of one gait cycle; the runtime classifies the mean of the last
``terrain.cycles_per_prediction`` classified cycles (``features.combine_cycles``), training and
cross-validation use single cycles as the seed's Table 5.1 does. SVC uses
``class_weight="balanced"`` so that a rarely recorded border is not sacrificed to the road (every
generic recall must reach 90 %).

A model is a :class:`TerrainModel`: the fitted scaler + SVC pipeline, the class map, the
FEATURE_VERSION it was trained on and training metadata. :func:`dumps` / :func:`loads` turn it into
bytes with skops (no code runs on load, unlike pickle); the file I/O is in ``server``. A model of
another feature version, a foreign or corrupt file → :class:`TerrainModelError` naming the source.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sklearn.model_selection import StratifiedKFold
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

from .classes import ClassMap, TerrainClass
from .features import FEATURE_VERSION, N_FEATURES
from .mirror import mirror_label, with_mirrored_borders
from .report import ClassificationReport, build_report

MODEL_FORMAT = "hexroad-terrain-model"
MODEL_FORMAT_VERSION = 1
#: Fewest gait cycles of one sub-terrain that training accepts.
MIN_CYCLES_PER_CLASS = 5


class TerrainModelError(ValueError):
    """A model file/bytes that cannot be used (foreign, corrupt, other feature version)."""


class TrainingError(ValueError):
    """Training data that cannot give a model (shape, NaN, missing labels, too few cycles)."""


@dataclass
class TerrainModel:
    """A trained terrain classifier (scaler + SVC on sub-terrains) and what it was trained on."""

    pipeline: Pipeline
    class_map: ClassMap
    feature_version: int = FEATURE_VERSION
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def sub_labels(self) -> list[str]:
        return [str(c) for c in self.pipeline.classes_]

    def predict_sub(self, x: np.ndarray) -> np.ndarray:
        """Sub-terrain label per row of x (k, 240) (or for one vector (240,))."""
        x = _as_2d(x)
        return self.pipeline.predict(x)

    def predict(self, x: np.ndarray) -> list[str]:
        """Generic class (string of GENERIC_CLASSES) per row of x."""
        return self.class_map.map(self.predict_sub(x))

    def predict_one(self, x: np.ndarray) -> TerrainClass:
        """Generic class of one feature vector (240,), e.g. ``combine_cycles`` of the last k."""
        scaler: StandardScaler = self.pipeline.named_steps["scaler"]
        svm: SVC = self.pipeline.named_steps["svm"]
        z = (np.asarray(x, dtype=float).reshape(1, -1) - scaler.mean_) / scaler.scale_
        return TerrainClass(self.class_map.generic(str(svm.predict(z)[0])))


def make_pipeline(c: float = 10.0, gamma: str | float = "scale") -> Pipeline:
    return Pipeline(
        [("scaler", StandardScaler()), ("svm", SVC(C=c, gamma=gamma, kernel="rbf", class_weight="balanced"))]
    )


def fit_pipeline(x: np.ndarray, labels: np.ndarray, c: float, gamma: str | float, mirror: bool = False) -> Pipeline:
    """The fitted pipeline; with ``mirror`` on the border cycles' mirror images too (perception/terrain/mirror.py)."""
    if mirror:
        x, labels = with_mirrored_borders(x, labels)
    return make_pipeline(c, gamma).fit(x, labels)


def validate_training_data(
    x: np.ndarray, labels: Sequence[str] | np.ndarray, min_per_class: int = MIN_CYCLES_PER_CLASS
) -> tuple[np.ndarray, np.ndarray]:
    """(x, labels) as arrays, or TrainingError naming the problem."""
    x = np.asarray(x, dtype=float)
    labels = np.asarray(labels, dtype=object)
    if x.ndim != 2 or x.shape[1] != N_FEATURES:
        raise TrainingError(f"features have shape {x.shape}, expected (n, {N_FEATURES})")
    if labels.shape != (x.shape[0],):
        raise TrainingError(f"{labels.shape[0]} labels for {x.shape[0]} feature vectors")
    bad = [i for i, lab in enumerate(labels) if not isinstance(lab, str) or not lab.strip()]
    if bad:
        raise TrainingError(f"{len(bad)} cycle(s) without a label (first: sample {bad[0]})")
    rows = np.nonzero(~np.isfinite(x).all(axis=1))[0]
    if rows.size:
        raise TrainingError(f"{rows.size} feature vector(s) contain NaN/inf (first: sample {rows[0]})")
    names, counts = np.unique(labels.astype(str), return_counts=True)
    if names.size < 2:
        raise TrainingError(f"only one sub-terrain ({names[0] if names.size else 'none'}); need at least 2")
    few = [(n, c) for n, c in zip(names, counts) if c < min_per_class]
    if few:
        listed = ", ".join(f"{str(n)!r} has {int(c)}" for n, c in few)
        raise TrainingError(f"too few cycles: {listed}; need at least {min_per_class} per sub-terrain")
    return x, labels.astype(str)


def train(
    x: np.ndarray,
    labels: Sequence[str] | np.ndarray,
    *,
    class_map: ClassMap | None = None,
    c: float = 10.0,
    gamma: str | float = "scale",
    min_per_class: int = MIN_CYCLES_PER_CLASS,
    metadata: dict[str, Any] | None = None,
    mirror: bool = False,
) -> TerrainModel:
    """Fit scaler + SVC on per-cycle features x (n, 240) and sub-terrain labels (n,); with ``mirror``
    on the mirror images of the border cycles too (their labels in ``metadata["mirrored"]``)."""
    class_map = class_map or ClassMap()
    x, labels = validate_training_data(x, labels, min_per_class)
    class_map.map(np.unique(labels))  # every label must map: fail before fitting
    pipe = fit_pipeline(x, labels, c, gamma, mirror)
    names, counts = np.unique(labels, return_counts=True)
    meta: dict[str, Any] = {
        "n_cycles": int(x.shape[0]),
        "cycles_per_label": {str(n): int(k) for n, k in zip(names, counts)},
        "svm_c": c,
        "svm_gamma": gamma,
        "class_weight": "balanced",
    }
    if mirror:
        meta["mirrored"] = sorted({mirror_label(str(n)) for n in names} - {str(n) for n in names})
    meta.update(metadata or {})
    return TerrainModel(pipe, class_map, FEATURE_VERSION, meta)


def cross_validate(
    x: np.ndarray,
    labels: Sequence[str] | np.ndarray,
    *,
    folds: int = 2,
    class_map: ClassMap | None = None,
    c: float = 10.0,
    gamma: str | float = "scale",
    seed: int = 0,
    min_per_class: int = MIN_CYCLES_PER_CLASS,
    mirror: bool = False,
) -> ClassificationReport:
    """k-fold (stratified, shuffled by ``seed``) cross-validation report (seed: two-fold, Table 5.1).

    Cycles are shuffled across folds as in the seed; consecutive cycles of one walk are alike, so
    this is optimistic against a new walk — ``eval`` on a separately recorded set measures that.
    """
    class_map = class_map or ClassMap()
    x, labels = validate_training_data(x, labels, max(min_per_class, folds))
    class_map.map(np.unique(labels))
    pred = np.empty(labels.shape[0], dtype=object)
    for tr, te in StratifiedKFold(n_splits=folds, shuffle=True, random_state=seed).split(x, labels):
        pred[te] = fit_pipeline(x[tr], labels[tr], c, gamma, mirror).predict(x[te])  # mirrors of the fold only
    return build_report(labels, pred.astype(str), class_map, kind=f"{folds}-fold cross-validation")


@dataclass(frozen=True)
class KernelChoice:
    """The (gamma, C) chosen on a validation set, and every candidate's validation accuracy."""

    gamma: str | float
    c: float
    accuracy: float  # generic class, on the validation set
    sub_accuracy: float
    grid: list[dict[str, Any]]  # {"gamma", "c", "accuracy", "sub_accuracy"} per candidate, in grid order


def select_kernel(
    x: np.ndarray,
    labels: Sequence[str] | np.ndarray,
    x_val: np.ndarray,
    labels_val: Sequence[str] | np.ndarray,
    *,
    gammas: Sequence[str | float] = ("scale",),
    cs: Sequence[float] = (10.0,),
    class_map: ClassMap | None = None,
    min_per_class: int = MIN_CYCLES_PER_CLASS,
    progress: Any = None,
    mirror: bool = False,
) -> KernelChoice:
    """Choose the RBF kernel's gamma and C on a separate validation walk (not by cross-validation
    within one walk, which prefers the narrowest kernel: docs/learning.md): fit on (x, labels) for
    every pair of the grid, score on (x_val, labels_val) by generic class (Eq. 4.1), ties broken
    by the sub-terrain accuracy, then toward the smoothest model (the smaller gamma, "scale" and
    "auto" being 1/240 on the standardised features, then the smaller C): a short validation walk
    often ties, and the wider kernel is the one that held on new walks (docs/learning.md).
    ``progress(k, n, gamma, c)`` before each fit."""
    class_map = class_map or ClassMap()
    x, labels = validate_training_data(x, labels, min_per_class)
    x_val = _as_2d(x_val)
    labels_val = np.asarray(labels_val, dtype=object).astype(str)
    if labels_val.shape != (x_val.shape[0],) or not labels_val.size:
        raise TrainingError(f"validation: {labels_val.shape[0]} labels for {x_val.shape[0]} feature vectors")
    if not np.isfinite(x_val).all():
        raise TrainingError("validation: feature vectors contain NaN/inf")
    unknown = sorted(set(labels_val) - set(labels))
    if unknown:
        raise TrainingError(f"validation: sub-terrain(s) {', '.join(unknown)} not in the training rounds")
    true_generic = np.asarray(class_map.map(labels_val))
    pairs = [(g, float(c)) for g in gammas for c in cs]
    grid: list[dict[str, Any]] = []
    for k, (g, c) in enumerate(pairs):
        if progress is not None:
            progress(k, len(pairs), g, c)
        pred = fit_pipeline(x, labels, c, g, mirror).predict(x_val).astype(str)
        acc = float(np.mean(np.asarray(class_map.map(pred)) == true_generic))
        sub = float(np.mean(pred == labels_val))
        grid.append({"gamma": g, "c": c, "accuracy": acc, "sub_accuracy": sub})

    def rank(k: int) -> tuple[float, float, float, float]:
        g, c = pairs[k]
        width = 1.0 / N_FEATURES if isinstance(g, str) else float(g)
        return (grid[k]["accuracy"], grid[k]["sub_accuracy"], -width, -c)

    k = max(range(len(pairs)), key=rank)
    g, c = pairs[k]
    return KernelChoice(g, c, grid[k]["accuracy"], grid[k]["sub_accuracy"], grid)


def dumps(model: TerrainModel) -> bytes:
    """The model as skops bytes (a zip of JSON and arrays: no code runs when loading it)."""
    import skops.io as sio

    return sio.dumps(
        {
            "format": MODEL_FORMAT,
            "format_version": MODEL_FORMAT_VERSION,
            "feature_version": int(model.feature_version),
            "n_features": N_FEATURES,
            "class_map": json.dumps(model.class_map.to_dict()),
            "metadata": json.dumps(model.metadata, default=str),
            "pipeline": model.pipeline,
        },
        compression=8,  # zipfile.ZIP_DEFLATED
    )


def loads(data: bytes, source: str = "<bytes>") -> TerrainModel:
    """A TerrainModel from skops bytes; TerrainModelError naming ``source`` if unusable."""
    import skops.io as sio
    from skops.io.exceptions import UntrustedTypesFoundException

    try:
        obj = sio.loads(data)
    except UntrustedTypesFoundException as e:
        raise TerrainModelError(f"{source}: refused, contains types that are not trusted: {e}") from None
    except Exception as e:  # zip, JSON, schema errors of a corrupt or foreign file
        raise TerrainModelError(f"{source}: not a readable terrain model ({type(e).__name__}: {e})") from None
    if not isinstance(obj, dict) or obj.get("format") != MODEL_FORMAT:
        raise TerrainModelError(f"{source}: not a hexroad terrain model (a skops file of something else)")
    if obj.get("format_version") != MODEL_FORMAT_VERSION:
        raise TerrainModelError(
            f"{source}: model file format {obj.get('format_version')!r}, this hexroad reads {MODEL_FORMAT_VERSION}"
        )
    fv = obj.get("feature_version")
    if fv != FEATURE_VERSION:
        raise TerrainModelError(
            f"{source}: model was trained on feature version {fv!r}, this hexroad computes version "
            f"{FEATURE_VERSION}; retrain it (hexroad terrain train)"
        )
    pipe = obj.get("pipeline")
    if not isinstance(pipe, Pipeline) or list(pipe.named_steps) != ["scaler", "svm"]:
        raise TerrainModelError(f"{source}: model has no scaler + SVM pipeline")
    try:
        class_map = ClassMap.from_dict(json.loads(obj["class_map"]))
        metadata = json.loads(obj["metadata"])
    except (KeyError, TypeError, ValueError) as e:
        raise TerrainModelError(f"{source}: bad class map or metadata: {e}") from None
    return TerrainModel(pipe, class_map, fv, metadata)


def _as_2d(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[None, :]
    if x.ndim != 2 or x.shape[1] != N_FEATURES:
        raise ValueError(f"feature array of shape {x.shape}, expected (k, {N_FEATURES})")
    return x
