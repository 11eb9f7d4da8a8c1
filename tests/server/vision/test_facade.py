"""The service's vision: colour relearns its table every vision.colour_refresh_frames of a stream (§4.3.1)."""

import numpy as np

from server.config.settings import Settings
from server.vision.facade import Vision


def test_colour_stream_relearns_only_every_refresh_frames():
    s = Settings()
    s.vision.colour_refresh_frames = 3
    vis = Vision(s.vision, s.quality, theta_deg=150.0)
    red = np.zeros((48, 64, 3), np.uint8)
    red[..., 0] = 200
    blue = np.zeros_like(red)
    blue[..., 2] = 200
    road = [vis.process(img, "colour").mask.mean() for img in (red, blue, blue, blue, red)]
    # frame 0 learns red; frames 1, 2 keep its table (blue is no road); frame 3 relearns from blue
    assert road == [1.0, 0.0, 0.0, 1.0, 0.0]
    assert vis.mask(blue, "colour").mean() == 1.0  # one image on its own learns from itself


def test_one_image_on_its_own_is_not_judged_by_the_stream_memory():
    s = Settings()
    vis = Vision(s.vision, s.quality, theta_deg=158.0)
    rng = np.random.default_rng(0)
    grey = np.clip(rng.normal(120, 3, (120, 160, 3)), 0, 255).astype(np.uint8)
    green = np.clip(rng.normal((60, 140, 50), 3, (120, 160, 3)), 0, 255).astype(np.uint8)
    vis.process(grey)  # a stream's first frame: the road is grey
    assert vis.process(green).mask.mean() < 0.05  # the stream: green is not the road it remembers
    assert vis.mask(green, "intrinsic").mean() > 0.95  # one image on its own: what is in front is road
