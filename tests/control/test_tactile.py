"""Eq. 4.3-4.8 on hand-computed histories (defaults of §5.2.1), σ²_TC (Eq. 4.18), n_CH, §4.2.3."""

from fractions import Fraction as F

import pytest

from control.tactile import StepScheduler, TactileController, TactileParams, turn_rate
from perception.terrain.classes import TerrainClass as T

ON, OFF, L, R = T.ON, T.OFF, T.OFF_LEFT, T.OFF_RIGHT


def run(seq, **kw):
    c = TactileController(TactileParams(**kw))
    for t in seq:
        c.update(t)
    return c


def law(contribs, kp=F(1, 2), eta=2):
    """Eq. 4.3 by hand over w_i s_i, newest first."""
    return float(kp * sum(F(x) / (eta * i) for i, x in enumerate(contribs, start=1)))


def test_no_data_is_on_and_no_action():
    c = TactileController()
    assert c.terrain is ON and c.action == 0.0 and c.history == ()
    assert c.update(None) == 0.0 and c.history == ()
    assert c.variance() == 0.0 and c.n_changes() == 0


def test_border_then_on_flips_sign_and_weights_by_eq_4_6():
    # oldest first: On On L L L L On On
    c = run([ON, ON, L, L, L, L])
    assert [(h.terrain, h.weight, h.sign) for h in c.history] == [(L, 0.5, -1)] * 4 + [(ON, 0.0, 1)] * 2
    assert c.action == pytest.approx(law([F(-1, 2)] * 4))  # = -0.2604: clockwise, away from the left verge
    assert c.action == pytest.approx(-0.25 * 0.5 * (1 + 1 / 2 + 1 / 3 + 1 / 4))
    c.update(ON)  # Eq. 4.8 third case: On after a border -> -s_prev = +1; Eq. 4.6: n_b = 4 >= N_b -> W_b
    assert (c.history[0].weight, c.history[0].sign) == (0.5, 1)
    c.update(ON)  # fourth case: s_prev = +1 kept; still n_b = 4
    assert (c.history[0].weight, c.history[0].sign) == (0.5, 1)
    x: list[F] = [F(1, 2), F(1, 2), F(-1, 2), F(-1, 2), F(-1, 2), F(-1, 2), F(0), F(0)]
    assert c.action == pytest.approx(law(x))
    assert c.action == pytest.approx(0.06875)
    # Eq. 4.18: population variance of w_i s_i over the 8 samples
    mean = sum(x) / 8
    assert c.variance() == pytest.approx(float(sum((v - mean) ** 2 for v in x) / 8))
    assert c.variance() == pytest.approx(0.171875)
    assert c.n_changes() == 2


def test_too_few_border_samples_give_on_weight_zero():
    c = run([L, L, L, ON])  # n_b = 3 < N_b = 4 -> w_on = 0, sign still flipped
    assert (c.history[0].weight, c.history[0].sign) == (0.0, 1)
    assert c.action == pytest.approx(law([0, F(-1, 2), F(-1, 2), F(-1, 2)]))


def test_right_border_positive_and_off_keeps_previous_sign():
    c = run([R, OFF, OFF])
    assert [(h.weight, h.sign) for h in c.history] == [(1.0, 1), (1.0, 1), (0.5, 1)]
    assert c.action == pytest.approx(law([1, 1, F(1, 2)]))
    c = run([L, OFF])
    assert (c.history[0].weight, c.history[0].sign) == (1.0, -1)


def test_mostly_off_gives_w_off_even_with_many_borders():
    # n_off = 5 >= N_off and n_b = 4 >= N_b: Eq. 4.6 first case wins
    c = run([L, L, L, L, OFF, OFF, OFF, OFF, OFF, ON])
    assert len(c.history) == 10
    assert (c.history[0].weight, c.history[0].sign) == (1.0, 1)  # Off had -1 (after L), On flips
    # n_off = 4: falls to the border case
    c = run([L, L, L, L, OFF, OFF, OFF, OFF, ON])
    assert c.history[0].weight == 0.5
    # neither
    c = run([L, L, L, OFF, OFF, OFF, OFF, ON])
    assert c.history[0].weight == 0.0


def test_history_is_capped_at_n_and_counts_only_what_is_in_it():
    c = run([OFF] * 5 + [ON] * 6, history=10)  # 11 samples: the first Off has left
    assert len(c.history) == 10
    # the On entering 6th after the Offs: n_off = 4 < 5 in the capped history -> 0
    assert c.history[0].weight == 0.0
    assert [h.weight for h in c.history[:6]] == [0.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    c = run([OFF] * 5 + [ON] * 6, history=20)
    assert c.history[0].weight == 1.0


def test_parameters_enter_the_law():
    c = run([R, R], kp=2.0, eta=1.0, w_b=0.25)
    assert c.action == pytest.approx(2.0 * (0.25 / 1 + 0.25 / 2))
    with pytest.raises(ValueError, match=r"Eq. 4.5"):
        TactileParams(w_b=2.0, w_off=1.0)


def test_initial_sign_for_direct_on_to_off():
    assert run([ON, OFF]).action == pytest.approx(0.25)
    assert run([ON, OFF], initial_sign=-1).action == pytest.approx(-0.25)


def test_non_on_run_and_strings():
    c = run(["On", "Off_right", "Off_right"])
    assert c.terrain is R and c.non_on_run() == 2
    c.update("On")
    assert c.non_on_run() == 0
    with pytest.raises(ValueError):
        c.update("grass")


def test_the_largest_action_stays_within_the_gaits_full_turn():
    # θ̇ is a fraction of the gait's full turn rate: with the §5.2.1 constants a history of ten Off
    # samples gives the largest |θ̇| = k_p W_off H_10 / η = 0.5 · 2.9290 / 2 = 0.7322 < 1
    c = run([R] + [OFF] * 10)
    assert c.action == pytest.approx(0.5 * sum(1 / i for i in range(1, 11)) / 2) and c.action < 1
    full = 0.1627  # rad/s: 12° per 1.287 s half cycle, the gait's defaults
    assert turn_rate(c.action, full) == pytest.approx(0.7322 * full, rel=1e-4)
    assert turn_rate(-0.125, full) == pytest.approx(-0.0203, abs=1e-4)  # one left-border sample


def test_step_scheduler_alternates_above_threshold():
    s = StepScheduler(0.15)
    got = [(c.turn_rad_s, c.classify) for c in map(s.next, [0.1, 0.3, 0.3, 0.3, 0.3, -0.1, 0.2])]
    assert got == [(0.1, True), (0.3, False), (0.0, True), (0.3, False), (0.0, True), (-0.1, True), (0.2, False)]


def test_settings_defaults_match_params():
    from server.config.settings import Settings

    p = Settings().tactile.params()
    assert (p.history, p.eta, p.kp, p.w_off, p.w_b, p.n_off, p.n_b) == (10, 2.0, 0.5, 1.0, 0.5, 5, 4)
