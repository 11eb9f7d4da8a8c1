"""Terrain dataset and model files: the I/O half of ``perception.terrain.dataset`` / ``.classifier``.

A dataset is a directory of JSON Lines files (``*.jsonl``, format in perception/terrain/dataset.py),
one file per recording session, one line per gait cycle.

Crash safety. :class:`DatasetWriter` creates a **new** file per session (``O_CREAT | O_EXCL``; it
never appends to an existing file) and writes each cycle as one ``os.write`` of the complete line
including its newline, then ``fsync``s the file (and, once, the directory). So when the process is
killed (kill -9, power loss) while recording, every cycle whose ``write`` returned is on disk, and at
most the cycle in progress is lost, as a partial last line of its own file. :func:`read_dataset`
reports such a truncated last line in ``Dataset.skipped`` and goes on; it never modifies a file. A
malformed line anywhere else is real damage and raises :class:`DatasetError` naming file and line.
"""

from __future__ import annotations

import os
import re
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from perception.records import FRONT_LEG_JOINTS, GaitCycle
from perception.terrain.classifier import TerrainModel, TerrainModelError, dumps, loads
from perception.terrain.dataset import CycleRecord, DatasetError, decode_line, encode_cycle
from perception.terrain.features import RESAMPLE_HZ, FeatureError
from server.resources import MODELS_DIR

SUFFIX = ".jsonl"

#: The shipped terrain model, trained on sim data of the shipped worlds (docs/touch.md).
DEFAULT_MODEL_FILE = MODELS_DIR / "terrain_default.skops"


def default_model_path() -> Path:
    """The terrain model used when none is given: the shipped ``server/models/terrain_default.skops``
    (trained on sim data of the shipped worlds; recipe in docs/touch.md)."""
    return DEFAULT_MODEL_FILE


class DatasetWriter:
    """Append-only, crash-safe writer of one recording session.

    ``DatasetWriter(directory, world="park-straight")`` creates ``directory/<session>.jsonl``
    (session default: ``<world>-<UTC time>-<pid>``); ``write(cycle, label)`` appends one fsync'ed
    line; ``close()`` (or ``with``) ends the session. ``path`` and ``count`` say where and how many.
    """

    def __init__(
        self,
        directory: str | Path,
        *,
        world: str,
        session: str | None = None,
        joints: Sequence[int] = FRONT_LEG_JOINTS,
    ) -> None:
        self.directory = Path(directory)
        self.world = world
        self.joints = tuple(int(j) for j in joints)
        self.directory.mkdir(parents=True, exist_ok=True)
        if session is None:
            session = f"{world}-{time.strftime('%Y%m%dT%H%M%SZ', time.gmtime())}-{os.getpid()}"
        if not re.fullmatch(r"[A-Za-z0-9_.+-]+", session):
            raise ValueError(f"session name {session!r}: use letters, digits, _ . + - only")
        self.path = self.directory / f"{session}{SUFFIX}"
        try:
            self._fd: int | None = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_APPEND, 0o644)
        except FileExistsError:
            raise FileExistsError(f"{self.path}: dataset file exists; a session never appends to an old file") from None
        _fsync_dir(self.directory)
        self.count = 0

    def write(self, cycle: GaitCycle, label: str, *, world: str | None = None, meta: dict | None = None) -> None:
        """Append one gait cycle with its sub-terrain label; durable when this returns."""
        if self._fd is None:
            raise ValueError(f"{self.path}: writer is closed")
        data = (encode_cycle(cycle, label, world or self.world, joints=self.joints, meta=meta) + "\n").encode()
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
        os.fsync(self._fd)
        self.count += 1

    @property
    def closed(self) -> bool:
        return self._fd is None

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class Skipped:
    path: Path
    line: int
    reason: str

    def __str__(self) -> str:
        return f"{self.path}:{self.line}: skipped: {self.reason}"


@dataclass
class Dataset:
    records: list[CycleRecord] = field(default_factory=list)
    where: list[str] = field(default_factory=list)  # "file:line" per record
    skipped: list[Skipped] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)

    def labels(self) -> list[str]:
        return [r.label for r in self.records]

    def files_of(self, label: str) -> list[str]:
        return sorted({w.rsplit(":", 1)[0] for w, r in zip(self.where, self.records) if r.label == label})


def dataset_files(paths: str | Path | Iterable[str | Path]) -> list[Path]:
    """The ``*.jsonl`` files of a directory (sorted), or the given files."""
    if isinstance(paths, (str, Path)):
        paths = [paths]
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(p.glob(f"*{SUFFIX}"))
            if not found:
                raise DatasetError(f"{p}: no {SUFFIX} dataset files in this directory")
            out += found
        elif p.is_file():
            out.append(p)
        else:
            raise DatasetError(f"{p}: no such dataset file or directory")
    return out


