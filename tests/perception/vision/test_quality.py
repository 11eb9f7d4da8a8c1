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
