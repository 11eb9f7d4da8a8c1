"""Body levelling by plane regression (§2.2.2, Eq. 2.20-2.28) on hand-computed footholds."""

import numpy as np
import pytest

from control.gait.levelling import Plane, basis, fit_plane, level, rotation, translation

# Six footholds in the body frame (x fwd, y left), hand-placed.
XY = np.array([[0.23, 0.17], [0.0, 0.25], [-0.23, 0.17], [0.23, -0.17], [0.0, -0.25], [-0.23, -0.17]])


def _on_plane(a, b, c, xy=XY):
    return np.column_stack([xy, a * xy[:, 0] + b * xy[:, 1] + c])


def test_fit_plane_recovers_a_known_plane_eq_2_20():
    feet = _on_plane(0.1, -0.2, -0.08)
    p = fit_plane(feet)
    assert (p.a, p.b, p.c) == pytest.approx((0.1, -0.2, -0.08), abs=1e-12)


def test_fit_plane_is_least_squares():
    # Flat feet at -0.09 with one foot 2 cm up: a, b by hand from the normal equations.
    feet = _on_plane(0.0, 0.0, -0.09)
    feet[0, 2] += 0.02
    p = fit_plane(feet)
    # Symmetric xy: sum x = sum y = sum xy = 0, so a = sum(x z)/sum(x^2), b = sum(y z)/sum(y^2), c = mean z.
    x, y, z = feet.T
    assert p.a == pytest.approx(np.sum(x * z) / np.sum(x * x))
    assert p.b == pytest.approx(np.sum(y * z) / np.sum(y * y))
    assert p.c == pytest.approx(z.mean())
    assert p.a == pytest.approx(0.02 * 0.23 / (4 * 0.23**2)) and p.c == pytest.approx(-0.09 + 0.02 / 6)


def test_fit_plane_needs_three_feet():
    with pytest.raises(ValueError, match="at least 3"):
        fit_plane(np.zeros((2, 3)))


def test_basis_is_orthogonal_and_rotation_proper_eq_2_23_2_24():
    plane = Plane(0.3, -0.25, -0.1)
    bx, by, bz = basis(plane)
    assert (
        np.dot(bx, by) == pytest.approx(0) and np.dot(bx, bz) == pytest.approx(0) and np.dot(by, bz) == pytest.approx(0)
    )
    R = rotation(plane)
    assert np.allclose(R.T @ R, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
    # b_x keeps the forward direction in the x-z plane (Eq. 2.23); b_z is the plane's normal.
    assert R[1, 0] == 0.0 and np.allclose(R[:, 2], np.array([-0.3, 0.25, 1]) / np.linalg.norm([-0.3, 0.25, 1]))


@pytest.mark.parametrize("a, b, c", [(0.0, 0.0, -0.07), (0.15, 0.0, -0.1), (0.0, -0.2, -0.08), (0.12, 0.18, -0.11)])
def test_level_puts_tilted_feet_at_minus_h_with_the_centroid_on_the_axis(a, b, c):
    """Feet on z = a x + b y + c: after Eq. 2.22 with t of Eq. 2.28 (t_z = c/||b_z|| + h, see the
    module docstring: the printed c/(6||b_z||) - h is for the sum, and for feet above the body),
    every foot is at z' = -h and their centroid is on the body's z axis."""
    h = 0.09
    feet = _on_plane(a, b, c)
    _R, t, new = level(feet, h)
    assert np.allclose(new[:, 2], -h, atol=1e-12)
    assert np.allclose(new[:, :2].mean(axis=0), 0.0, atol=1e-12)
    # Rigid: distances between feet are kept.
    d0 = np.linalg.norm(feet[:, None] - feet[None], axis=2)
    d1 = np.linalg.norm(new[:, None] - new[None], axis=2)
    assert np.allclose(d0, d1)
    # Eq. 2.25-2.27 component-wise, with the normalised basis of Eq. 2.23.
    bx, by, bz = basis(fit_plane(feet))
    assert np.allclose(new[:, 0], feet @ bx / np.linalg.norm(bx) - t[0])
    assert np.allclose(new[:, 1], feet @ by / np.linalg.norm(by) - t[1])
    assert np.allclose(new[:, 2], feet @ bz / np.linalg.norm(bz) - t[2])


def test_translation_by_hand_on_a_flat_offset_stance():
    # Flat ground 6 cm below and the feet centred 2 cm ahead and 1 cm right: t = (0.02, -0.01, h - 0.06).
    feet = _on_plane(0.0, 0.0, -0.06, XY + [0.02, -0.01])
    t = translation(feet, fit_plane(feet), 0.09)
    assert t == pytest.approx([0.02, -0.01, 0.03])


def test_level_with_residuals_keeps_the_plane_at_minus_h():
    h = 0.09
    feet = _on_plane(0.1, 0.05, -0.09)
    feet[2, 2] += 0.015
    feet[4, 2] -= 0.01
    _, _, new = level(feet, h)
    # The residuals of the fit sum to zero, so the feet's mean height is exactly -h (the docstring's
    # argument for t_z); the vertical regression is not rotation-invariant, so the refitted plane is
    # level only to second order in the residuals.
    assert new[:, 2].mean() == pytest.approx(-h, abs=1e-12)
    p = fit_plane(new)
    assert (p.a, p.b, p.c) == pytest.approx((0.0, 0.0, -h), abs=2e-4)
    assert np.allclose(new[:, :2].mean(axis=0), 0.0, atol=1e-12)
