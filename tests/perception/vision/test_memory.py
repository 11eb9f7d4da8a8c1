"""The remembered road band (perception/vision/memory.py): hand-computed cases."""

import numpy as np
import pytest

from perception.vision.memory import MemoryParams, RoadMemory
from perception.vision.pipeline import IntrinsicDetector, IntrinsicParams, threshold_roi


def test_first_region_initialises_then_road_like_regions_are_learnt():
    mem = RoadMemory(MemoryParams(rate=0.5, gate=0.5, widen=2.0))
    mu, half = mem.band(np.array([10.0]), np.array([1.0]), 4.0)
    assert mu[0] == 10 and half[0] == 4  # its own band: 10 ± 4·1
    # 11 is inside half of the band (|11 - 10| = 1 <= 0.5 · 4): road, its own band, learnt at rate 0.5
    mu, half = mem.band(np.array([11.0]), np.array([1.0]), 4.0)
    assert mu[0] == 11 and half[0] == 4 and mem.rejected == 0
    assert mem.m is not None and mem.m[0] == pytest.approx(10.5)
    # law of total variance: s² = 1, mean of μ² = (100 + 121)/2 = 110.5, m² = 110.25 -> v = 1.25
    assert mem.variance()[0] == pytest.approx(1.25)


def test_a_region_unlike_the_road_is_thresholded_with_the_memory():
    mem = RoadMemory(MemoryParams(rate=0.5, gate=0.5, widen=2.0))
    mem.band(np.array([10.0, 0.0]), np.array([1.0, 1.0]), 4.0)
    # the second feature's mean is 3 away: beyond 0.5 · 4 · 1 = 2 -> grass, not road
    mu, half = mem.band(np.array([10.0, 3.0]), np.array([1.0, 1.0]), 4.0)
    assert mu.tolist() == [10.0, 0.0] and half.tolist() == [4.0, 4.0] and mem.rejected == 1
    # half road, half verge: the mean is fine but the spread 2.5 > 2 · 1
    mu, half = mem.band(np.array([10.0, 0.5]), np.array([1.0, 2.5]), 4.0)
    assert mu.tolist() == [10.0, 0.0] and mem.rejected == 2
    assert mem.m is not None and mem.m.tolist() == [10.0, 0.0]  # neither was learnt


def test_detector_with_memory_keeps_the_road_when_the_robot_faces_the_verge():
    road, verge = 0.2, 0.8
    first = np.full((120, 160), verge, np.float32)
    first[:, 40:120] = road  # the road in front of the robot (the bottom-centre region is 53..107)
    on_verge = np.full((120, 160), verge, np.float32)
    on_verge[:, 0:40] = road  # turned toward the verge: the road is at the left edge only
    with_memory = IntrinsicDetector(IntrinsicParams(theta_deg=0.0, mask_model="seed", memory=MemoryParams()))
    for im in (first, on_verge):
        noisy = im + np.random.default_rng(0).normal(0, 0.01, im.shape).astype(np.float32)
        mask = with_memory.mask_of(noisy)
    assert mask[:, :40].mean() > 0.95 and mask[:, 60:].mean() < 0.05  # the road, not the verge
    # without: the region in front is verge, so the verge is "road"
    plain = threshold_roi(
        on_verge + np.random.default_rng(0).normal(0, 0.01, on_verge.shape).astype(np.float32), 1 / 3, 1 / 6, 0.05
    )
    assert plain[:, 60:].mean() > 0.95 and plain[:, :40].mean() < 0.05