def read_dataset(paths: str | Path | Iterable[str | Path]) -> Dataset:
    """Every complete record of the dataset; a truncated last line of a file is skipped (reported)."""
    ds = Dataset()
    for path in dataset_files(paths):
        ds.files.append(path)
        data = path.read_bytes()
        lines = data.split(b"\n")
        complete = lines[:-1]  # the part after the last newline is an unterminated line (or b"")
        tail = lines[-1]
        for no, raw in enumerate(complete, start=1):
            if not raw.strip():
                continue
            where = f"{path}:{no}"
            try:
                text = raw.decode("utf-8")
            except UnicodeDecodeError:
                raise DatasetError(f"{where}: not UTF-8 text") from None
            ds.records.append(decode_line(text, where))
            ds.where.append(where)
        if tail.strip():
            no = len(complete) + 1
            where = f"{path}:{no}"
            try:
                rec = decode_line(tail.decode("utf-8"), where)
            except (DatasetError, UnicodeDecodeError) as e:
                ds.skipped.append(Skipped(path, no, f"truncated last record (no final newline; {e})"))
            else:  # complete JSON, only the newline is missing: the record is whole
                ds.records.append(rec)
                ds.where.append(where)
    return ds


def load_features(
    paths: str | Path | Iterable[str | Path], resample_hz: float = RESAMPLE_HZ
) -> tuple[np.ndarray, list[str], Dataset]:
    """(features (n, 240), sub-terrain labels, the Dataset); errors name file and line."""
    ds = read_dataset(paths)
    if not ds.records:
        raise DatasetError(f"{', '.join(map(str, ds.files))}: no complete gait-cycle records")
    rows = []
    for rec, where in zip(ds.records, ds.where):
        try:
            rows.append(rec.features(resample_hz, where=where))
        except FeatureError as e:
            raise DatasetError(str(e)) from None
    return np.vstack(rows), ds.labels(), ds


def quantize_support_vectors(model: TerrainModel, bits: int) -> TerrainModel:
    """Round the SVM's support vectors to multiples of 2**-bits, in place; returns the model.

    The support vectors live in the scaler's standardised units (σ = 1), so 8 bits is a grid of
    0.004 σ, far below the cycle-to-cycle spread of any feature. The values stay float64 (libsvm
    needs them so), but their low mantissa bits become zero and the skops zip deflates them to
    under a quarter: the shipped model (976 support vectors × 240 features, ~1.9 MB as float64) is
    430 KB at the recipe's 6 bits (docs/touch.md). Recorded in the metadata.
    """
    if not 1 <= bits <= 30:
        raise ValueError(f"quantize bits must be in 1..30, got {bits}")
    svm = model.pipeline.named_steps["svm"]
    q = 2.0**-bits
    svm.support_vectors_ = np.round(np.asarray(svm.support_vectors_, dtype=float) / q) * q
    model.metadata["support_vectors_quantized_bits"] = int(bits)
    return model


def save_model(model: TerrainModel, path: str | Path) -> Path:
    """Write the model (skops) atomically: a temporary file in the same directory, then rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as f:
        f.write(dumps(model))
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)
    return path


def load_model(path: str | Path) -> TerrainModel:
    """The model in ``path``; TerrainModelError naming the file if it is foreign, corrupt or of
    another feature version."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise TerrainModelError(f"{path}: cannot read model file: {e.strerror}") from None
    return loads(data, source=str(path))


def model_info(model: TerrainModel | None, path: str | Path | None = None, *, learned: bool = False) -> dict | None:
    """What a terrain model is, for viewers: ``source`` (shipped: the file hexroad ships, ``path``
    None; file: one loaded by path or upload; learned: the wizard's), its ``path`` and the
    sub-terrain labels it tells apart, and its ``card`` (server/terrain/card.py)."""
    from server.terrain.card import card_of

    if model is None:
        return None
    shipped = path is None or Path(path).resolve() == DEFAULT_MODEL_FILE.resolve()
    source = "learned" if learned else "shipped" if shipped else "file"
    return {
        "source": source,
        "path": str(path or DEFAULT_MODEL_FILE),
        "terrains": model.sub_labels,
        "card": card_of(model),
    }


def load_terrain_model(path: str | Path | None) -> TerrainModel | None:
    """The terrain model at ``path`` (None: the shipped one, if present); TerrainModelError
    (a ValueError naming the file) for a foreign, corrupt or other-version file."""
    if path is None:
        if not DEFAULT_MODEL_FILE.exists():
            return None
        path = DEFAULT_MODEL_FILE
    return load_model(path)


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
