"""The switch of §4.4.1-4.4.3 on hand-made sequences of image quality and terrain."""

import pytest

from control.fusion import ActiveController, FusionParams, FusionSwitch
from control.tactile import TactileController
from perception.terrain.classes import TerrainClass as T

V, TC = ActiveController.VISUAL, ActiveController.TACTILE
ON, OFF, L, R = T.ON, T.OFF, T.OFF_LEFT, T.OFF_RIGHT


def drive(steps, params=None):
    """steps: (quality, terrain or None); returns the active controller after each."""
    sw, tac = FusionSwitch(params), TactileController()
    out = []
    for q, t in steps:
        tac.update(t)
        out.append(sw.update(q, tac).active)
    return out


def test_starts_visual_and_stays_on_road_with_good_images():
    assert FusionSwitch().active is V
    assert drive([(0.8, None)] * 3 + [(0.8, ON)] * 5) == [V] * 8


def test_quality_hysteresis():
    q = [0.8, 0.4, 0.3, 0.29, 0.4, 0.5, 0.51, 0.4, 0.3, 0.2]
    want = [V, V, V, TC, TC, TC, V, V, V, TC]  # strict: < 0.3 off, > 0.5 back
    assert drive([(x, ON) for x in q]) == want


def test_quality_back_needs_terrain_on():
    # lid on, robot walks into the right verge blind, lid off: vision only back when On again
    steps = [(0.8, ON), (0.0, ON), (0.0, R), (0.9, R), (0.9, R), (0.9, ON)]
    assert drive(steps) == [V, TC, TC, TC, TC, V]


def test_nan_quality_counts_as_no_image():
    assert drive([(float("nan"), None)]) == [TC]


SEED_HAND_BACK = FusionParams(retrust_cycles=0)


def test_false_positive_terrain_criterion_hands_over_and_back():
    # vision good but leads onto the verge (seed Fig. 5.12): On x5, Off, Off -> tactile; On -> visual
    steps = [(0.8, ON)] * 5 + [(0.8, OFF), (0.8, OFF), (0.8, OFF), (0.8, ON)]
    assert drive(steps, SEED_HAND_BACK) == [V] * 6 + [TC, TC, V]


def test_a_vision_that_led_off_steers_again_after_retrust_cycles_doubled_each_time():
    led_off = [(0.8, ON)] * 5 + [(0.8, OFF)] * 3
    back_on = [(0.8, ON)] * 9
    out = drive(led_off + back_on + [(0.8, OFF)] * 3 + back_on)
    assert out[:8] == [V] * 6 + [TC, TC]
    assert out[8:17] == [TC] * 3 + [V] * 6  # the 4th On cycle in a row: vision again
    assert out[17:20] == [V, TC, TC]  # led off again
    assert out[20:29] == [TC] * 7 + [V] * 2  # now 8 On cycles first


def test_a_bad_image_costs_vision_no_trust_and_good_steering_earns_it_back():
    dark = [(0.1, ON)] * 3 + [(0.9, ON)]
    assert drive(dark)[-1] is V  # back at the first On with a good image: vision did not lead off
    sw, tac = FusionSwitch(FusionParams(retrust_cycles=4, forgive_cycles=5)), TactileController()
    for q, t in [(0.8, ON)] * 2 + [(0.8, OFF)] * 3 + [(0.8, ON)] * 4:
        tac.update(t)
        sw.update(q, tac)
    assert sw.active is V and sw.required == 4
    for _ in range(5):
        tac.update(ON)
        sw.update(0.8, tac)
    assert sw.required == 0  # five cycles on the road under vision: forgiven
    for _ in range(3):
        sw.update(0.8, tac)  # camera-rate updates without a new cycle count nothing
    assert sw.on_streak == 5


def test_lone_misclassified_cycle_is_filtered():
    # §5.4 lab run: after leaving Off_right, misclassified samples must not take vision away
    # (the real border episode itself hands over after two Off_right, and back on the first On)
    steps = [(0.8, t) for t in [ON, R, R, R, R, ON, ON, ON, L, ON, ON, OFF, ON, ON]]
    assert drive(steps, SEED_HAND_BACK) == [V, V, TC, TC, TC] + [V] * 9
    # the same with the seed's criteria alone lets the lone Off_left through: it is the
    # confirmation (hexroad's addition) that filters it here, the other criteria pass it
    seed_only = FusionParams(confirm_cycles=1, retrust_cycles=0)
    out = drive(steps, seed_only)
    assert out[8] is TC


