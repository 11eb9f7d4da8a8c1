"""Gait-cycle dataset records: pure (de)serialisation; the files are written and read in
``server.terrain.dataset``.

Format ``hexroad-terrain-cycle`` version 1 — JSON Lines (UTF-8, one JSON object per line, ``\\n``
terminated), one line per gait cycle, readable with any JSON parser::

    {"format": "hexroad-terrain-cycle", "version": 1,
     "label": "asphalt-grass",        # sub-terrain: "<terrain>" or "<left legs>-<right legs>"
     "world": "park-straight",        # world (or "lab", "real") the cycle was walked in
     "index": 12,                     # gait cycle number within its recording
     "t_start": 31.2, "t_end": 33.7,  # [s] robot clock
     "speed_m_s": 0.045,              # commanded forward speed
     "turn_rad_s": 0.0,               # commanded turn rate, + = counter-clockwise
     "joints": [0, 1, 2, 9, 10, 11],  # joint indices (3*leg + coxa/femur/tibia, legs LF LM LR RF RM RR)
     "phase_names": ["BL", "UP", "F", "D", "BL'", "UP'", "F'", "D'"],
     "t": [31.2, 31.22, ...],         # [s] per servo sample (gait tick), strictly increasing
     "phase": [0, 0, ...],            # index into phase_names per sample
     "goal": [[512.0, ...], ...],     # [ticks] per sample, one value per joint
     "present": [[514.0, null, ...], ...],   # [ticks]; null = that servo was not read in that tick
     "meta": {...}}                   # free: ground truth, seed, ...

Position error = present − goal. A record is complete only with its final newline; a line cut short
by a crash is detected by the reader and skipped, never removed.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from perception.records import FRONT_LEG_JOINTS, PHASES, GaitCycle

from .features import RESAMPLE_HZ, FeatureError, features

RECORD_FORMAT = "hexroad-terrain-cycle"
RECORD_VERSION = 1


class DatasetError(ValueError):
    """A record or dataset that cannot be used; the message names the file and line."""


@dataclass(frozen=True)
class CycleRecord:
    label: str
    world: str
    index: int
    t_start: float
    t_end: float
    speed_m_s: float
    turn_rad_s: float
    joints: tuple[int, ...]
    t: np.ndarray  # (n,)
    phase: np.ndarray  # (n,) int8
    goal: np.ndarray  # (n, J)
    present: np.ndarray  # (n, J), NaN = not read
    meta: dict = field(default_factory=dict)

    def errors(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t, phase, present − goal) over the front-leg feature joints."""
        try:
            cols = [self.joints.index(j) for j in FRONT_LEG_JOINTS]
        except ValueError:
            raise FeatureError(f"record lacks front-leg joints {FRONT_LEG_JOINTS} (has {self.joints})") from None
        return self.t, self.phase, self.present[:, cols] - self.goal[:, cols]

    def features(self, resample_hz: float = RESAMPLE_HZ, where: str = "record") -> np.ndarray:
        t, ph, err = self.errors()
        return features(t, ph, err, resample_hz=resample_hz, where=where)


def check_label(label: Any) -> str:
    """The label if it is a usable sub-terrain label, else DatasetError."""
    if not isinstance(label, str) or not label.strip():
        raise DatasetError(f"missing label (got {label!r})")
    parts = label.split("-")
    if len(parts) > 2 or not all(p.strip() for p in parts):
        raise DatasetError(f"label {label!r} is neither 'terrain' nor 'left-right'")
    return label


