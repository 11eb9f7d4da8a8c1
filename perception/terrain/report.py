"""Classification report: accuracy, recalls and confusion matrices per sub-terrain and per generic
class (Table 5.1), as a dict (JSON), as text and as a PNG picture (bytes; the caller writes them).

Confusion matrices: rows = true class, columns = predicted class, counts of gait cycles.
``accuracy`` and ``per_class_recall`` are by generic class (Eq. 4.1), what road following needs;
``sub_accuracy`` is the seed's Table 5.1 figure (sub-terrain against sub-terrain).
"""

from __future__ import annotations

import io
import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .classes import GENERIC_CLASSES, ClassMap


@dataclass(frozen=True)
class ClassificationReport:
    kind: str
    n_cycles: int
    labels: list[str]  # generic classes, GENERIC_CLASSES order
    confusion: list[list[int]]  # generic, rows true, columns predicted
    accuracy: float
    per_class_recall: dict[str, float | None]  # None: class absent from the data
    sub_labels: list[str]
    sub_confusion: list[list[int]]
    sub_accuracy: float
    sub_recall: dict[str, float | None]

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "n_cycles": self.n_cycles,
            "accuracy": self.accuracy,
            "per_class_recall": self.per_class_recall,
            "labels": self.labels,
            "confusion": self.confusion,
            "sub_accuracy": self.sub_accuracy,
            "sub_recall": self.sub_recall,
            "sub_labels": self.sub_labels,
            "sub_confusion": self.sub_confusion,
        }

    def to_text(self) -> str:
        out = [f"{self.kind}: {self.n_cycles} gait cycles"]
        out.append(f"accuracy by generic class {self.accuracy:.1%}, by sub-terrain {self.sub_accuracy:.1%}")
        out.append("")
        out.append("per sub-terrain (rows true, columns predicted):")
        out += _table(self.sub_labels, self.sub_confusion, self.sub_recall)
        out.append("")
        out.append("per generic class (rows true, columns predicted):")
        out += _table(self.labels, self.confusion, self.per_class_recall)
        return "\n".join(out) + "\n"


def build_report(
    true_sub: Sequence[str] | np.ndarray, pred_sub: Sequence[str] | np.ndarray, class_map: ClassMap, kind: str
) -> ClassificationReport:
    true_sub = np.asarray(true_sub, dtype=str)
    pred_sub = np.asarray(pred_sub, dtype=str)
    sub_labels = sorted(set(true_sub) | set(pred_sub), key=lambda s: (GENERIC_CLASSES.index(class_map.generic(s)), s))
    true_gen = np.asarray(class_map.map(true_sub), dtype=str)
    pred_gen = np.asarray(class_map.map(pred_sub), dtype=str)
    gen_labels = list(GENERIC_CLASSES)
    sc, sr = _confusion(true_sub, pred_sub, sub_labels)
    gc, gr = _confusion(true_gen, pred_gen, gen_labels)
    n = int(true_sub.size)
    return ClassificationReport(
        kind=kind,
        n_cycles=n,
        labels=gen_labels,
        confusion=gc,
        accuracy=float(np.mean(true_gen == pred_gen)) if n else float("nan"),
        per_class_recall=gr,
        sub_labels=sub_labels,
        sub_confusion=sc,
        sub_accuracy=float(np.mean(true_sub == pred_sub)) if n else float("nan"),
        sub_recall=sr,
    )


#: Bin edges of |commanded turn rate| [rad/s] for :func:`accuracy_by_turn` (0 = straight cycles;
#: the gait's full turn rate is 0.163 rad/s with the default 12° per half cycle).
TURN_BIN_EDGES: tuple[float, ...] = (0.0, 1e-6, 0.02, 0.04, 0.055, 0.07, 0.1, 0.13, float("inf"))


