"""Gait-phase features of the front legs' servo position errors (§2.2.3).

Per gait cycle (phases BL .. D', see ``perception.records``):

1. the position error e = present − goal [ticks] of the 6 front-leg servos (coxa, femur, tibia of
   LF, then of RF: ``FRONT_LEG_JOINTS``), read irregularly at the bus rate (~20-50 Hz; NaN where a
   servo was not read in a tick);
2. each servo's valid samples are interpolated by a piecewise cubic Hermite spline and resampled at
   100 Hz (``resample_hz``);
3. the resampled trace is windowed into the 8 gait phases;
4. min, max, mean, median and standard deviation per window:
   6 servos × 8 phases × 5 statistics = 240 features ("240-dimensional feature vector per one
   complete gait cycle", §2.2.3: 5 statistics × 8 windows × the 3 servos of each front leg).

Interpolator: PCHIP, the piecewise cubic Hermite spline whose node derivatives are chosen by
Fritsch-Carlson so that the curve is monotone between samples — exactly
``scipy.interpolate.PchipInterpolator`` (the tests compare the two), computed here for all 6 servos
in one vectorised pass because 6 scipy objects per cycle took ~0.4 ms of the 2 ms budget. The seed
says only "interpolated"; a plain ``CubicHermiteSpline`` needs derivatives we do not measure, and a
C² cubic spline overshoots between sparse (20 Hz) samples at the sharp error steps of touch-down and
lift-off, which would inflate exactly the min/max features. PCHIP never leaves the range of
neighbouring samples, so min/max are those of the data, and it degrades to linear for 2 samples.
Before a servo's first and after its last valid read the trace is held constant (no polynomial
extrapolation).

Phase windows: a resampled instant t belongs to the phase of the latest tick at or before t (the
gait labels every tick with its phase, also the ticks in which a servo was not read). A phase with
ticks but no 100 Hz instant (a window shorter than 10 ms, e.g. a leg that touches down at once in
phase D) is represented by the interpolated error at its first tick (std 0). A phase with no tick at
all in the cycle raises :class:`FeatureError`; so does a servo with fewer than 2 valid reads. Nothing
silently becomes NaN.

Feature order (``feature_names()``): index = (joint * 8 + phase) * 5 + stat, joint in
FRONT_LEG_JOINTS order (LF coxa, LF femur, LF tibia, RF coxa, RF femur, RF tibia), phase in PHASES
order, stat in STATS order. Standard deviation is the population one (ddof = 0).

Cycles per prediction (§4.2.2, "classified from data gathered in the last 3 gait cycles"):
:func:`combine_cycles` takes the element-wise **mean** of the 240-feature vectors of the last k
classified (straight) cycles, k = ``terrain.cycles_per_prediction``: the seed's 3
(configs/seed.toml) or the default 1, which feels a border two cycles sooner (measured in
docs/touch.md). Why the mean and not the concatenation (720 features): the seed's classifier and its
Table 5.1 work on per-cycle 240-feature vectors, so the model is trained on single cycles and the
mean is an unbiased, √3-less-noisy estimate of the same vector; the same model then also answers
with 1 or 2 cycles (start-up, after turning steps that are not classified, §4.2.3); and a
concatenation would need 3-cycle training sequences of every ordered combination of terrains (a
border being crossed mid-window), tripling the data collection. The cost is a lag: a change of
terrain shows fully only after k cycles (the seed's own lag with k = 3).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from perception.records import FRONT_LEG_JOINTS, LEGS, PHASES, GaitCycle

#: Bump when anything changes the meaning of a feature vector; models of another version are refused.
FEATURE_VERSION = 1
STATS: tuple[str, ...] = ("min", "max", "mean", "median", "std")
N_SERVOS = len(FRONT_LEG_JOINTS)
N_PHASES = len(PHASES)
N_FEATURES = N_SERVOS * N_PHASES * len(STATS)  # 240
RESAMPLE_HZ = 100.0
_PART = ("coxa", "femur", "tibia")


class FeatureError(ValueError):
    """A gait cycle whose samples cannot give a feature vector; the message says why."""


def feature_names(joints: Sequence[int] = FRONT_LEG_JOINTS) -> list[str]:
    """Names of the 240 features in order, e.g. ``"LF.coxa/BL/min"``."""
    return [f"{LEGS[j // 3]}.{_PART[j % 3]}/{ph}/{st}" for j in joints for ph in PHASES for st in STATS]


def cycle_features(cycle: GaitCycle, resample_hz: float = RESAMPLE_HZ) -> np.ndarray:
    """The 240 features (float64) of one GaitCycle (§2.2.3)."""
    t, phase, err = cycle.arrays(FRONT_LEG_JOINTS)
    return features(t, phase, err, resample_hz=resample_hz, where=f"gait cycle {cycle.index}")


def features(
    t: np.ndarray,
    phase: np.ndarray,
    err: np.ndarray,
    *,
    resample_hz: float = RESAMPLE_HZ,
    where: str = "gait cycle",
) -> np.ndarray:
    """The 240 features from raw samples.

    t (n,) [s] strictly increasing tick times; phase (n,) ints in 0..7 (index into PHASES);
    err (n, 6) position errors present − goal [ticks], NaN = servo not read in that tick.
    """
    t = np.asarray(t, dtype=float)
    phase = np.asarray(phase)
    err = np.asarray(err, dtype=float)
    n = t.shape[0]
    if t.ndim != 1 or phase.shape != (n,) or err.ndim != 2 or err.shape[0] != n:
        raise FeatureError(f"{where}: shapes t {t.shape}, phase {phase.shape}, err {err.shape} do not match")
    if err.shape[1] != N_SERVOS:
        raise FeatureError(f"{where}: {err.shape[1]} servos, expected {N_SERVOS} (FRONT_LEG_JOINTS)")
    if n < 2:
        raise FeatureError(f"{where}: {n} samples, need at least 2")
    if not np.all(np.isfinite(t)):
        raise FeatureError(f"{where}: sample times contain NaN or inf")
    if np.any(np.diff(t) <= 0):
        raise FeatureError(f"{where}: sample times are not strictly increasing")
    if np.any(np.isinf(err)):
        raise FeatureError(f"{where}: position errors contain inf")
    phase = phase.astype(np.int64, copy=False)
    if phase.min() < 0 or phase.max() >= N_PHASES:
        raise FeatureError(f"{where}: phase index outside 0..{N_PHASES - 1}")
    present = np.zeros(N_PHASES, dtype=bool)
    present[phase] = True
    if not present.all():
        missing = [PHASES[p] for p in range(N_PHASES) if not present[p]]
        raise FeatureError(f"{where}: no samples in gait phase(s) {', '.join(missing)}")

    step = 1.0 / resample_hz
    grid = t[0] + step * np.arange(int(np.floor((t[-1] - t[0]) / step + 1e-9)) + 1)
    # Phase of each resampled instant: that of the latest tick at or before it (1 ns tolerance,
    # so that an instant and a tick equal up to rounding, 0.01 * 60 vs 0.05 * 12, agree).
    grid_phase = phase[np.searchsorted(t, grid + 1e-9, side="right") - 1]
    values = _resample(t, err, grid, where)  # (m, 6)

    counts = np.bincount(grid_phase, minlength=N_PHASES)
    if (counts == 0).any():  # phase shorter than one resampling step: its first tick, interpolated
        short = np.nonzero(counts == 0)[0]
        t_first = t[[int(np.argmax(phase == p)) for p in short]]
        values = np.vstack([values, _resample(t, err, t_first, where)])
        grid_phase = np.concatenate([grid_phase, short])
    order = np.argsort(grid_phase, kind="stable")
    gp, v = grid_phase[order], values[order]
    counts = np.bincount(gp, minlength=N_PHASES)
    starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
    out = np.empty((N_PHASES, len(STATS), N_SERVOS))
    mean = np.add.reduceat(v, starts, axis=0) / counts[:, None]
    dev = v - mean[gp]
    out[:, 2] = mean
    out[:, 4] = np.sqrt(np.add.reduceat(dev * dev, starts, axis=0) / counts[:, None])
    for p in range(N_PHASES):
        w = np.sort(v[starts[p] : starts[p] + counts[p]], axis=0)
        n = counts[p]
        out[p, 0] = w[0]
        out[p, 1] = w[-1]
        out[p, 3] = 0.5 * (w[(n - 1) // 2] + w[n // 2])
    out = out.transpose(2, 0, 1)  # (servo, phase, stat)
    return out.reshape(N_FEATURES)


def _resample(t: np.ndarray, err: np.ndarray, at: np.ndarray, where: str) -> np.ndarray:
    """PCHIP of each servo's valid samples evaluated at ``at`` (m,) -> (m, 6).

    Identical to ``PchipInterpolator(t_k, e_k)(clip(at, t_k[0], t_k[-1]))`` per servo k (tested
    against scipy), computed for the 6 servos at once: 6 scipy objects per cycle cost ~0.4 ms of
    the 2 ms budget. Held constant before the first and after the last valid read.
    """
    valid = ~np.isnan(err)
    counts = valid.sum(axis=0)
    if counts.min() < 2:
        k = int(np.argmin(counts))
        raise FeatureError(f"{where}: servo {k} ({_servo_name(k)}) has {int(counts[k])} valid reads, need at least 2")
    ns = err.shape[1]
    vt = valid.T  # servo-major flattening
    x = np.broadcast_to(t, (ns, t.shape[0]))[vt]
    y = err.T[vt]
    first = np.concatenate(([0], np.cumsum(counts)[:-1]))
    last = first + counts - 1
    h = np.diff(x)
    with np.errstate(divide="ignore", invalid="ignore"):
        delta = np.diff(y) / h  # entries at last[k] (k < ns-1) straddle two servos: never used
    m = np.zeros_like(y)
    # Interior nodes: weighted harmonic mean of the neighbouring slopes, 0 at a local extremum.
    inner = np.ones(y.shape[0], dtype=bool)
    inner[first] = False
    inner[last] = False
    i = np.nonzero(inner)[0]
    if i.size:
        dl, dr, hl, hr = delta[i - 1], delta[i], h[i - 1], h[i]
        w1, w2 = 2 * hr + hl, hr + 2 * hl
        ok = dl * dr > 0
        with np.errstate(divide="ignore", invalid="ignore"):
            m[i] = np.where(ok, (w1 + w2) / (w1 / dl + w2 / dr), 0.0)
    # End nodes: scipy's non-centred three-point formula, shape-preserving; linear for 2 reads.
    two = counts == 2
    if two.any():
        m[first[two]] = delta[first[two]]
        m[last[two]] = delta[first[two]]
    more = ~two
    if more.any():
        fst, lst = first[more], last[more]
        m[fst] = _edge(h[fst], h[fst + 1], delta[fst], delta[fst + 1])
        m[lst] = _edge(h[lst - 1], h[lst - 2], delta[lst - 1], delta[lst - 2])
    # Evaluate: one searchsorted over servo-offset times.
    span = float(t[-1] - t[0]) + 1.0
    off = np.repeat(np.arange(ns) * span, counts)
    xo = x + off
    a = np.clip(at[None, :], x[first][:, None], x[last][:, None]) + (np.arange(ns) * span)[:, None]
    idx = np.searchsorted(xo, a.ravel(), side="right") - 1
    idx = np.clip(idx.reshape(ns, -1), first[:, None], (last - 1)[:, None])
    hh = h[idx]
    s = (a - xo[idx]) / hh
    s2, s3 = s * s, s * s * s
    out = (
        (2 * s3 - 3 * s2 + 1) * y[idx]
        + (s3 - 2 * s2 + s) * hh * m[idx]
        + (-2 * s3 + 3 * s2) * y[idx + 1]
        + (s3 - s2) * hh * m[idx + 1]
    )
    return out.T


def _edge(h0: np.ndarray, h1: np.ndarray, m0: np.ndarray, m1: np.ndarray) -> np.ndarray:
    d = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    d = np.where(np.sign(d) != np.sign(m0), 0.0, d)
    big = (np.sign(m0) != np.sign(m1)) & (np.abs(d) > 3 * np.abs(m0))
    return np.where(big, 3 * m0, d)


def _servo_name(k: int) -> str:
    j = FRONT_LEG_JOINTS[k]
    return f"{LEGS[j // 3]}.{_PART[j % 3]}"


def combine_cycles(per_cycle: np.ndarray | Sequence[np.ndarray]) -> np.ndarray:
    """One feature vector from the last k cycles' vectors: their element-wise mean.

    See the module docstring for why the mean (not the concatenation) of §4.2.2's cycles.
    """
    x = np.asarray(per_cycle, dtype=float)
    if x.ndim == 1:
        x = x[None, :]
    if x.ndim != 2 or x.shape[1] != N_FEATURES or x.shape[0] == 0:
        raise FeatureError(f"combine_cycles: expected (k, {N_FEATURES}) feature vectors, got {x.shape}")
    return x.mean(axis=0)


class CycleWindow:
    """The feature vectors of the last ``size`` classified cycles (§4.2.2: 3; the default 1).

    Push only cycles that are classified (straight steps, §4.2.3); ``ready`` once ``min_cycles``
    are in (until then the terrain is taken as On, §5.4). ``clear()`` after a jump in the data
    (e.g. the robot was carried).
    """

    def __init__(self, size: int = 1, min_cycles: int | None = None) -> None:
        if size < 1:
            raise ValueError("CycleWindow size must be >= 1")
        self.size = size
        self.min_cycles = size if min_cycles is None else min_cycles
        self._rows: list[np.ndarray] = []

    def push(self, feature_vector: np.ndarray) -> None:
        self._rows.append(np.asarray(feature_vector, dtype=float))
        del self._rows[: -self.size]

    def clear(self) -> None:
        self._rows.clear()

    def __len__(self) -> int:
        return len(self._rows)

    @property
    def ready(self) -> bool:
        return len(self._rows) >= self.min_cycles

    def combined(self) -> np.ndarray:
        """combine_cycles over the window; FeatureError when empty."""
        return combine_cycles(self._rows)