def encode_cycle(
    cycle: GaitCycle,
    label: str,
    world: str,
    *,
    joints: Sequence[int] = FRONT_LEG_JOINTS,
    meta: dict | None = None,
) -> str:
    """One JSON line (without the newline) for ``cycle``. Raises DatasetError on bad input."""
    check_label(label)
    joints = [int(j) for j in joints]
    if not cycle.samples:
        raise DatasetError(f"gait cycle {cycle.index}: no samples")
    t = [float(s.t) for s in cycle.samples]
    goal = [[float(s.goal[j]) for j in joints] for s in cycle.samples]
    if not all(math.isfinite(v) for v in t) or not all(math.isfinite(v) for row in goal for v in row):
        raise DatasetError(f"gait cycle {cycle.index}: NaN/inf in sample times or goals")
    present = [[_num_or_null(s.present[j]) for j in joints] for s in cycle.samples]
    m = dict(cycle.meta)
    m.update(meta or {})
    rec = {
        "format": RECORD_FORMAT,
        "version": RECORD_VERSION,
        "label": label,
        "world": str(world),
        "index": int(cycle.index),
        "t_start": float(cycle.t_start),
        "t_end": float(cycle.t_end),
        "speed_m_s": float(cycle.speed_m_s),
        "turn_rad_s": float(cycle.turn_rad_s),
        "joints": joints,
        "phase_names": list(PHASES),
        "t": t,
        "phase": [int(s.phase) for s in cycle.samples],
        "goal": goal,
        "present": present,
        "meta": m,
    }
    return json.dumps(rec, separators=(",", ":"), allow_nan=False, default=_jsonable)


def decode_line(line: str, where: str = "record") -> CycleRecord:
    """A CycleRecord from one JSON line; DatasetError prefixed with ``where`` (file:line)."""
    try:
        d = json.loads(line)
    except json.JSONDecodeError as e:
        raise DatasetError(f"{where}: not valid JSON ({e.msg} at column {e.colno})") from None
    if not isinstance(d, dict) or d.get("format") != RECORD_FORMAT:
        raise DatasetError(f"{where}: not a {RECORD_FORMAT} record")
    if d.get("version") != RECORD_VERSION:
        raise DatasetError(f"{where}: record version {d.get('version')!r}, this hexroad reads {RECORD_VERSION}")
    try:
        label = check_label(d.get("label"))
    except DatasetError as e:
        raise DatasetError(f"{where}: {e}") from None
    try:
        joints = tuple(int(j) for j in d["joints"])
        t = np.asarray(d["t"], dtype=float)
        if t.ndim != 1:
            raise DatasetError(f"{where}: t: expected a list of sample times, got shape {t.shape}")
        phase = np.asarray(d["phase"], dtype=np.int64)
        goal = np.asarray(d["goal"], dtype=float)
        present = np.asarray([[np.nan if v is None else v for v in row] for row in d["present"]], dtype=float)
        rec = CycleRecord(
            label=label,
            world=str(d.get("world", "")),
            index=int(d.get("index", -1)),
            t_start=float(d.get("t_start", t[0] if t.size else 0.0)),
            t_end=float(d.get("t_end", t[-1] if t.size else 0.0)),
            speed_m_s=float(d.get("speed_m_s", 0.0)),
            turn_rad_s=float(d.get("turn_rad_s", 0.0)),
            joints=joints,
            t=t,
            phase=phase.astype(np.int8),
            goal=goal,
            present=present,
            meta=dict(d.get("meta") or {}),
        )
    except KeyError as e:
        raise DatasetError(f"{where}: missing field {e.args[0]!r}") from None
    except DatasetError:
        raise
    except (TypeError, ValueError, OverflowError) as e:  # OverflowError: int(inf), a phase beyond int64
        raise DatasetError(f"{where}: malformed field ({e})") from None
    n, nj = t.shape[0], len(joints)
    if t.ndim != 1 or phase.shape != (n,) or goal.shape != (n, nj) or present.shape != (n, nj):
        raise DatasetError(
            f"{where}: inconsistent shapes t {t.shape}, phase {phase.shape}, goal {goal.shape}, "
            f"present {present.shape} for {nj} joints"
        )
    if n == 0:
        raise DatasetError(f"{where}: no samples")
    if not np.isfinite(t).all() or not np.isfinite(goal).all():
        raise DatasetError(f"{where}: NaN/inf in sample times or goals")
    if np.isinf(present).any():
        raise DatasetError(f"{where}: inf in present positions")
    if phase.min() < 0 or phase.max() >= len(PHASES):
        raise DatasetError(f"{where}: phase index outside 0..{len(PHASES) - 1}")
    if not math.isfinite(rec.turn_rad_s):
        raise DatasetError(f"{where}: turn_rad_s is not finite")
    return rec


def _num_or_null(v: float) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def _jsonable(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)
