"""Intrinsic image and θ calibration against the seed's equations (Eq. 3.7-3.10, 4.10-4.13, Alg. 4.2)."""

import numpy as np
import pytest

from perception.vision import intrinsic as it
from perception.vision.image import ImageError
from perception.vision.synthetic import render, true_theta_deg


@pytest.fixture(scope="module")
def scene():
    return render(320, 240, seed=3)


def test_u_is_orthonormal_projection_orthogonal_to_grey():
    assert np.allclose(it.U @ it.U.T, np.eye(2))
    assert np.allclose(it.U.sum(axis=1), 0)  # (1,1,1) -> 0: the geometric mean cancels


def test_log_chromaticity_hand_computed_pixel():
    px = np.array([[[200, 100, 50]]], np.uint8)
    r = np.array([200, 100, 50]) / 255.0
    rm = np.cbrt(r.prod())  # Eq. 3.7
    assert np.allclose(it.log_chromaticity(px)[0, 0], np.log(r / rm))  # Eq. 3.8
    chi = it.chi(px)[0, 0]
    assert chi[0] == pytest.approx((np.log(200) - np.log(100)) / np.sqrt(2))
    assert chi[1] == pytest.approx((np.log(200) + np.log(100) - 2 * np.log(50)) / np.sqrt(6))
    t = np.deg2rad(30)
    assert it.invariant(px, 30)[0, 0] == pytest.approx(chi[0] * np.cos(t) + chi[1] * np.sin(t))  # Eq. 4.11


def test_fast_invariant_equals_reference(scene):
    for theta in (0, 45, 158, 180):
        ref = it.invariant(scene.rgb, theta)
        fast = it.invariant_fast(scene.rgb, it.invariant_lut(theta))
        assert np.allclose(fast, ref, atol=2e-5)


def test_zero_channel_counts_as_one_level():
    px = np.array([[[0, 1, 255]]], np.uint8)
    assert np.allclose(it.log_chromaticity(px), it.log_chromaticity(np.array([[[1, 1, 255]]], np.uint8)))
    assert np.all(np.isfinite(it.invariant(px, 90)))


def test_entropy_two_clusters_is_one_bit_and_constant_is_zero():
    x = np.r_[np.zeros(500), np.ones(500)]
    assert it.entropy(x) == pytest.approx(1.0)
    assert it.entropy(np.full(100, 3.0)) == 0.0


def test_entropy_cuts_five_percent_tails_and_uses_scott_bins():
    # 100 values: 5 huge outliers at each end must not matter; the rest uniform on 0..89
    core = np.arange(90, dtype=float)
    x = np.r_[np.full(5, -1e6), core, np.full(5, 1e6)]
    n, sigma = 90, core.std()
    h = 3.5 * sigma * n ** (-1 / 3)  # Eq. 4.12
    counts = np.bincount(np.floor(core / h).astype(int))
    p = counts / n
    assert it.entropy(x) == pytest.approx(-(p * np.log2(p)).sum())  # Eq. 4.13


def test_fast_entropy_curve_matches_exact(scene):
    angles = np.arange(0, 181, 15.0)
    exact = it.entropy_curve_exact([scene.rgb], angles)
    fast = it.entropy_curve([scene.rgb], angles)
    assert np.abs(fast - exact).max() < 0.01


def test_synthetic_two_illuminants_theta_within_3_degrees():
    sc = render(640, 480, seed=0)
    theta, curve = it.calibrate_theta(sc.rgb)
    truth = true_theta_deg()
    err = abs((theta - truth + 90) % 180 - 90)
    assert err < 3.0, (theta, truth)
    assert curve.shape == (181,)
    inv = it.invariant(sc.rgb, theta)
    lit = np.median(inv[sc.road & ~sc.shadow])
    shade = np.median(inv[sc.road & sc.shadow])
    verge = np.median(inv[~sc.road & ~sc.shadow])
    assert abs(shade - lit) < 0.1 * abs(verge - lit)
    # the raw log intensity is far from invariant: the shadow is much darker than the lit road
    grey = np.log(sc.rgb.astype(float).mean(axis=2) + 1)
    assert abs(np.median(grey[sc.road & sc.shadow]) - np.median(grey[sc.road & ~sc.shadow])) > 1.0


