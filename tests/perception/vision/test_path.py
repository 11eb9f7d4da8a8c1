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


def test_nearest_start_finds_a_road_beside_the_robot():
    # astride the right border: the road is the left third of the image, the middle is verge
    m = band(x0=0, x1=100)
    assert not find_path(m, 5, 3, 20).found  # Alg. 4.4 from the middle: no path, the robot would stop
    p = find_path(m, 5, 3, 20, start="nearest")
    assert p.found and p.length_rows == 120
    assert p.centers[0] == pytest.approx((0 + 99) / 2)  # the run 0..99 (no gap to its left: border 0)
    assert p.offset > 0.3  # the road is to the left: turn left


def test_nearest_start_keeps_the_middle_when_it_is_road_and_picks_the_nearer_run():
    assert find_path(band(), 5, 3, 20, start="nearest").centers[0] == find_path(band(), 5, 3, 20).centers[0]
    m = band(x0=0, x1=60)
    m[:, 200:300] = 1  # two runs: 0..59 (101 px from the middle) and 200..299 (40 px from it)
    p = find_path(m, 5, 3, 20, start="nearest")
    assert p.centers[0] == pytest.approx((200 + 299) / 2)
    m2 = band(x0=0, x1=60)
    m2[:, 200:210] = 1  # the nearer run is narrower than w_min: the other one
    assert find_path(m2, 5, 3, 20, start="nearest").centers[0] == pytest.approx((0 + 59) / 2)
    with pytest.raises(ValueError, match="start"):
        find_path(m, 5, 3, 20, start="left")


def test_mean_offset_averages_the_rows():
    # a road leaning left as it goes up: bottom rows centred at the middle, the top ones left of it
    m = np.zeros((240, 320), np.uint8)
    for y in range(120, 240):
        c = 160 - (240 - y)  # 1 px left per row up
        m[y, c - 50 : c + 50] = 1
    p = find_path(m, 5, 3, 20)
    assert p.offset > p.mean_offset > 0  # the last row is the furthest left, the mean half of it
    assert p.mean_offset == pytest.approx((160 - np.mean(p.centers)) / 160)


def test_search_top_looks_further_ahead_toward_the_horizon():
    # 100 x 100: the bottom 50 rows road from edge to edge, rows 30-49 road at x 0..59 only (the road
    # turns left beyond the middle row). Alg. 4.4 (top 0.5) stops at row 50: the centre 49.5, no
    # turn; searching to row 30 (top 0.3) ends on the far rows' run 0..59: centre 29.5.
    m = np.zeros((100, 100), np.uint8)
    m[50:, :] = 1
    m[30:50, :60] = 1
    seed = find_path(m, 3, 3, 5)
    assert (seed.searched_rows, seed.length_rows, seed.center_px) == (50, 50, 49.5)
    ahead = find_path(m, 3, 3, 5, top=0.3)
    assert (ahead.searched_rows, ahead.length_rows, ahead.center_px) == (70, 70, 29.5)
    assert ahead.offset == pytest.approx((50 - 29.5) / 50)
    with pytest.raises(ValueError, match="top"):
        find_path(m, 3, 3, 5, top=1.0)
