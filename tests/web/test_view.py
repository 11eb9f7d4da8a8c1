"""The 3D view's follow-the-robot camera and the camera overlay's margins, as pure functions."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from fake_runtime import FakeRuntime

from web.camera_view import draw_camera
from web.scene import chase_camera, follow


def test_chase_camera_is_behind_the_robot_looking_ahead():
    (px, py, pz), (lx, ly, lz) = chase_camera((2.0, 1.0, math.pi / 2))  # heading +y
    assert py < 1.0 < ly and pz > lz == 0.0
    assert lx == pytest.approx(2.0) and px == pytest.approx(2.5)  # a little to the left (-x is right of +y)


def test_follow_carries_the_chosen_view_along():
    pos, look = follow((0.0, -1.5, 0.9), (0.6, 0.0, 0.0), (0.25, -0.1))
    assert pos == pytest.approx((0.25, -1.6, 0.9)) and look == pytest.approx((0.85, -0.1, 0.0))
    # the view's direction and distance stay
    before = np.subtract((0.6, 0.0, 0.0), (0.0, -1.5, 0.9))
    assert np.subtract(look, pos) == pytest.approx(before)


def test_the_overlay_text_keeps_clear_of_the_edges():
    """Issue 17: the label's first character was clipped (drawn 6 px from the rounded corner)."""
    rt = FakeRuntime()
    rt.step(0.02, camera=True)
    snap = rt.snapshot()
    assert snap.frame is not None
    black = replace(snap.frame, rgb=np.zeros_like(snap.frame.rgb))
    out = draw_camera(replace(snap, frame=black, vision=None, faults=()))
    assert out is not None
    h, w = out.shape[:2]
    top = out[: h // 3]  # the label; the steering arrow is at the bottom centre
    ys, xs = np.nonzero(top.max(axis=2) > 128)
    assert xs.size > 0, "no label drawn"
    assert xs.min() >= 10 and ys.min() >= 10, (xs.min(), ys.min())
    assert xs.max() < w - 10
