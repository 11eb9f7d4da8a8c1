"""Leg IK/FK of the PhantomX Mk II (§2.2.1): round trip over the workspace, and refusals."""

import numpy as np
import pytest

from control.gait.kinematics import JOINT_LIMITS, LegGeometry, UnreachableError, angles_to_ticks, ticks_to_angles

GEO = LegGeometry()


def _workspace_samples(leg: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """Joint angles drawn inside the limits, keeping those whose foot is below the body."""
    lo, hi = JOINT_LIMITS[:, 0], JOINT_LIMITS[:, 1]
    q = rng.uniform(lo, hi, size=(4 * n, 3))
    # The knee-up branch only: the IK returns the solution with the knee above the foot.
    keep = [qq for qq in q if GEO.leg_fk(leg, qq)[2] < -0.02 and np.sin(qq[1]) * GEO.femur > GEO.leg_fk(leg, qq)[2]]
    return np.array(keep[:n])


@pytest.mark.parametrize("leg", range(6))
def test_ik_fk_round_trip_over_the_workspace(leg):
    rng = np.random.default_rng(leg)
    checked = 0
    for q in _workspace_samples(leg, 300, rng):
        p = GEO.leg_fk(leg, q)
        try:
            q2 = GEO.leg_ik(leg, p)
        except UnreachableError:
            continue  # the other knee branch would be outside the limits
        assert np.allclose(GEO.leg_fk(leg, q2), p, atol=1e-9)
        checked += 1
    assert checked > 200


def test_ik_fk_round_trip_on_a_grid_of_footholds():
    """Over the stride the gait uses around its stance (tripod.neutral_stance): [-7a/6, +3a/2] of
    a = 4 cm, ±1 cm sideways, from 1 cm below to one lift (4 cm) above the footholds."""
    from control.gait.tripod import GaitParams, neutral_stance

    feet = neutral_stance(GaitParams(), GEO)
    for leg in range(6):
        for dx in np.linspace(-0.0467, 0.06, 5):
            for dy in np.linspace(-0.01, 0.01, 3):
                for dz in (-0.01, 0.0, 0.02, 0.04):
                    p = feet[leg] + [dx, dy, dz]
                    q = GEO.leg_ik(leg, p)
                    assert np.all(q >= JOINT_LIMITS[:, 0] - 1e-9) and np.all(q <= JOINT_LIMITS[:, 1] + 1e-9)
                    assert np.allclose(GEO.leg_fk(leg, q), p, atol=1e-9)


def test_all_legs_at_once_and_leg_points_end_at_the_foot():
    feet = GEO.neutral_feet(0.15, 0.09)
    q = GEO.ik(feet)
    assert q.shape == (18,)
    assert np.allclose(GEO.fk(q), feet, atol=1e-9)
    for leg in range(6):
        pts = GEO.leg_points(leg, q[3 * leg : 3 * leg + 3])
        assert np.allclose(pts[-1], feet[leg], atol=1e-9)
        assert np.isclose(np.linalg.norm(pts[1] - pts[0]), GEO.coxa)


@pytest.mark.parametrize(
    "leg, p, why",
    [
        (0, [0.6, 0.5, -0.09], "out of reach"),  # beyond femur + tibia
        (
            3,
            [0.122 + 0.052 * np.cos(-np.pi / 4), -0.061 + 0.052 * np.sin(-np.pi / 4), -0.01],
            "out of reach",
        ),  # at the femur joint
        (2, [-0.2, 0.0, -0.09], "outside the limits"),  # behind the body: coxa past 81 deg
        (1, [0.0, 0.22, 0.15], "outside the limits"),  # straight up over the shoulder
    ],
)
def test_unreachable_points_raise(leg, p, why):
    with pytest.raises(UnreachableError, match=why):
        GEO.leg_ik(leg, np.array(p))


def test_ticks_round_trip_at_0_29_deg_per_tick():
    q = np.deg2rad(np.array([0.0, 29.3, -45.0]))
    t = angles_to_ticks(q, 512, np.array([1, -1, 1]))
    assert np.isclose(t[0], 512) and np.isclose(t[1] - 512, -29.3 / (300 / 1024))
    assert np.allclose(ticks_to_angles(t, 512, np.array([1, -1, 1])), q)
