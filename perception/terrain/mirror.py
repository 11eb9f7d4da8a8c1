"""The mirror image of a gait cycle: what the feet would feel with left and right swapped.

A hexapod is left-right symmetric, and so is its tripod gait, so a border walked with the verge
under the right legs (asphalt-dirt) tells what the same border feels like under the left legs
(dirt-asphalt), which a session on one road may never record. Training on the mirrored border
cycles as well (``classifier.train(..., mirror=True)``) lets a model trained on a road with grass
left and dirt right feel dirt on the left too.

The features of §2.2.3 (``perception.terrain.features``) are those of the front legs, LF then RF;
the mirror of a cycle swaps them, and with them:

* the phase: LF walks in tripod A (phases BL .. D), RF in tripod B (BL' .. D'), half a cycle
  later; the mirror image's LF in phase k is the RF of phase k + 4 (mod 8), and back;
* the coxa's sign: it yaws about the body's z axis, counter-clockwise positive on both sides
  (control/gait/kinematics.py), so a mirrored yaw error changes sign: min ↔ −max, mean → −mean,
  median → −median, the standard deviation unchanged. Femur and tibia turn in the leg's
  vertical plane, whose convention the mirror keeps.

Measured on the simulator's asphalt cycles (park-straight, 25 cycles): LF's mean error per phase
against RF's of phase k + 4 correlates at -0.999 (coxa), +1.000 (femur), +1.000 (tibia).

The label of a mirrored border swaps its two terrains (``"asphalt-dirt"`` → ``"dirt-asphalt"``,
Off_right → Off_left). Only the borders whose mirror image was not recorded are added: where both
sides were walked the recorded cycles are the better data (a lab session with pillows-wood and
wood-pillows both recorded, mirrored too: 92.5 → 87.0 % on a fresh collect, docs/touch.md), and a
cycle of one terrain is its own mirror image.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from perception.records import PHASES

from .features import N_FEATURES, N_PHASES, N_SERVOS, STATS

#: Sign of each front-leg part's error in the mirror image: coxa, femur, tibia.
MIRROR_SIGNS: tuple[int, int, int] = (-1, 1, 1)
_SHIFT = len(PHASES) // 2  # the other tripod walks half a cycle later
_MIN, _MAX = STATS.index("min"), STATS.index("max")


def mirror_features(x: np.ndarray) -> np.ndarray:
    """The feature vector(s) of the mirror-image cycle(s): (240,) or (n, 240) in, the same out."""
    a = np.asarray(x, dtype=float)
    if a.shape[-1] != N_FEATURES or a.ndim not in (1, 2):
        raise ValueError(f"mirror_features: expected (240,) or (n, 240), got {a.shape}")
    v = a.reshape(-1, N_SERVOS, N_PHASES, len(STATS))
    legs = N_SERVOS // 2
    out = np.roll(np.concatenate([v[:, legs:], v[:, :legs]], axis=1), -_SHIFT, axis=2)  # LF <- RF of phase k+4
    for part, sign in enumerate(MIRROR_SIGNS):
        if sign < 0:
            for j in (part, legs + part):
                s = out[:, j].copy()
                out[:, j] = -s
                out[:, j, :, _MIN], out[:, j, :, _MAX] = -s[:, :, _MAX], -s[:, :, _MIN]
                out[:, j, :, STATS.index("std")] = s[:, :, STATS.index("std")]
    return out.reshape(a.shape)


def mirror_label(label: str) -> str:
    """The sub-terrain label of the mirror image: ``"a-b"`` → ``"b-a"``, ``"a"`` unchanged."""
    parts = label.split("-")
    return "-".join(reversed(parts)) if len(parts) == 2 else label


def with_mirrored_borders(x: np.ndarray, labels: Sequence[str] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(x, labels) with the mirror images of the border cycles whose mirrored label was not
    recorded appended (module docstring)."""
    labels = np.asarray(labels, dtype=object).astype(str)
    mirrored = np.array([mirror_label(lab) for lab in labels], dtype=object).astype(str)
    border = (mirrored != labels) & ~np.isin(mirrored, labels)
    if not border.any():
        return np.asarray(x, dtype=float), labels
    x = np.asarray(x, dtype=float)
    return np.vstack([x, mirror_features(x[border])]), np.concatenate([labels, mirrored[border]])
