"""Escape and realign (control/escape.py): hand-computed cases."""

from __future__ import annotations

import math

import pytest

from control.escape import BorderEscape, EscapeConfig, EscapeState
from control.tactile import TactileParams

CFG = EscapeConfig(
    escape_turn=1.0, escape_max_deg=180.0, realign_baseline_m=0.15, realign_fraction=0.5, realign_max_deg=60.0
)


def test_off_switches_the_rules_off_and_the_seed_law_steers() -> None:
    e = BorderEscape(EscapeConfig(0.0, 50.0, 10.0, 0.5, 60.0))
    e.update("Off_left")
    assert e.action(0.125, 0.16) == 0.125


def test_escape_turns_away_at_the_escape_rate_on_the_side_of_eq_4_8() -> None:
    e = BorderEscape(CFG)
    e.update("Off_left")
    assert e.state is EscapeState.ESCAPE
    assert e.action(-0.125, 0.16) == -1.0  # left legs off: clockwise at the full rate
    e.update("Off_right")
    assert e.action(0.3, 0.16) == 1.0
    e.update("Off")  # no side information: the previous side stays (Eq. 4.8)
    assert e.action(0.0, 0.16) == 1.0


def test_dead_reckoning_uses_the_midpoint_heading() -> None:
    e = BorderEscape(CFG)
    e.moved(0.1, 0.5, 1.0)
    assert (e.x, e.y, e.heading) == pytest.approx((0.1 * math.cos(0.25), 0.1 * math.sin(0.25), 0.5))


def test_realign_turns_along_the_line_between_the_crossings() -> None:
    # Heading 0.5 rad toward the verge. Classified On at A = (0, 0); one straight cycle of 0.1 m:
    # B = (0.1 cos .5, 0.1 sin .5) = (0.08776, 0.04794) feels the border; two cycles turning -0.5 rad
    # each (midpoint headings .25 and -.25) reach C = B + (0.19378, 0) on the road again. The border
    # was crossed at mid(A, B) = (0.04388, 0.02397) and at mid(B, C) = (0.18465, 0.04794): it runs
    # at atan2(0.02397, 0.14077) = 0.16866 rad; the heading is -0.5 rad, so 0.66866 rad are owed
    # (the crossings are 0.1428 m apart: over a 0.1 m baseline).
    e = BorderEscape(EscapeConfig(1.0, 180.0, 0.1, 0.5, 60.0))
    e.heading = 0.5
    e.update("On")
    e.moved(0.1, 0.0, 1.0)
    e.update("Off_left")
    e.moved(0.1, -0.5, 1.0)
    e.moved(0.1, -0.5, 1.0)
    assert e.escaped == pytest.approx(-1.0)
    e.update("On")
    assert e.state is EscapeState.REALIGN
    assert e.owed == pytest.approx(0.66866, abs=1e-5)
    assert e.action(0.0, 0.25) == pytest.approx(1.0)  # one cycle at the full 0.25 rad/s turns 0.25 rad only
    assert e.action(0.0, 1.0) == pytest.approx(0.66866, abs=1e-5)  # the last part: just what is owed
    e.moved(0.1, 0.25, 1.0)
    assert e.owed == pytest.approx(0.41866, abs=1e-5)
    e.moved(0.1, 0.5, 1.0)
    assert e.state in (EscapeState.ROAD,)
    assert e.action(0.2, 0.25) == 0.0  # on the road the history's old border samples do not steer


def test_a_short_excursion_turns_back_a_fraction_of_the_escape() -> None:
    e = BorderEscape(CFG)
    e.update("Off_right")
    e.moved(0.05, 0.4, 1.0)  # 5 cm: below the 15 cm baseline
    e.update("On")
    assert e.owed == pytest.approx(-0.2)


def test_the_realign_turn_is_clamped() -> None:
    e = BorderEscape(EscapeConfig(1.0, 180.0, 10.0, 1.0, 30.0))
    e.update("Off_right")
    e.moved(0.01, 2.0, 1.0)
    e.update("On")
    assert e.owed == pytest.approx(-math.radians(30))


def test_vision_steering_clears_what_is_owed_but_not_a_running_escape() -> None:
    e = BorderEscape(CFG)
    e.update("Off_right")
    e.clear()
    assert e.state is EscapeState.ESCAPE
    e.moved(0.05, 0.4, 1.0)
    e.update("On")
    e.clear()
    assert (e.state, e.owed) == (EscapeState.ROAD, 0.0)


