"""Blind tactile road following in the closed loop (§4.2.2, Fig. 5.4): the robot heads 20° into a
verge of park-straight, feels the border on the right side, turns away from it, and when it is back
On, the counter-action turns it back toward the road's direction — with the seed's law (Eq. 4.6/4.8),
which may leave it 15° off, and with hexroad's default escape and realign (control/escape.py), which
realigns it within 10°. About 20 s of wall time each."""

import pytest

from server.config.settings import Settings
from server.experiments.follow import follow

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("escape_turn", [0.0, 1.0], ids=["seed-law", "escape-and-realign"])
@pytest.mark.parametrize("heading_deg, border, away", [(20.0, "Off_left", -1), (-20.0, "Off_right", 1)])
def test_blind_robot_returns_to_the_road_and_realigns(heading_deg, border, away, escape_turn):
    settings = Settings()
    settings.tactile.escape_turn = escape_turn
    result, _ = follow(
        "tactile", world="park-straight", seconds=200, start=(0.0, 0.0, heading_deg), seed=7, settings=settings
    )
    cycles = result["cycles"]
    predicted = [c["predicted"] for c in cycles if c["predicted"] not in (None, "On")]
    assert predicted and predicted[0] == border, predicted[:5]  # the side is felt (Eq. 4.8)
    errors = [c["heading_error_deg"] for c in cycles]
    extreme = min(errors) if away < 0 else max(errors)
    assert away * extreme > 10  # it turned away past the road's direction ...
    assert result["on_road_fraction"] > 0.7
    if escape_turn == 0.0:
        # ... and the seed's counter-action turns it back, but not all the way: from -20° it came back
        # from +51° to +15° (the gait walking its command, 041ef33; +43° to +7° before), and on that
        # heading it crossed the road to the left verge by the end of the 200 s: so the default realigns.
        assert abs(extreme - result["final_heading_error_deg"]) > 25
        return
    assert abs(result["final_heading_error_deg"]) < 10  # ... and the realign brought it back
    assert result["ended_on_road"]
