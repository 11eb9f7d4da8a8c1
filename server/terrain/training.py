"""Train a terrain model from a gait-cycle dataset on disk, with its k-fold report (§5.2, Table 5.1).

One recipe for ``hexroad terrain train`` and the learning wizard: features of every complete
record, a stratified k-fold cross-validation (the seed: two-fold), then the model on all cycles,
saved with skops and the report beside it (``MODEL.cv.txt``, ``MODEL.cv.png``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from perception.terrain.classes import ClassMap
from perception.terrain.classifier import (
    KernelChoice,
    TerrainModel,
    TrainingError,
    cross_validate,
    select_kernel,
    train,
)
from perception.terrain.report import ClassificationReport, build_report, confusion_png
from server.config.settings import Settings
from server.terrain.card import build_card
from server.terrain.dataset import load_features, quantize_support_vectors, save_model


@dataclass
class TrainResult:
    model: TerrainModel
    report: ClassificationReport | None
    n_cycles: int
    skipped: list[str] = field(default_factory=list)
    files: dict[str, str] = field(default_factory=dict)  # what was written: model, report_text, png
    x: Any = None  # the training features (n, 240)
    validation: ClassificationReport | None = None  # the model's report on the validation walk
    choice: KernelChoice | None = None  # the (gamma, C) chosen on it


def train_dataset(
    dataset: str | Path | Iterable[str | Path],
    settings: Settings,
    *,
    class_map: ClassMap | None = None,
    cv: int = 2,
    seed: int = 0,
    metadata: dict[str, Any] | None = None,
    on_skipped: Callable[[str], None] | None = None,
    kernel: tuple[str | float, float] | None = None,
    drive: str | None = None,
) -> TrainResult:
    """Fit the model (and a ``cv``-fold report unless ``cv`` = 0); ValueError names the dataset and problem.

    ``on_skipped`` hears of each record the reader skipped (a truncated last line) before fitting,
    so the warning is not lost when fitting then fails. ``kernel`` (gamma, C): instead of the
    settings' ``terrain.svm_gamma``/``svm_c``. The model carries its card (server/terrain/card.py)."""
    ts = settings.terrain
    class_map = class_map or ClassMap()
    if cv and cv < 2:
        raise ValueError("cv: must be 0 (none) or >= 2 folds")
    x, labels, ds = load_features(dataset, ts.resample_hz)
    skipped = [str(s) for s in ds.skipped]
    for s in skipped:
        if on_skipped is not None:
            on_skipped(s)
    report = None
    gamma, c = kernel if kernel is not None else (ts.svm_gamma, ts.svm_c)
    try:
        if cv:
            report = cross_validate(
                x, labels, folds=cv, class_map=class_map, c=c, gamma=gamma, seed=seed, mirror=ts.mirror_borders
            )
        meta = {
            "dataset": str(dataset),
            "files": [str(f) for f in ds.files],
            "worlds": sorted({r.world for r in ds.records}),
            "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "resample_hz": ts.resample_hz,
            "cv_folds": cv,
            "cv_accuracy": report.accuracy if report else None,
            "cv_sub_accuracy": report.sub_accuracy if report else None,
            "skipped_records": len(skipped),
            **(metadata or {}),
        }
        model = train(x, labels, class_map=class_map, c=c, gamma=gamma, metadata=meta, mirror=ts.mirror_borders)
    except TrainingError as e:
        hint = ""
        if "too few cycles" in str(e):
            few = [lab for lab in sorted(set(labels)) if labels.count(lab) < 5]
            hint = "; " + "; ".join(f"{lab!r} in {', '.join(ds.files_of(lab))}" for lab in few)
        raise ValueError(f"{dataset}: {e}{hint}") from None
    model.metadata["card"] = build_card(model.metadata, settings, drive=drive)
    return TrainResult(model, report, int(x.shape[0]), skipped, x=x)


