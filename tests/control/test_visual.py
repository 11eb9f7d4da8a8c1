"""Steering from the path: ω = c_ω · offset, v = c_v · length (Alg. 4.4 lines 50-52)."""

import math
from dataclasses import dataclass

import numpy as np
import pytest

from control.visual import steering
from perception.vision.path import find_path


@dataclass
class P:
    offset: float
    length: float
    mean_offset: float = 0.0


def test_gains_times_normalised_offset_and_length():
    assert steering(P(0.5, 0.25), c_omega=0.4, c_v=0.08) == pytest.approx((0.2, 0.02))
    assert steering(P(-1.0, 1.0), 0.4, 0.08) == pytest.approx((-0.4, 0.08))


def test_no_path_or_nan_stops():
    assert steering(P(0.3, 0.0), 0.4, 0.08) == (0.0, 0.0)
    assert steering(P(math.nan, 0.5), 0.4, 0.08) == (0.0, 0.0)
    assert steering(P(0.2, math.inf), 0.4, 0.08) == (0.0, 0.0)


def test_from_a_real_path_search():
    m = np.zeros((100, 200), np.uint8)
    m[:, 30:130] = 1  # road left of the middle (but under it: Alg. 4.4 starts there), the whole searched height
    path = find_path(m, 5, 3, 10)
    w, v = steering(path, 0.5, 0.05)
    assert path.center_px == pytest.approx(79.5)
    assert w == pytest.approx(0.5 * (100 - 79.5) / 100)  # left: positive, counter-clockwise
    assert v == pytest.approx(0.05)


def test_aim_mean_steers_on_the_mean_offset():
    assert steering(P(0.5, 1.0, mean_offset=-0.2), 0.4, 0.08, aim="mean") == pytest.approx((-0.08, 0.08))
    assert steering(P(0.5, 1.0, mean_offset=-0.2), 0.4, 0.08, aim="last") == pytest.approx((0.2, 0.08))
    with pytest.raises(ValueError, match="aim"):
        steering(P(0.5, 1.0), 0.4, 0.08, aim="first")
