"""Body levelling from the footholds by plane regression (§2.2.2, Eq. 2.20-2.28).

All in the body frame (x forward, y left, z up). The footholds are fitted by the plane
z = a x + b y + c (Eq. 2.20); the body is rotated so that its x-y plane is parallel to it, with
the orthogonal basis of Eq. 2.23 normalised into R (Eq. 2.24), and translated so that it stands
at height h over the plane (Eq. 2.28). The feet then move by p' = R^T p - t (Eq. 2.22, 2.25-2.27).

Two remarks on Eq. 2.28 as printed. Its z component reads c / (6 ||b_z||) - h; since the
residuals of a least-squares plane with intercept sum to zero, the mean of b_z . p_i / ||b_z||
over the feet is exactly c / ||b_z||, and with z up and the feet *below* the body at z = -h the
translation that puts them there is t_z = c / ||b_z|| + h. Its x and y components are the mean of
the rotated feet (the body re-centres over its feet), which is what ``level`` computes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Plane:
    """z = a x + b y + c (Eq. 2.20)."""

    a: float
    b: float
    c: float


def fit_plane(feet: np.ndarray) -> Plane:
    """Least-squares plane through the footholds (n, 3), n >= 3 (Eq. 2.20)."""
    feet = np.asarray(feet, dtype=float)
    if feet.ndim != 2 or feet.shape[1] != 3 or feet.shape[0] < 3:
        raise ValueError(f"need at least 3 footholds as (n, 3), got shape {feet.shape}")
    A = np.column_stack([feet[:, 0], feet[:, 1], np.ones(len(feet))])
    (a, b, c), *_ = np.linalg.lstsq(A, feet[:, 2], rcond=None)
    return Plane(float(a), float(b), float(c))


def basis(plane: Plane) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The orthogonal basis b_x, b_y, b_z of the plane (Eq. 2.23), not normalised."""
    a, b = plane.a, plane.b
    return np.array([1.0, 0.0, a]), np.array([-a * b, a * a + 1.0, b]), np.array([-a, -b, 1.0])


def rotation(plane: Plane) -> np.ndarray:
    """R: the normalised basis vectors as columns (Eq. 2.24)."""
    bx, by, bz = basis(plane)
    return np.column_stack([bx / np.linalg.norm(bx), by / np.linalg.norm(by), bz / np.linalg.norm(bz)])


def translation(feet: np.ndarray, plane: Plane, height: float) -> np.ndarray:
    """t of Eq. 2.28: the mean of the rotated feet in x and y, and the height h over the plane."""
    feet = np.asarray(feet, dtype=float)
    bx, by, bz = basis(plane)
    n = len(feet)
    sx, sy, sz = feet.sum(axis=0)
    a, b = plane.a, plane.b
    tx = (sx + a * sz) / (n * np.linalg.norm(bx))
    ty = (-a * b * sx + (a * a + 1.0) * sy + b * sz) / (n * np.linalg.norm(by))
    tz = plane.c / np.linalg.norm(bz) + height
    return np.array([tx, ty, tz])


def level(feet: np.ndarray, height: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Level the body over the feet: returns (R, t, new feet) with new feet = R^T p - t (Eq. 2.22).

    After levelling the feet's plane is z = -height and their centroid is on the body's z axis.
    """
    feet = np.asarray(feet, dtype=float)
    plane = fit_plane(feet)
    R = rotation(plane)
    t = translation(feet, plane, height)
    return R, t, feet @ R - t