def train_validated(
    dataset: Iterable[str | Path],
    validation: Iterable[str | Path],
    settings: Settings,
    *,
    class_map: ClassMap | None = None,
    cv: int = 2,
    metadata: dict[str, Any] | None = None,
    drive: str | None = None,
    progress: Callable[[str], None] | None = None,
) -> TrainResult:
    """The wizard's training with a validation walk: (gamma, C) chosen on ``validation`` among
    ``learning.gamma_grid`` x ``learning.c_grid`` (fitted on ``dataset``), the report on the walk
    of the model fitted on ``dataset`` with them, and the model returned: that one, or with
    ``learning.refit_with_validation`` (default) and a walk at or above
    ``learning.min_validation_accuracy`` the one fitted on ``dataset`` and ``validation`` together
    (the usual last step of model selection: the walk's cycles after turning steps are the
    runtime's kind of cycle; measured in docs/learning.md). The card says which.
    ``progress(text)`` hears what is being fitted. ValueError names the problem."""
    ls = settings.learning
    class_map = class_map or ClassMap()
    dataset, validation = list(dataset), list(validation)
    x, labels, _ = load_features(dataset, settings.terrain.resample_hz)
    xv, labels_v, _ = load_features(validation, settings.terrain.resample_hz)

    def said(k: int, n: int, g: str | float, c: float) -> None:
        if progress is not None:
            progress(f"choosing the kernel on the validation walk: {k + 1} of {n} (gamma {g}, C {c:g})")

    try:
        choice = select_kernel(
            x,
            labels,
            xv,
            labels_v,
            gammas=ls.gamma_grid,
            cs=ls.c_grid,
            class_map=class_map,
            progress=said,
            mirror=settings.terrain.mirror_borders,
        )
    except TrainingError as e:
        raise ValueError(f"validation: {e}") from None
    kernel = (choice.gamma, choice.c)
    if progress is not None:
        progress(f"fitting the model (gamma {choice.gamma}, C {choice.c:g}) and its {cv}-fold report")
    res = train_dataset(dataset, settings, class_map=class_map, cv=cv, metadata=metadata, kernel=kernel, drive=drive)
    pred = res.model.predict_sub(xv).astype(str)
    report = build_report(labels_v, pred, class_map, kind="validation walk")
    refit = ls.refit_with_validation and report.accuracy >= ls.min_validation_accuracy
    if refit:  # a walk the model disagrees with may be mislabelled (a user on the wrong terrain): not data
        if progress is not None:
            progress(f"fitting the model on the training rounds and the validation walk, and its {cv}-fold report")
        res = train_dataset(
            dataset + validation, settings, class_map=class_map, cv=cv, metadata=metadata, kernel=kernel, drive=drive
        )
    res.validation = report
    res.choice = choice
    names = sorted(set(labels_v))
    v = {
        "accuracy": res.validation.accuracy,
        "sub_accuracy": res.validation.sub_accuracy,
        "cycles_per_label": {n: labels_v.count(n) for n in names},
        "files": [str(f) for f in validation],
        "grid": choice.grid,
        "fitted_on": "training rounds and validation walk" if refit else "training rounds",
    }
    res.model.metadata["validation"] = v
    res.model.metadata["card"] = build_card(res.model.metadata, settings, validation=v, drive=drive)
    return res


def quantize_result(result: TrainResult, bits: int) -> TrainResult:
    """Quantise the model's support vectors (server.terrain.dataset.quantize_support_vectors) and
    record in its metadata the fraction of training predictions that stayed the same."""
    import numpy as np

    before = result.model.predict_sub(result.x)
    quantize_support_vectors(result.model, bits)
    agreement = float(np.mean(result.model.predict_sub(result.x) == before))
    result.model.metadata["quantized_training_agreement"] = agreement
    return result


def save_result(result: TrainResult, out: str | Path, png: str | Path | None = None) -> TrainResult:
    """Write the model to ``out`` and the report beside it; fills ``result.files``."""
    out = Path(out)
    save_model(result.model, out)
    result.files["model"] = str(out)
    if result.report is not None:
        txt = out.with_name(out.name + ".cv.txt")
        png = Path(png) if png else out.with_name(out.name + ".cv.png")
        txt.write_text(result.report.to_text())
        png.write_bytes(confusion_png(result.report))
        result.files.update({"report_text": str(txt), "png": str(png)})
    if result.validation is not None:
        vtxt = out.with_name(out.name + ".validation.txt")
        vpng = out.with_name(out.name + ".validation.png")
        text = result.validation.to_text()
        if result.choice is not None:
            text += "\nkernel grid (validation accuracy by generic class, by sub-terrain):\n" + "".join(
                f"  gamma {r['gamma']!s:>8}  C {r['c']:>6g}  {r['accuracy']:6.1%}  {r['sub_accuracy']:6.1%}\n"
                for r in result.choice.grid
            )
            text += f"chosen: gamma {result.choice.gamma}, C {result.choice.c:g}\n"
        vtxt.write_text(text)
        vpng.write_bytes(confusion_png(result.validation))
        result.files.update({"validation_text": str(vtxt), "validation_png": str(vpng)})
    return result
