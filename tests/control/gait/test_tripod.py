"""The adaptive tripod gait as a state machine, driven by hand-made present readings (§2.2.2-2.2.3)."""

import numpy as np
import pytest

from control.gait.kinematics import LegGeometry
from control.gait.tripod import GaitParams, Stage, TripodGait, neutral_stance
from perception.records import FEMUR, PHASES, TRIPLE_A, TRIPLE_B, joint

PARAMS = GaitParams(
    body_height_m=0.09,
    stance_radius_m=0.15,
    lift_height_m=0.04,
    max_step_m=0.04,
    max_turn_deg=12.0,
    levelling_s=0.3,
    lift_s=0.12,
    forward_s=0.2,
    down_speed_m_s=0.06,
    max_down_m=0.06,
    e_threshold_scale=1.0,
    e_threshold_ticks=None,
    tick_hz=50.0,
    stand_s=1.0,
)
DT = 1.0 / PARAMS.tick_hz


class Driver:
    """Steps the gait with present = goal + a femur error per leg (a servo with no lag)."""

    def __init__(self, gait: TripodGait, stand_error: float = 4.0) -> None:
        self.gait = gait
        self.t = 0.0
        self.stand_error = stand_error
        self.femur_error = np.zeros(6)  # extra femur error per leg [ticks] while walking

    def present(self) -> dict[int, float]:
        goals = self.gait.goals
        out = {j: float(goals[j]) for j in self.gait.reads_needed()}
        for leg in range(6):
            j = joint(leg, FEMUR)
            e = self.stand_error if self.gait.stage is Stage.STAND else self.femur_error[leg]
            out[j] = goals[j] + e
        return out

    def step(self):
        self.t += DT
        return self.gait.step(self.t, self.present())

    def until_walking(self):
        for _ in range(int(10 * PARAMS.tick_hz)):
            if self.gait.stage is not Stage.STAND:
                return
            self.step()
        raise AssertionError("the gait did not start walking")


def test_stand_calibrates_e_threshold_as_the_mean_standing_femur_error_eq_2_19():
    d = Driver(TripodGait(PARAMS), stand_error=5.0)
    d.until_walking()
    assert d.gait.e_threshold == pytest.approx(5.0)
    assert np.allclose(d.gait.feet, neutral_stance(PARAMS))


def _one_cycle(d: Driver, on_d=None):
    samples = []
    while True:
        out = d.step()
        if on_d is not None:
            on_d(d, out)
        if out.sample is not None:
            samples.append(out.sample)
        if out.cycle is not None:
            return out.cycle, samples


def _touch_at_nominal_height(d: Driver, out=None) -> None:
    """Flat ground 2 mm above the nominal footholds: a lowering leg (D, D') there feels a femur error."""
    g = d.gait
    for leg in range(6):
        d.femur_error[leg] = 10.0 if g.phase in (3, 7) and g.feet[leg][2] < -0.09 + 0.002 else 0.0


def test_phase_order_in_the_emitted_samples():
    """BL, UP, F, D, BL', UP', F', D' (§2.2.3), each once per cycle, in that order."""
    d = Driver(TripodGait(PARAMS))
    d.gait.command(0.045, 0.0)
    d.until_walking()

    def touch(d, out):  # every lowering leg meets the ground 3 cm down
        g = d.gait
        for leg in range(6):
            d.femur_error[leg] = 10.0 if g.phase in (3, 7) and g.feet[leg][2] < -0.09 + 0.01 else 0.0

    for _ in range(3):
        cycle, _samples = _one_cycle(d, touch)
        phases = [s.phase for s in cycle.samples]
        runs = [p for i, p in enumerate(phases) if i == 0 or p != phases[i - 1]]
        assert [PHASES[p] for p in runs] == list(PHASES)
        t, _ph, err = cycle.arrays()
        assert err.shape == (len(cycle.samples), 6) and np.all(np.diff(t) > 0)
        assert cycle.speed_m_s == 0.045


def test_a_lowering_leg_stops_when_its_femur_error_passes_the_threshold():
    """Contact detection (Eq. 2.19): in D, a leg whose femur error rises by more than e_threshold
    over its in-air error stops there and is marked in contact; the others keep going down."""
    d = Driver(TripodGait(PARAMS), stand_error=4.0)
    d.gait.command(0.045, 0.0)
    d.until_walking()
    g = d.gait
    while g.phase != 3:  # into D of triple A
        d.step()
    first, later = TRIPLE_A[0], TRIPLE_A[1:]
    z_stop = None
    ticks_in_d = 0
    while g.phase == 3:
        ticks_in_d += 1
        # In the air the servo lags by 2 ticks (the baseline); LF touches after 8 ticks of lowering.
        d.femur_error[:] = 2.0
        if ticks_in_d > 8:
            d.femur_error[first] = 2.0 + 4.5  # passes e_threshold = 4 over the baseline
        if ticks_in_d > 8 and z_stop is None:
            z_before = g.feet[first][2]
        out = d.step()
        if g.contact[first] and z_stop is None:
            z_stop = g.feet[first][2]
            assert ticks_in_d == 9  # the very tick the error passed
            assert z_stop == pytest.approx(z_before)  # it stops where it is
            assert not any(g.contact[leg] for leg in later)
        if z_stop is not None and g.phase == 3:
            assert g.feet[first][2] == z_stop
        if out.sample is not None and g.phase == 3:
            assert out.sample.contact[first] == (z_stop is not None)
    # The other two found no ground: they went down to the deepest reach (a hole) and stood there.
    assert z_stop is not None and z_stop > -0.09
    assert g.phase == 4 and g.contact.all()