def accuracy_by_turn(
    turn_rad_s: Sequence[float],
    true_generic: Sequence[str],
    pred_generic: Sequence[str],
    edges: Sequence[float] = TURN_BIN_EDGES,
) -> list[dict[str, Any]]:
    """Generic-class accuracy per bin of |turn rate| of the classified cycle itself (§4.2.3: the
    SVM is trained on straight steps; this says up to which turn rate its predictions still hold,
    i.e. where ``tactile.turn_threshold_rad_s`` may lie). Bins [lo, hi), empty ones left out."""
    turn = np.abs(np.asarray(turn_rad_s, dtype=float))
    ok = np.asarray(true_generic, dtype=str) == np.asarray(pred_generic, dtype=str)
    if not (turn.shape == ok.shape):
        raise ValueError(f"accuracy_by_turn: {turn.size} turn rates for {ok.size} predictions")
    rows = []
    for lo, hi in itertools.pairwise(edges):
        sel = (turn >= lo) & (turn < hi)
        n = int(sel.sum())
        if n:
            rows.append({"lo_rad_s": float(lo), "hi_rad_s": float(hi), "n": n, "accuracy": float(ok[sel].mean())})
    return rows


def turn_table_text(rows: list[dict[str, Any]]) -> str:
    """The rows of :func:`accuracy_by_turn` as a small text table."""
    out = ["accuracy by |turn rate| of the cycle [rad/s]:"]
    for r in rows:
        hi = "inf" if r["hi_rad_s"] == float("inf") else f"{r['hi_rad_s']:.3f}"
        span = "0 (straight)" if r["hi_rad_s"] <= 1e-6 else f"{r['lo_rad_s']:.3f}-{hi}"
        out.append(f"  {span:<14}{r['n']:>6d} cycles  {r['accuracy']:.1%}")
    return "\n".join(out) + "\n"


def _confusion(
    true: np.ndarray, pred: np.ndarray, labels: list[str]
) -> tuple[list[list[int]], dict[str, float | None]]:
    index = {lab: i for i, lab in enumerate(labels)}
    m = np.zeros((len(labels), len(labels)), dtype=int)
    for t, p in zip(true, pred):
        m[index[t], index[p]] += 1
    rows = m.sum(axis=1)
    recall = {lab: (float(m[i, i] / rows[i]) if rows[i] else None) for i, lab in enumerate(labels)}
    return m.tolist(), recall


def _table(labels: list[str], m: list[list[int]], recall: dict[str, float | None]) -> list[str]:
    w = max(6, max(len(s) for s in labels) + 1)
    lines = [" " * w + "".join(f"{s:>{w}}" for s in labels) + f"{'recall':>{w}}"]
    for lab, row in zip(labels, m):
        r = recall[lab]
        lines.append(
            f"{lab:<{w}}" + "".join(f"{v:>{w}d}" for v in row) + (f"{r:>{w}.1%}" if r is not None else f"{'-':>{w}}")
        )
    return lines


def confusion_png(report: ClassificationReport, dpi: int = 100) -> bytes:
    """Both confusion matrices side by side, as PNG bytes (matplotlib, no global pyplot state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    ns = len(report.sub_labels)
    fig = Figure(figsize=(5 + 0.6 * ns + 4.5, max(4.5, 0.5 * ns + 2.5)), dpi=dpi)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2, gridspec_kw={"width_ratios": [max(ns, 4), 4]})
    for ax, labels, m, title in (
        (axes[0], report.sub_labels, report.sub_confusion, f"sub-terrain, accuracy {report.sub_accuracy:.1%}"),
        (axes[1], report.labels, report.confusion, f"generic class, accuracy {report.accuracy:.1%}"),
    ):
        a = np.asarray(m, dtype=float)
        norm = a / np.maximum(a.sum(axis=1, keepdims=True), 1)
        ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
        ax.set_xticks(range(len(labels)), labels, rotation=45, ha="right")
        ax.set_yticks(range(len(labels)), labels)
        ax.set_xlabel("predicted")
        ax.set_ylabel("true")
        ax.set_title(title)
        for i in range(a.shape[0]):
            for j in range(a.shape[1]):
                ax.text(
                    j, i, f"{int(a[i, j])}", ha="center", va="center", color="white" if norm[i, j] > 0.5 else "black"
                )
    fig.suptitle(f"terrain classification, {report.kind}, {report.n_cycles} gait cycles")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()
