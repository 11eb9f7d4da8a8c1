"""Both methods on the shared real road photographs (skipped when ../shared/data/roads is absent)."""

import numpy as np
import pytest

from server.vision.photos import evaluate, find_roads_dir

# evaluate() over the whole data set once: under xdist the module stays on one worker.
pytestmark = [pytest.mark.realdata, pytest.mark.xdist_group("realdata")]

ROADS = find_roads_dir()


@pytest.fixture(scope="module")
def rows():
    if ROADS is None:
        pytest.skip("no ../shared/data/roads (set HEXROAD_ROADS_DIR)")
    return evaluate(ROADS)


def mean(rows, method, shadowed):
    return float(np.mean([r[method] for r in rows if r["has_path"] and r["shadowed"] == shadowed]))


def test_both_methods_find_roads(rows):
    assert mean(rows, "intrinsic", False) > 0.5
    assert mean(rows, "colour", False) > 0.5


def test_theta_per_camera_is_away_from_the_quantisation_angles(rows):
    # the dithered calibration must not land on the 8-bit artefacts at 60° / 120° on the sharp cameras
    thetas = {r["source"]: r["theta_deg"] for r in rows}
    assert thetas["umich_curly"] not in (60.0, 120.0)


def test_intrinsic_beats_colour_on_shadowed_images(rows):
    # issue 3, must reach: on the shadowed photographs the intrinsic mask beats the colour mask
    assert mean(rows, "intrinsic", True) > mean(rows, "colour", True)


def test_intrinsic_not_worse_on_the_sunny_shadowed_sidewalks(rows):
    # the UMich campus frames: strong tree / person shadows across concrete and asphalt
    umich = [r for r in rows if r["source"] == "umich_curly" and r["has_path"]]
    assert np.mean([r["intrinsic"] for r in umich]) > np.mean([r["colour"] for r in umich])