def test_the_settings_defaults_give_the_rule_and_zero_gives_the_seed() -> None:
    assert TactileParams().escape().escape_turn == 1.0
    assert TactileParams(escape_turn=0.0).escape() == EscapeConfig(
        0.0, 50.0, 10.0, 0.6, 60.0, 0.53, 30.0, 3, 25.0, 1, 3, 15.0, 90.0
    )


def test_one_escape_turns_at_most_escape_max_then_walks_out_straight() -> None:
    e = BorderEscape(EscapeConfig(1.0, 45.0, 0.15, 0.5, 60.0))
    e.update("Off_right")
    full = math.radians(30)  # 30 deg a cycle at the full rate (dt 1 s)
    e.moved(0.1, full, 1.0)
    assert e.action(0.0, full) == pytest.approx(0.5)  # 15 deg of room left: half a cycle's turn
    e.moved(0.1, full / 2, 1.0)
    assert e.action(0.0, full) == 0.0


def test_off_after_a_short_return_keeps_the_side_of_the_border_not_the_flipped_sign() -> None:
    # Off_left (turn clockwise), On for a cycle (Eq. 4.8 flips s_1 to +1), then Off: still clockwise
    e = BorderEscape(CFG)
    e.update("Off_left")
    e.moved(0.1, -0.3, 1.0)
    e.update("On")
    e.update("Off")
    assert e.action(0.0, 0.16) == -1.0


def test_manoeuvring_while_escaping_or_realigning_only_with_the_rules_on():
    from control.escape import BorderEscape, EscapeConfig

    on = BorderEscape(EscapeConfig(1.0, 50.0, 10.0, 0.6, 60.0))
    off = BorderEscape(EscapeConfig(0.0, 50.0, 10.0, 0.6, 60.0))
    for e in (on, off):
        assert not e.manoeuvring
        e.after_cycle(0.04, 0.0, 2.6, "Off_left")
    assert on.manoeuvring and not off.manoeuvring  # the seed's law has no manoeuvre to wait for
    on.after_cycle(0.04, -0.16, 2.6, "On")  # back on the road: turning back along the border
    assert on.manoeuvring


def test_the_inset_walks_into_the_road_then_turns_along_the_border() -> None:
    # Off_left: escape clockwise by 0.4 rad; back On after 5 cm (short): turn back half of it,
    # +0.2 rad, less the inset heading of 30° toward the road (clockwise): -0.3236 rad owed. Then
    # 0.1 m / sin 30° = 0.2 m straight on, then the 30° back along the border.
    e = BorderEscape(EscapeConfig(1.0, 180.0, 0.15, 0.5, 60.0, inset_m=0.1, inset_deg=30.0))
    e.update("Off_left")
    e.moved(0.05, -0.4, 1.0)
    e.update("On")
    assert e.state in (EscapeState.REALIGN,)
    assert e.owed == pytest.approx(0.2 - math.pi / 6)
    e.moved(0.05, e.owed, 1.0)
    assert e.state in (EscapeState.INSET,) and e.inset_left == pytest.approx(0.2)
    assert e.action(0.3, 0.16) == 0.0 and e.manoeuvring  # straight into the road
    e.moved(0.1, 0.0, 1.0)
    assert e.state in (EscapeState.INSET,) and e.inset_left == pytest.approx(0.1)
    e.moved(0.1, 0.0, 1.0)
    assert e.state in (EscapeState.REALIGN,) and e.owed == pytest.approx(math.pi / 6)
    assert e.action(0.0, 1.0) == pytest.approx(math.pi / 6)
    e.moved(0.1, math.pi / 6, 1.0)
    assert e.state in (EscapeState.ROAD,)
    assert e.heading == pytest.approx(-0.2)  # the escape's -0.4 less half of it turned back: along the border


def test_a_border_felt_during_the_inset_starts_a_new_escape_and_vision_clears_the_inset() -> None:
    cfg = EscapeConfig(1.0, 180.0, 0.15, 0.5, 60.0, inset_m=0.3, inset_deg=20.0)
    e = BorderEscape(cfg)
    e.update("Off_right")
    e.moved(0.05, 0.4, 1.0)
    e.update("On")
    e.moved(0.05, e.owed, 1.0)
    assert e.state in (EscapeState.INSET,)
    e.update("Off_left")  # the other border: the road is narrower than the inset
    assert e.state in (EscapeState.ESCAPE,) and e.action(0.0, 0.16) == -1.0
    e2 = BorderEscape(cfg)
    e2.update("Off_right")
    e2.moved(0.05, 0.4, 1.0)
    e2.update("On")
    e2.moved(0.05, e2.owed, 1.0)
    e2.clear()  # vision steers: nothing owed, no inset
    assert (e2.state, e2.inset_left, e2.inset_turn) == (EscapeState.ROAD, 0.0, 0.0)