def test_lone_border_sample_filtered_by_action_threshold():
    sw, tac = FusionSwitch(FusionParams(confirm_cycles=1)), TactileController()
    for t in [ON, ON, L]:
        tac.update(t)
    assert abs(tac.action) == pytest.approx(0.125)  # k_p W_b / η < 0.15
    fires, _ = sw.terrain_criterion(tac)
    assert not fires and sw.update(0.8, tac).active is V


def test_frequent_changes_filtered_by_n_ch():
    sw, tac = FusionSwitch(FusionParams(confirm_cycles=1)), TactileController()
    for t in [L, ON, R, ON, R, R]:
        tac.update(t)
    assert tac.n_changes() == 4 and abs(tac.action) >= 0.15 and tac.variance() < 0.3
    assert sw.update(0.8, tac).active is V
    tac.update(R)  # the oldest L leaves only later; still 4 changes
    assert sw.update(0.8, tac).active is V


def test_contradicting_history_filtered_by_variance():
    sw, tac = FusionSwitch(), TactileController()
    for t in [L, OFF, OFF, R, OFF, OFF]:  # Offs steered right (-1) then left (+1)
        tac.update(t)
    assert [h.contribution for h in tac.history] == [1, 1, 0.5, -1, -1, -0.5]
    assert tac.variance() == pytest.approx(0.75)
    assert tac.n_changes() == 3 and tac.non_on_run() == 6 and abs(tac.action) >= 0.15
    d = sw.update(0.8, tac)
    assert d.active is V and not d.terrain_criterion
    sw2 = FusionSwitch(FusionParams(variance_threshold=0.8))
    assert sw2.update(0.8, tac).active is TC


def test_decision_reports_switch_and_reason():
    sw, tac = FusionSwitch(), TactileController()
    d = sw.update(0.1, tac)
    assert d.switched and d.quality_low and "0.10 < 0.3" in d.reason
    d = sw.update(0.1, tac)
    assert not d.switched and d.active is TC
    d = sw.update(0.9, tac)
    assert d.switched and d.active is V and "terrain On" in d.reason


def test_params_validated_and_from_settings():
    with pytest.raises(ValueError, match="quality_low"):
        FusionParams(quality_low=0.6, quality_high=0.5)
    from server.config.settings import Settings

    p = Settings().fusion.params()
    assert p == FusionParams()


def test_no_hand_back_while_touch_turns_back_along_the_border():
    # lens covered, the robot walks into the left verge, the lens clears while touch turns back:
    # vision waits until the manoeuvre is over (wait_for_realign), then takes over at once
    sw, tac = FusionSwitch(FusionParams(wait_for_realign=True)), TactileController()
    steps = [(0.8, ON, False), (0.0, ON, False), (0.0, L, True), (0.9, ON, True), (0.9, None, True), (0.9, ON, False)]
    out = []
    for q, t, busy in steps:
        tac.update(t)
        out.append(sw.update(q, tac, manoeuvring=busy).active)
    assert out == [V, TC, TC, TC, TC, V]
    sw2, tac2 = FusionSwitch(FusionParams(wait_for_realign=False)), TactileController()
    for q, t in [(0.8, ON), (0.0, ON), (0.0, L)]:
        tac2.update(t)
        sw2.update(q, tac2, manoeuvring=True)
    tac2.update(ON)
    assert sw2.update(0.9, tac2, manoeuvring=True).active is V  # the seed's hand-back: at the first On


def test_the_reason_says_touch_is_still_turning_back():
    sw, tac = FusionSwitch(FusionParams(wait_for_realign=True)), TactileController()
    tac.update(ON)
    sw.update(0.0, tac)
    tac.update(ON)
    d = sw.update(0.9, tac, manoeuvring=True)
    assert d.active is TC and "still turning back along the border" in d.reason
