"""Alg. 4.3 on the synthetic shadowed scene, and bad input through the whole vision."""

import numpy as np
import pytest

from perception.vision.colour import colour_mask
from perception.vision.image import ImageError
from perception.vision.pipeline import IntrinsicDetector, IntrinsicParams
from perception.vision.synthetic import render, true_theta_deg
from server.config.settings import Settings
from server.vision.facade import Vision


@pytest.fixture(scope="module")
def scene():
    return render(320, 240, seed=5)


def iou(a, b):
    return (a & b).sum() / (a | b).sum()


def test_intrinsic_mask_keeps_the_shadowed_road_colour_loses_it(scene):
    m = IntrinsicDetector(IntrinsicParams(theta_deg=true_theta_deg()))(scene.rgb).astype(bool)
    shade = scene.road & scene.shadow
    assert m.shape == scene.road.shape
    assert iou(m, scene.road) > 0.85
    assert m[shade].mean() > 0.9
    # colour learnt from a lit patch only misses the shadowed road
    lit_patch = scene.rgb[scene.road & ~scene.shadow][:500]
    from perception.vision.colour import learn

    c = colour_mask(scene.rgb, learn(None, lit_patch, 12.0)).astype(bool)
    assert c[shade].mean() < 0.2


def test_fixed_tau_threshold_takes_one_side(scene):
    det = IntrinsicDetector(IntrinsicParams(theta_deg=true_theta_deg(), threshold="fixed", tau=128))
    inv = IntrinsicDetector(IntrinsicParams(theta_deg=true_theta_deg(), threshold="fixed", tau=128, invert=True))
    a, b = det(scene.rgb).astype(bool), inv(scene.rgb).astype(bool)
    assert max(iou(a, scene.road), iou(b, scene.road)) > 0.8


def test_bad_params_and_inputs():
    with pytest.raises(ValueError, match="odd"):
        IntrinsicDetector(IntrinsicParams(theta_deg=0, blur_ksize=4))
    det = IntrinsicDetector(IntrinsicParams(theta_deg=150))
    with pytest.raises(ImageError):
        det(np.zeros((5, 5), np.uint8))
    with pytest.raises(ValueError, match="threshold"):
        IntrinsicDetector(IntrinsicParams(theta_deg=0, threshold="otsu"))(np.zeros((8, 8, 3), np.uint8))


@pytest.mark.parametrize(
    "frame",
    [
        None,
        np.zeros((48, 64), np.uint8),
        np.zeros((0, 64, 3), np.uint8),
        np.zeros((48, 64, 3), np.uint8),
        np.zeros((48, 64, 4), np.uint8),
        "not an image",
    ],
    ids=["none", "one-channel", "zero-size", "all-black", "four-channel", "str"],
)
@pytest.mark.parametrize("method", ["intrinsic", "colour"])
def test_vision_never_crashes_or_gives_nan(frame, method):
    s = Settings()
    r = Vision(s.vision, s.quality, theta_deg=150.0).process(frame, method)
    assert np.isfinite(r.omega) and np.isfinite(r.v)
    assert r.quality == 0.0


def test_vision_steers_towards_the_road(scene):
    s = Settings()
    vis = Vision(s.vision, s.quality, theta_deg=true_theta_deg())
    r = vis.process(scene.rgb, "intrinsic")
    assert r.path.found and r.v > 0
    # the synthetic road curves to the right towards the horizon: turn right (ω < 0)
    assert r.omega < 0
    shifted = np.roll(scene.rgb, -80, axis=1)  # road now left of the middle
    assert vis.process(shifted, "intrinsic").omega > r.omega


def test_vision_without_theta_says_so():
    s = Settings()
    with pytest.raises(ValueError, match="θ is not set"):
        Vision(s.vision, s.quality).mask(np.zeros((8, 8, 3), np.uint8), "intrinsic")


def test_reference_region_moves_sideways_and_stays_inside():
    from perception.vision.image import bottom_centre

    # 320 x 240, 1/3 x 1/6: 107 columns, 40 rows
    assert bottom_centre((240, 320), 1 / 3, 1 / 6) == (slice(200, 240), slice(106, 213))
    # the wizard's border strip: 1/6 of the width (53 px) with its middle at 0.9 * 320 = 288: floor(288 - 26.5)
    assert bottom_centre((240, 320), 1 / 6, 1 / 6, 0.9) == (slice(200, 240), slice(261, 314))
    assert bottom_centre((240, 320), 1 / 3, 1 / 6, 1.0) == (slice(200, 240), slice(213, 320))  # clipped
    assert bottom_centre((240, 320), 1 / 3, 1 / 6, 0.0) == (slice(200, 240), slice(0, 107))
    # centred, odd leftovers: (w - rw) // 2 as before the centre parameter
    assert bottom_centre((480, 640), 1 / 3, 1 / 6)[1] == slice(213, 426)
    assert bottom_centre((60, 100), 1 / 3, 1 / 6)[1] == slice(33, 66)