def test_channel_order_matters_bgr_gives_wrong_theta():
    sc = render(320, 240, seed=0)
    theta_bgr, _ = it.calibrate_theta(sc.rgb[..., ::-1].copy())
    err = abs((theta_bgr - true_theta_deg() + 90) % 180 - 90)
    assert err > 10.0


def test_calibrate_over_several_images_pools_pixels():
    a, b = render(160, 120, seed=1).rgb, render(160, 120, seed=2).rgb
    _, ca = it.calibrate_theta([a, b], seed=None)
    both = np.concatenate([a, b], axis=0)
    _, cb = it.calibrate_theta(both, seed=None)
    assert np.allclose(ca, cb, atol=1e-6)


def test_calibrate_constant_and_bad_images():
    theta, curve = it.calibrate_theta(np.zeros((10, 10, 3), np.uint8), seed=None)
    assert np.all(curve == 0) and theta == 0.0
    with pytest.raises(ImageError, match="one-channel"):
        it.calibrate_theta(np.zeros((10, 10), np.uint8))
    with pytest.raises(ImageError, match="zero-size"):
        it.calibrate_theta(np.zeros((0, 10, 3), np.uint8))
    with pytest.raises(ValueError):
        it.calibrate_theta([])


def test_shadow_pair_weights_are_orthonormal_to_the_shadow_and_start_with_eq_4_11():
    from perception.vision.intrinsic import invariant_weights, shadow_direction, shadow_pair_weights

    for theta, ratio in ((158.0, 5.45), (0.0, 3.0), (121.0, 8.0)):
        w = shadow_pair_weights(theta, ratio)
        d = shadow_direction(theta, ratio)
        assert np.allclose(w[0], invariant_weights(theta))  # I is Eq. 4.11
        assert np.allclose(w @ d, 0.0, atol=1e-12)  # neither changes along the shadow direction
        assert np.allclose(w @ w.T, np.eye(2), atol=1e-12)
        assert w[1].sum() > 0  # J grows with brightness
        # d: warmer in sunlight (r + g - 2b grows) and brighter, `ratio` times more than warmer
        chroma = d - d.mean()
        assert chroma @ np.array([1.0, 1.0, -2.0]) > 0 and d.mean() > 0
        assert np.linalg.norm(d.mean() * np.ones(3)) / np.linalg.norm(chroma) == pytest.approx(ratio)


def test_a_shadow_along_d_changes_neither_i_nor_j_but_a_brown_surface_changes_j():
    """Hand-built pixels: asphalt lit, the same asphalt shaded (log R - 1.2 d, i.e. ~3.5x darker and
    bluer), and dirt whose log-chromaticity differs from the asphalt's only along e (same I)."""
    from perception.vision.intrinsic import PAIR_SCALE, shadow_direction, shadow_pair_fast, shadow_pair_weights

    theta, ratio = 158.0, 5.45
    w = shadow_pair_weights(theta, ratio)
    d = shadow_direction(theta, ratio)
    log_lit = np.log(np.array([150.0, 145.0, 140.0]) / 255)
    log_shade = log_lit - 1.2 * d
    chroma_d = d - d.mean()
    log_dirt = log_lit + 0.6 * chroma_d / np.linalg.norm(chroma_d)  # warmer, same brightness
    ij_lit, ij_shade, ij_dirt = (w @ x for x in (log_lit, log_shade, log_dirt))
    assert np.allclose(ij_shade, ij_lit, atol=1e-12)
    assert ij_dirt[0] == pytest.approx(ij_lit[0], abs=1e-12)  # I cannot tell dirt from asphalt
    assert abs(ij_dirt[1] - ij_lit[1]) > 0.05  # J can
    # the fixed-point fast path agrees with the float weights to the rounding of the log table
    px = np.array([[[150, 145, 140], [40, 90, 200], [1, 255, 30]]], np.uint8)
    fast = shadow_pair_fast(px, w).astype(np.float64) / PAIR_SCALE
    exact = np.log(np.maximum(px, 1) / 255.0) @ w.T
    assert np.allclose(fast[..., :2], exact, atol=3e-3)
    assert np.all(fast[..., 2] == 0)
