"""Colour road recognition: Eq. 4.9 and the 64³ lookup table of §4.3.1."""

import cv2
import numpy as np
import pytest

from perception.vision import colour as col
from perception.vision.synthetic import render


def test_delta_e_hand_computed_and_hue_wraps():
    assert col.delta_e([10, 100, 100], [14, 92, 80]) == pytest.approx(np.sqrt(16 + 64 / 4 + 400 / 16))
    assert col.delta_e([178, 0, 0], [2, 0, 0]) == pytest.approx(4.0)  # short way round H in [0, 180)


def test_table_equals_brute_force_eq_4_9():
    learnt = np.array([[120, 110, 100], [40, 160, 30]], np.uint8)
    thr = 10.0
    table = col.learn(None, learnt, thr)
    cells = col._cell_hsv()
    lhsv = col._cell_hsv()[((learnt >> 2).astype(int) * [4096, 64, 1]).sum(axis=1)]
    d = np.min([col.delta_e(cells, c) for c in lhsv], axis=0)
    assert np.array_equal(table.reshape(-1), d < thr)
    assert 0 < table.sum() < table.size


@pytest.mark.parametrize("thr", [3.0, 12.0, 40.0])
def test_table_of_many_colours_equals_brute_force_with_hue_wrap(thr):
    # the candidate voxels of learn() must never drop a cell: wide S/V spreads, hues either side of 0/180
    rng = np.random.default_rng(int(thr))
    learnt = np.concatenate([rng.integers(0, 256, (40, 3)), [[250, 10, 40], [250, 40, 10]]]).astype(np.uint8)
    table = col.learn(None, learnt, thr)
    cells = col._cell_hsv()
    lhsv = cells[((learnt >> 2).astype(int) * [4096, 64, 1]).sum(axis=1)]
    d = np.min([col.delta_e(cells, c) for c in lhsv], axis=0)
    assert np.array_equal(table.reshape(-1), d < thr)


def test_learning_adds_and_autonomous_learning_resets():
    a = col.learn(None, np.array([[200, 50, 50]], np.uint8), 8)
    ab = col.learn(a, np.array([[50, 50, 200]], np.uint8), 8)
    assert ab[a].all() and ab.sum() > a.sum()  # cells are never set back to 0
    img = np.zeros((60, 60, 3), np.uint8)
    img[:] = (50, 50, 200)
    fresh = col.learn_bottom_centre(img, 8, 1 / 3, 1 / 6)
    assert not fresh[200 >> 2, 50 >> 2, 50 >> 2]  # the red of ``a`` is gone: the table was reset
    assert fresh[50 >> 2, 50 >> 2, 200 >> 2]


def test_mask_is_a_table_lookup_of_reduced_rgb():
    table = col.empty_table()
    table[10, 20, 30] = True
    img = np.array([[[40, 80, 120], [43, 83, 123], [44, 80, 120]]], np.uint8)
    assert col.colour_mask(img, table).tolist() == [[1, 1, 0]]


def test_colour_finds_the_lit_road_but_not_its_shadow():
    sc = render(320, 240, seed=4)
    table = col.learn_bottom_centre(sc.rgb, 12.0, 1 / 3, 1 / 6)
    m = col.colour_mask(sc.rgb, table).astype(bool)
    lit = sc.road & ~sc.shadow
    # the bottom-centre region of this scene is half in shadow, so both get learnt a bit; the verge never
    assert m[~sc.road].mean() < 0.05
    assert m[lit].mean() > 0.5


def test_autonomous_refresh_every_n_frames():
    red = np.full((30, 30, 3), (200, 30, 30), np.uint8)
    blue = np.full((30, 30, 3), (30, 30, 200), np.uint8)
    auto = col.AutonomousColour(8.0, every_n=2, width_frac=1 / 3, height_frac=1 / 6)
    assert auto(red).all()  # frame 0 learns red
    assert not auto(blue).any()  # frame 1: still the red table
    assert auto(blue).all()  # frame 2: relearnt from blue
    with pytest.raises(ValueError):
        col.AutonomousColour(8.0, every_n=0, width_frac=0.3, height_frac=0.2)


def test_hsv_convention_is_opencv_rgb():
    hsv = col._cell_hsv()[(63 << 12) | (0 << 6) | 0]  # pure red cell
    assert hsv[0] == 0.0 and hsv[1] > 250  # red has hue 0 in RGB order (it would be 120 if read as BGR)
    exp = cv2.cvtColor(np.array([[[254, 2, 2]]], np.uint8), cv2.COLOR_RGB2HSV)[0, 0]
    assert np.array_equal(hsv, exp)
