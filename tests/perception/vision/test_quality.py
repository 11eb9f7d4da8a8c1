"""Image quality (Eq. 4.14-4.17) and the shipped model."""

import numpy as np
import pytest

from perception.vision.quality import QualityModel, brightness, fit, rms_contrast
from server.vision.facade import ModelFileError, load_quality_model


def half_image():
    img = np.zeros((10, 10, 3), np.uint8)
    img[:, 5:] = (100, 50, 200)
    return img


def test_brightness_and_contrast_hand_computed():
    img = half_image()
    assert brightness(img) == pytest.approx(100.0)  # V = max(R, G, B) = 200 on half the pixels
    grey = round(0.299 * 100 + 0.587 * 50 + 0.114 * 200)  # 82
    assert rms_contrast(img) == pytest.approx(grey / 2, abs=0.01)  # half 0, half 82


def test_quality_is_product_of_unit_peak_gaussians():
    m = QualityModel(mu_b=100, sigma_b=10, mu_c=41, sigma_c=5)
    assert m.quality(half_image()) == pytest.approx(1.0, abs=1e-3)
    assert m.q_b(110) == pytest.approx(np.exp(-0.5))
    assert m.q_c(31) == pytest.approx(np.exp(-2.0))
    assert m.q_b(110) * m.q_c(31) == pytest.approx(np.exp(-2.5))


def test_fit_is_sample_mean_and_std():
    a = np.full((4, 4, 3), 100, np.uint8)
    a[:2] = 0
    b = np.full((4, 4, 3), 200, np.uint8)
    b[:2] = 0
    m = fit([a, b])
    assert m.mu_b == pytest.approx(75.0) and m.sigma_b == pytest.approx(np.std([50, 100], ddof=1))
    assert m.mu_c == pytest.approx(75.0) and m.sigma_c == pytest.approx(np.std([50, 100], ddof=1))
    with pytest.raises(ValueError):
        fit([a])


def test_bad_images_have_quality_zero():
    m = load_quality_model()
    assert m.quality(np.zeros((20, 20, 3), np.uint8)) == 0.0  # all black
    assert m.quality(np.full((20, 20, 3), 128, np.uint8)) == 0.0  # constant
    assert m.quality_or_zero(None) == 0.0
    assert m.quality_or_zero(np.zeros((20, 20), np.uint8)) == 0.0
    assert m.quality_or_zero(np.zeros((0, 20, 3), np.uint8)) == 0.0


def test_shipped_model_rates_a_normal_scene_above_a_dark_one():
    m = load_quality_model()
    rng = np.random.default_rng(0)
    ok = np.repeat(np.clip(rng.normal(128, 76, (60, 80, 1)), 0, 255).astype(np.uint8), 3, axis=2)
    dark = (ok // 8).astype(np.uint8)
    assert m.quality(ok) > 0.5 > m.quality(dark)


def test_model_file_errors_name_the_file(tmp_path):
    bad = tmp_path / "q.json"
    bad.write_text("{")
    with pytest.raises(ModelFileError, match=r"q.json: malformed"):
        load_quality_model(bad)
    bad.write_text('{"mu_b": 1}')
    with pytest.raises(ModelFileError, match="needs numbers"):
        load_quality_model(bad)
    with pytest.raises(ModelFileError, match="cannot read"):
        load_quality_model(tmp_path / "none.json")


def test_plateau_is_one_inside_the_good_range_and_the_seeds_gaussian_outside():
    m = QualityModel(mu_b=100, sigma_b=10, mu_c=40, sigma_c=5, b_range=(80.0, 120.0), c_range=(30.0, 50.0))
    assert m.q_b(80) == m.q_b(100) == m.q_b(120) == 1.0
    assert m.q_b(130) == pytest.approx(np.exp(-0.5))  # 10 = one σ above the top
    assert m.q_b(60) == pytest.approx(np.exp(-2.0))
    assert m.q_c(25) == pytest.approx(np.exp(-0.5))
    seed = QualityModel(mu_b=100, sigma_b=10, mu_c=40, sigma_c=5)  # no range: Eq. 4.17 as before
    assert seed.q_b(120) == pytest.approx(np.exp(-2.0))
    with pytest.raises(ValueError):
        QualityModel(mu_b=100, sigma_b=10, mu_c=40, sigma_c=5, b_range=(120.0, 80.0))


def test_clipped_share_and_its_factor():
    from perception.vision.quality import clipped_share

    img = np.full((10, 10, 3), 100, np.uint8)
    img[:3, :, 0] = 255  # 30 pixels with V = 255
    img[3, :5, 1] = 250  # 5 with V = 250
    assert clipped_share(img, 250) == pytest.approx(0.35)
    assert clipped_share(img, 251) == pytest.approx(0.30)
    m = QualityModel(mu_b=100, sigma_b=1e3, mu_c=40, sigma_c=1e3, clip_range=(0.0, 0.05), sigma_clip=0.1)
    assert m.q_s(0.05) == 1.0 and m.q_s(0.25) == pytest.approx(np.exp(-2.0))
    assert m.quality(img) == pytest.approx(m.q_b(brightness(img)) * m.q_c(rms_contrast(img)) * m.q_s(0.35), rel=1e-6)


def test_plateau_fit_spans_the_good_images_and_round_trips_through_the_file(tmp_path):
    from server.vision.facade import save_quality_model

    a = np.full((4, 4, 3), 100, np.uint8)
    a[:2] = 0
    b = np.full((4, 4, 3), 200, np.uint8)
    b[:2] = 0
    b[0, 0] = 255  # one clipped pixel of 16
    m = fit([a, b], plateau=True)
    assert m.b_range == pytest.approx((50.0, 100.0 + 255 / 16))  # mean V: (8 x 200 + 255) / 16
    assert m.clip_range == pytest.approx((0.0, 1 / 16))
    assert m.quality(a) == pytest.approx(1.0) and m.quality(b) == pytest.approx(1.0)
    f = tmp_path / "q.json"
    save_quality_model(m, f)
    assert load_quality_model(f) == m
    assert fit([a, b]).b_range is None  # the seed's fit


def test_strided_quality_estimates_the_full_one():
    from perception.vision.quality import subsample
    from perception.vision.synthetic import render

    rgb = render(320, 240, seed=2).rgb
    assert subsample(rgb, 2).shape == (120, 160, 3)
    assert abs(brightness(rgb, 2) - brightness(rgb)) < 0.5
    assert abs(rms_contrast(rgb, 2) - rms_contrast(rgb)) < 0.5


def test_shipped_sim_model_rates_the_camera_faults_below_the_switch():
    """The sim camera's faults (server/robot/sim/camera.py) on a synthetic road scene stand-in."""
    from server.robot.sim.backend import SIM_QUALITY_MODEL
    from server.robot.sim.camera import apply_fault

    m = load_quality_model(SIM_QUALITY_MODEL)
    assert m.b_range is not None and m.clip_range is not None
    rng = np.random.default_rng(0)
    from perception.vision.synthetic import render

    clear = render(320, 240, seed=3).rgb
    for fault in ("lens_covered", "darkness", "overexposure"):
        assert m.quality(apply_fault(clear, fault, rng)) < 0.3, fault


def test_subsample_takes_every_nth_pixel_of_every_nth_row():
    from perception.vision.quality import subsample

    rng = np.random.default_rng(4)
    for shape in ((480, 640, 3), (7, 9, 3)):  # the fast resize and the odd-size copy
        img = rng.integers(0, 256, shape, dtype=np.uint8)
        for k in (2, 3):
            assert np.array_equal(subsample(img, k), img[::k, ::k]), (shape, k)
