"""Sessions that add up: the earlier data a new wizard session trains on besides its own rounds.

``extend``: an earlier session's directory — its kept rounds (``*.jsonl``; not the
``….jsonl.discarded`` of a repeat) count as training rounds and its validation walk
(``validation/*.jsonl``) as validation, so a session may add terrains or rounds to one before it
(the new rounds are written into it unless another ``out`` is given). ``merge``: further datasets
(directories or files, e.g. a ``terrain collect``) counted as training data. Read once at the
start, so a bad source is refused before the robot walks (LearningError naming the field).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from control.learning import LearningError
from perception.terrain.dataset import DatasetError
from server.terrain.dataset import SUFFIX, read_dataset

VALIDATION_DIR = "validation"


@dataclass
class EarlierData:
    """Training and validation files from before this session, with their cycles per sub-terrain."""

    train_files: list[str] = field(default_factory=list)
    val_files: list[str] = field(default_factory=list)
    train_cycles: dict[str, int] = field(default_factory=dict)
    val_cycles: dict[str, int] = field(default_factory=dict)

    def view(self) -> dict:
        return {
            "train_files": len(self.train_files),
            "validation_files": len(self.val_files),
            "cycles": dict(self.train_cycles),
            "validation_cycles": dict(self.val_cycles),
        }


def _count(files: list[Path], what: str) -> dict[str, int]:
    if not files:
        return {}
    try:
        ds = read_dataset(files)
    except (DatasetError, OSError) as e:
        raise LearningError(f"{what}: {e}") from None
    return dict(sorted(Counter(ds.labels()).items()))


def earlier_data(extend: str | Path | None = None, merge: list[str | Path] | None = None) -> EarlierData:
    """The files of ``extend`` (an earlier session) and ``merge`` (datasets), counted."""
    out = EarlierData()
    train: list[Path] = []
    if extend is not None:
        d = Path(extend)
        if not d.is_dir():
            raise LearningError(f"extend: {d} is not a session directory")
        train += sorted(d.glob(f"*{SUFFIX}"))
        val = sorted((d / VALIDATION_DIR).glob(f"*{SUFFIX}"))
        if not train and not val:
            raise LearningError(f"extend: {d} has no kept rounds (*{SUFFIX})")
        out.val_files = [str(f) for f in val]
        out.val_cycles = _count(val, "extend")
    for m in merge or []:
        p = Path(m)
        found = sorted(p.glob(f"*{SUFFIX}")) if p.is_dir() else [p] if p.is_file() else []
        if not found:
            raise LearningError(f"merge: {p}: no {SUFFIX} dataset files there")
        train += found
    train = list(dict.fromkeys(train))
    out.train_files = [str(f) for f in train]
    out.train_cycles = _count(train, "extend/merge")
    return out