def test_adaptive_threshold_takes_the_road_from_the_moved_region():
    from perception.vision.pipeline import IntrinsicDetector, IntrinsicParams

    rng = np.random.default_rng(0)
    img = np.empty((120, 160, 3), np.uint8)
    img[:, :80] = (90, 90, 90)  # grey road on the left
    img[:, 80:] = (150, 95, 50)  # brown verge on the right
    img = np.clip(img + rng.normal(0, 3, img.shape), 0, 255).astype(np.uint8)
    for centre, road in ((0.1, slice(0, 80)), (0.9, slice(80, 160))):
        p = IntrinsicParams(theta_deg=158.0, roi_width=1 / 6, roi_outside=0.25, roi_centre=centre, open_px=0)
        m = IntrinsicDetector(p)(img)
        other = slice(80, 160) if road.start == 0 else slice(0, 80)
        assert m[:, road][:, 5:-5].mean() > 0.95 and m[:, other][:, 5:-5].mean() < 0.05, (
            centre,
            m[:, road].mean(),
            m[:, other].mean(),
        )


@pytest.mark.parametrize("threshold", ["roi", "fixed"])
def test_one_invariant_gives_the_mask_and_the_viewers_image(scene, threshold):
    """process computes the invariant once: its mask and equalised image are the detector's own."""
    s = Settings()
    s.vision.threshold = threshold
    vis = Vision(s.vision, s.quality, theta_deg=true_theta_deg())
    r = vis.process(scene.rgb, "intrinsic")
    det = vis.detector()
    assert np.array_equal(r.mask, det(scene.rgb))
    assert r.invariant is not None and np.array_equal(r.invariant, det.equalised(scene.rgb))
    assert vis.process(scene.rgb, "colour").invariant is None


def _road_with_verge(shadow_on_road: bool):
    """Grey asphalt on the left 2/3 (a band of it in shadow: ~3.5x darker and bluer, along the shadow
    direction d), on the right a brown verge whose log-chromaticity differs from the asphalt's along
    the illuminant direction only: the same I, another J."""
    from perception.vision.intrinsic import shadow_direction

    d = shadow_direction(158.0, 5.45)
    chroma = (d - d.mean()) / np.linalg.norm(d - d.mean())
    lit = np.log(np.array([120.0, 115.0, 110.0]) / 255)
    img = np.empty((120, 180, 3))
    img[:, :120] = lit
    if shadow_on_road:
        img[40:70, :120] = lit - 1.2 * d
    img[:, 120:] = lit + 0.7 * chroma
    rng = np.random.default_rng(1)
    rgb = np.clip(255 * np.exp(img) + rng.normal(0, 1.5, img.shape), 0, 255).astype(np.uint8)
    return rgb


@pytest.mark.parametrize("shadow", [False, True])
def test_shadow_pair_keeps_a_verge_of_the_roads_invariant_out_the_seed_does_not(shadow):
    rgb = _road_with_verge(shadow)
    pair = IntrinsicDetector(IntrinsicParams(theta_deg=158.0, roi_centre=1 / 3, open_px=0))(rgb)
    seed = IntrinsicDetector(IntrinsicParams(theta_deg=158.0, roi_centre=1 / 3, open_px=0, mask_model="seed"))(rgb)
    road, verge = (slice(None), slice(3, 117)), (slice(None), slice(123, 180))
    assert pair[road].mean() > 0.97 and pair[verge].mean() < 0.03, (pair[road].mean(), pair[verge].mean())
    assert seed[verge].mean() > 0.9  # I alone: the verge is road


def test_pair_band_leaves_out_at_most_p_of_the_region_whatever_the_distribution():
    """Chebyshev on I and on J, union bound: <= p_out of the bottom-centre region outside the bands."""
    from perception.vision.image import bottom_centre
    from perception.vision.pipeline import threshold_roi_pair

    rng = np.random.default_rng(3)
    ij = np.zeros((90, 120, 3), np.float32)
    ij[..., 0] = rng.standard_cauchy((90, 120))  # heavy tails
    ij[..., 1] = rng.exponential(1.0, (90, 120)) ** 3
    for p in (0.05, 0.2, 0.5):
        m = threshold_roi_pair(ij, 1 / 3, 1 / 6, p)
        rows, cols = bottom_centre(ij.shape[:2], 1 / 3, 1 / 6)
        assert 1 - m[rows, cols].mean() <= p
        mean, std = ij[rows, cols, 0].mean(), ij[rows, cols, 0].std()
        k = 1 / np.sqrt(p / 2)
        inside_i = np.abs(ij[..., 0] - mean) <= k * std
        assert np.all(m[~inside_i] == 0)  # nothing outside the I band is road