def _turned_fully_the_wrong_way(n: int) -> BorderEscape:
    # Off_right (the verge is on the left, felt as the right): counter-clockwise by its full 50°
    e = BorderEscape(EscapeConfig(1.0, 50.0, 10.0, 0.5, 60.0, wrong_side_cycles=n))
    e.update("Off_right")
    e.moved(0.1, math.radians(50), 1.0)
    return e


def test_off_after_the_full_escape_turn_reverses_its_side_once() -> None:
    e = _turned_fully_the_wrong_way(3)
    assert e.action(0.0, math.radians(30)) == 0.0  # turned its full angle: straight on
    e.update("Off")
    e.update("Off")
    assert e.action(0.0, math.radians(30)) == 0.0 and e.side == 1
    e.update("Off")  # the third Off in a row: deeper into the verge, the wrong way
    assert e.side == -1 and e.reversed
    # back through the entry heading to 50° on the other side: 100° of room, clockwise
    assert e._room() == pytest.approx(math.radians(100))
    assert e.action(0.0, math.radians(30)) == -1.0
    e.update("Off_right")  # the side that was wrong is not trusted again this escape
    assert e.side == -1
    for _ in range(4):
        e.moved(0.1, -math.radians(25), 1.0)
    assert e.heading == pytest.approx(math.radians(-50)) and e.action(0.0, math.radians(30)) == 0.0
    for _ in range(5):
        e.update("Off")
    assert e.side == -1  # once an escape
    e.update("On")  # back: half the net escape (-50°) turned back, counter-clockwise
    assert e.owed == pytest.approx(math.radians(25))


def test_off_before_the_full_turn_or_broken_by_a_border_does_not_reverse() -> None:
    e = BorderEscape(EscapeConfig(1.0, 50.0, 10.0, 0.5, 60.0, wrong_side_cycles=2))
    e.update("Off_right")
    e.moved(0.1, math.radians(30), 1.0)  # 20° short of the full turn
    e.update("Off")
    e.update("Off")
    assert e.side == 1
    e.moved(0.1, math.radians(20), 1.0)
    e.update("Off")
    e.update("Off_right")  # astride the verge again: the count starts over
    e.update("Off")
    assert e.side == 1 and not e.reversed
    e.update("Off")
    assert e.side == -1
    never = _turned_fully_the_wrong_way(0)
    for _ in range(10):
        never.update("Off")
    assert never.side == 1  # 0 = the rule off


def test_an_escape_that_interrupts_the_turn_back_carries_what_was_still_owed() -> None:
    # Off_left, 0.5 rad clockwise away; back on the road the realign owes +0.25 (half of it) and the
    # inset 30 deg (0.5236 rad) into the road, walks 1 m and then owes +0.5236 back along the border.
    e = BorderEscape(EscapeConfig(1.0, 180.0, 10.0, 0.5, 60.0, inset_m=0.5, inset_deg=30.0))
    e.update("Off_left")
    e.moved(0.1, -0.5, 1.0)
    e.update("On")
    assert e.owed == pytest.approx(0.25 - 0.5236, abs=1e-4) and e.inset_turn == pytest.approx(0.5236, abs=1e-4)
    e.moved(0.1, e.owed, 1.0)
    assert e.state is EscapeState.INSET
    e.moved(0.1, 0.0, 1.0)
    e.update("Off_left")  # the border again, 0.1 m into the inset: the 0.5236 back is still owed
    e.moved(0.1, -0.4, 1.0)
    e.update("On")  # half the new escape back, plus what the inset owed, then the inset again
    assert e.owed == pytest.approx(0.5236 + 0.2 - 0.5236, abs=1e-4)
    assert e.inset_turn == pytest.approx(0.5236, abs=1e-4)
    e.moved(0.1, e.owed, 1.0)
    e.moved(1.0, 0.0, 1.0)  # the inset walked
    e.moved(0.1, e.owed, 1.0)  # and turned back along the border
    assert EscapeState(e.state) is EscapeState.ROAD  # (mypy narrowed e.state to INSET above)
    assert e.heading == pytest.approx(-0.5 + 0.25 - 0.4 + 0.2, abs=1e-4)  # half of each escape turned back


def _guessing(cycles: int) -> BorderEscape:
    return BorderEscape(EscapeConfig(1.0, 50.0, 10.0, 0.5, 60.0, wrong_side_cycles=3, guess_reverse_cycles=cycles))