def test_an_error_at_the_threshold_does_not_stop_the_leg():
    d = Driver(TripodGait(PARAMS), stand_error=4.0)
    d.gait.command(0.045, 0.0)
    d.until_walking()
    g = d.gait
    while g.phase != 3:
        d.step()
    z = []
    while g.phase == 3:
        d.femur_error[:] = 3.9  # a constant lag, never more than e_threshold above the baseline
        d.step()
        z.append(g.feet[TRIPLE_A[0]][2])
    assert min(z) == pytest.approx(-PARAMS.body_height_m - PARAMS.max_down_m, abs=PARAMS.down_speed_m_s * DT + 1e-9)


def test_the_second_half_moves_triple_b():
    d = Driver(TripodGait(PARAMS))
    d.gait.command(0.045, 0.0)
    d.until_walking()
    g = d.gait
    lifted: dict[str, set[int]] = {}
    while g.cycle_index == 0:
        z0 = g.feet[:, 2].copy()
        d.step()
        if g.phase is not None:
            for leg in np.flatnonzero(g.feet[:, 2] > z0 + 1e-6):
                lifted.setdefault(PHASES[g.phase], set()).add(int(leg))
    assert lifted["UP"] == set(TRIPLE_A) and lifted["UP'"] == set(TRIPLE_B)


def test_straight_walking_stays_within_reach_and_turning_is_scaled_not_refused():
    """No straight stride target is out of reach (the stance of neutral_stance), and a sharp turn
    has its step and yaw scaled down rather than hitting the joint limits."""
    for turn in (0.0, 0.1, -0.1):
        d = Driver(TripodGait(PARAMS))
        d.gait.command(0.045, turn)
        d.until_walking()

        ticks = 0
        for _ in range(4):
            ticks += len(_one_cycle(d, _touch_at_nominal_height)[1])
        first = d.gait.unreachable
        for _ in range(4):
            _one_cycle(d, _touch_at_nominal_height)
        assert d.gait.unreachable == first, (turn, first, d.gait.unreachable)  # none in the steady state
        if turn == 0.0:
            assert first == 0
        else:  # the lift-off point of a turn's first cycles is not yet the steady-state one
            assert first <= 0.025 * ticks, (turn, first, ticks)


def test_neutral_stance_keeps_the_stride_reachable_with_the_foot_lifted():
    geo = LegGeometry()
    feet = neutral_stance(PARAMS, geo)
    base = geo.neutral_feet(PARAMS.stance_radius_m, PARAMS.body_height_m)
    assert np.allclose(feet[[1, 4]], base[[1, 4]])  # middle legs as they were
    assert np.all(feet[[0, 3], 0] > base[[0, 3], 0]) and np.all(feet[[2, 5], 0] < base[[2, 5], 0])
    a, up = PARAMS.max_step_m, np.array([0, 0, PARAMS.lift_height_m])
    for leg in range(6):
        for f in (-7 / 6, 0, 1.5):
            geo.leg_ik(leg, feet[leg] + up + [f * a, 0, 0])  # raises if unreachable


def test_limits_are_the_largest_step_and_yaw_per_nominal_half_cycle():
    T = PARAMS.levelling_s + PARAMS.lift_s + PARAMS.forward_s + PARAMS.lift_height_m / PARAMS.down_speed_m_s
    v, w = PARAMS.limits()
    assert PARAMS.half_cycle_s == pytest.approx(T)
    assert (v, w) == pytest.approx((4 / 3 * PARAMS.max_step_m / T, np.deg2rad(PARAMS.max_turn_deg) / T))
    assert GaitParams().limits()[1] == pytest.approx(0.163, abs=1e-3)  # the full turn rate of control/tactile.py


@pytest.mark.parametrize("speed", [0.001, 0.02, 0.035])
def test_the_body_walks_the_commanded_speed(speed):
    """In steady straight walking a planted foot slides back by the body's advance, v·T_half a half
    cycle: the step is a = ¾ v T_half and the body advances 4a/3 (re-centring 5a/6 + a/2), with no
    drift of its own (BL re-centres on the neutral stance's centroid, 4 mm behind the body's axis)."""
    d = Driver(TripodGait(PARAMS))
    d.gait.command(speed, 0.0)
    d.until_walking()

    for _ in range(3):  # reach the steady state
        _one_cycle(d, _touch_at_nominal_height)
    ends: dict[int | None, np.ndarray] = {}
    phase, feet = d.gait.phase, d.gait.feet.copy()
    while len(ends) < 2:
        out = d.step()
        _touch_at_nominal_height(d, out)
        if (phase, d.gait.phase) == (7, None) or ((phase, d.gait.phase) == (3, 4) and 7 in ends):
            ends.setdefault(phase, feet)  # the end of a half B, then of the half A after it
        phase, feet = d.gait.phase, d.gait.feet.copy()
    slide = ends[3][list(TRIPLE_B), 0] - ends[7][list(TRIPLE_B), 0]  # over half A, where triple B stands
    assert slide == pytest.approx(-speed * PARAMS.half_cycle_s, abs=1e-4)
