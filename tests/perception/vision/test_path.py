"""Path search (Alg. 4.4) on hand-made masks, all four modes."""

import numpy as np
import pytest

from perception.vision.path import find_path


def band(h=240, w=320, x0=100, x1=200, rows=None):
    m = np.zeros((h, w), np.uint8)
    m[rows if rows is not None else slice(None), x0:x1] = 1
    return m


def test_straight_band_borders_centre_width_length():
    p = find_path(band(), eps_max=5, delta_max=3, w_min=20)
    # right: gap 200..204 -> border 204 - 5 = 199; left: gap 95..99 -> border 95 + 5 = 100
    assert p.centers[0] == pytest.approx(149.5)
    assert p.widths[0] == 99
    assert p.length_rows == 120 and p.searched_rows == 120
    assert p.center_px == pytest.approx(149.5)
    assert p.offset == pytest.approx((160 - 149.5) / 160)  # left of the middle: positive


def test_gap_narrower_than_eps_is_bridged_wider_is_not():
    m = band()
    m[:, 170:173] = 0  # 3 px gap < eps 5: still one path
    assert find_path(m, 5, 3, 20).widths[0] == 99
    m[:, 170:176] = 0  # 6 px gap >= eps: the right border stops at 169
    p = find_path(m, 5, 3, 20)
    assert p.widths[0] == 169 - 100


def test_delta_max_ends_the_search_and_short_noise_is_skipped():
    m = band(rows=slice(190, 240))  # road in the bottom 50 rows only
    m[200:202] = 0  # two empty rows < delta_max are noise
    p = find_path(m, 5, 3, 20)
    assert p.length_rows == 50
    assert p.rows.min() == 190 and len(p.rows) == 48


def test_too_narrow_path_is_no_path():
    p = find_path(band(x0=155, x1=165), 5, 3, 20)
    assert p.length_rows == 0 and not p.found
    assert p.center_px == 160 and p.offset == 0.0 and p.length == 0.0


def test_centre_follows_a_curving_road():
    h, w = 240, 320
    m = np.zeros((h, w), np.uint8)
    for y in range(h):
        c = 160 + (239 - y)  # drifts right going up
        m[y, max(0, c - 40) : c + 40] = 1
    p = find_path(m, 5, 3, 20)
    assert p.length_rows == 120
    assert p.center_px > 250  # the last row's centre, not the bottom one's
    assert p.offset < 0


def test_off_road_mode_is_road_mode_on_the_inverse():
    m = band()
    m[:, 150:170] = 0
    a = find_path(m, 5, 3, 10, mode="off_road")
    b = find_path(1 - m, 5, 3, 10, mode="road")
    assert np.array_equal(a.centers, b.centers) and a.length_rows == b.length_rows


def test_border_modes_put_the_centre_on_the_border():
    right_road = band(x0=200, x1=320)
    p = find_path(right_road, 5, 3, 20, mode="left_border")
    assert p.center_px == 200 and p.widths[0] == 119
    left_road = band(x0=0, x1=120)
    p = find_path(left_road, 5, 3, 20, mode="right_border")
    assert p.center_px == 119 and p.widths[0] == 119
    assert find_path(np.zeros((240, 320), np.uint8), 5, 3, 20, mode="left_border").length_rows == 0


def test_full_and_empty_masks_and_bad_arguments():
    full = find_path(np.ones((100, 50), np.uint8), 5, 3, 10)
    assert full.length_rows == 50 and full.widths[0] == 49 and full.center_px == 24.5
    assert find_path(np.zeros((100, 50), np.uint8), 5, 3, 10).length_rows == 0
    with pytest.raises(ValueError):
        find_path(np.zeros((0, 5)), 5, 3, 10)
    with pytest.raises(ValueError):
        find_path(np.zeros((5, 5)), 0, 3, 10)
    with pytest.raises(ValueError):
        find_path(np.zeros((5, 5)), 5, 3, 10, mode="sideways")