def test_an_escape_begun_on_off_reverses_its_guessed_side_after_guess_reverse_deg() -> None:
    e = _guessing(1)
    e.update("Off")  # no side felt: +1 (counter-clockwise) is a guess
    assert e.side == 1 and e.guessed
    e.moved(0.1, math.radians(20), 1.0)
    e.update("Off")  # 20° < 25°: not yet
    assert e.side == 1 and not e.reversed
    e.moved(0.1, math.radians(5), 1.0)
    e.update("Off")  # turned 25° and still Off: the guess was wrong
    assert e.side == -1 and e.reversed
    assert e._room() == pytest.approx(math.radians(75))  # back through the entry heading to 50° clockwise
    assert e.action(0.0, math.radians(30)) == -1.0
    e.update("Off_right")  # reversed once: no side felt since is trusted
    assert e.side == -1


def test_a_side_felt_makes_the_guess_a_fact_and_a_side_felt_first_is_never_a_guess() -> None:
    e = _guessing(1)
    e.update("Off")
    e.update("Off_right")  # the verge's side is felt: the full-turn rule (3 Off after 50°) applies
    assert not e.guessed and e.side == 1
    e.moved(0.1, math.radians(30), 1.0)
    e.update("Off")
    e.update("Off")
    assert e.side == 1 and not e.reversed
    felt = _guessing(1)
    felt.update("Off_right")
    felt.moved(0.1, math.radians(30), 1.0)
    felt.update("Off")
    assert felt.side == 1 and not felt.guessed
    off = _guessing(0)  # 0 = the rule off
    off.update("Off")
    off.moved(0.1, math.radians(30), 1.0)
    off.update("Off")
    off.update("Off")
    assert off.side == 1 and not off.reversed


def _persisting(cycles: int = 3) -> BorderEscape:
    return BorderEscape(EscapeConfig(1.0, 50.0, 10.0, 0.5, 60.0, wrong_side_cycles=3, persist_cycles=cycles))


def test_an_escape_still_astride_after_its_full_turn_turns_further_up_to_persist_max_deg() -> None:
    e = _persisting()
    e.update("Off_left")  # clockwise
    e.moved(0.1, -math.radians(50), 1.0)  # the full 50°
    assert e.action(-0.125, math.radians(30)) == 0.0  # turned away far enough: straight on
    e.update("Off_left")
    e.update("Off_left")
    assert e.action(0.0, math.radians(30)) == 0.0  # two cycles astride: not yet
    e.update("Off_left")  # the third: 15° more
    assert e._room() == pytest.approx(math.radians(15))
    assert e.action(0.0, math.radians(30)) == pytest.approx(-0.5)  # 15° of a 30° cycle, clockwise
    e.moved(0.1, -math.radians(15), 1.0)
    for _ in range(3):
        e.update("Off_left")
    assert e.side == -1 and e._room() == pytest.approx(math.radians(15))
    e.moved(0.1, -math.radians(15), 1.0)
    for _ in range(6):
        e.update("Off_left")
    assert e._room() == pytest.approx(math.radians(10))  # capped: 50 + 40 = 90° from the entry heading
    e.update("On")
    assert e.owed == pytest.approx(0.5 * math.radians(80))  # the realign turns back half the 80° turned


def test_persist_counts_only_cycles_after_the_full_turn_and_zero_switches_it_off() -> None:
    e = _persisting()
    e.update("Off_right")
    e.moved(0.1, math.radians(30), 1.0)  # 30° of 50°
    for _ in range(4):
        e.update("Off_right")
    assert e._room() == pytest.approx(math.radians(20))  # not full yet: no extension
    off = _persisting(0)
    off.update("Off_right")
    off.moved(0.1, math.radians(50), 1.0)
    for _ in range(6):
        off.update("Off_right")
    assert off._room() == pytest.approx(0.0) and off.action(0.0, 0.5) == 0.0


def test_after_a_reversal_off_cycles_extend_the_reversed_escape() -> None:
    e = _persisting()
    e.update("Off_left")
    e.moved(0.1, -math.radians(50), 1.0)
    for _ in range(3):
        e.update("Off")  # deep in the verge after the full turn: the wrong-side rule reverses, not persist
    assert e.reversed and e.side == 1 and e._room() == pytest.approx(math.radians(100))
    e.moved(0.1, math.radians(100), 1.0)  # back through the entry heading to 50° counter-clockwise
    for _ in range(3):
        e.update("Off")  # still off: reversed once, so the turn grows instead
    assert e.side == 1 and e._room() == pytest.approx(math.radians(15))
