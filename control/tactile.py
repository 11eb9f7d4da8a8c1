"""Tactile road following: steering from the history of classified terrains (§4.2.2-4.2.3).

The runtime steps a :class:`TactileController` once per classified gait cycle with the predicted
generic class T_1 (Eq. 4.2), and reads back the angular velocity θ̇ (Eq. 4.3)::

    θ̇ = k_p Σ_{i=1..N} s_i w_i / (η i)                                          (4.3)

over the history T_1 (newest) .. T_N (oldest). When a sample T enters the history its weight and
sign are set, and stay with it while it ages:

    w(T) = W_off if T is Off; W_b if T is Off_left or Off_right; w_on if T is On      (4.4)
    w_on = W_off if n_off >= N_off; W_b if n_b >= N_b and n_off < N_off; else 0        (4.6)
    s(T) = -1 if Off_left; +1 if Off_right; -s_prev if T is On and T_prev is not On;
           s_prev otherwise                                                         (4.8)

with 0 <= W_b <= W_off (4.5), s in {-1, +1} (4.7; + = counter-clockwise), n_off and n_b the numbers
of Off and of Off_left/Off_right samples in the history including the new sample (at most N), and
"prev" the sample that entered just before (the seed writes T_{i-1}, meaning the previous one in
time). The first sample's s_prev is ``initial_sign`` (+1): a direct On → Off transition carries no
side information and the seed's strategy cannot handle it (§4.2.3).

Units. The seed calls θ̇ "the angular velocity directly applicable to the gait controller" and
gives k_p = 0.5 without a unit; its gait was driven by a joystick (§5.2.2: "controlled manually by
the joystick"). hexroad reads θ̇ the same way: a turn command as a fraction of the gait's full
turn rate (``max_turn_deg`` per half cycle, 0.163 rad/s with the defaults), which the runtime
multiplies by that rate (:func:`turn_rate`). With the §5.2.1 constants |θ̇| <= k_p W_off H_N / η =
0.73 < 1: the law never asks for more than the gait can turn. Read as rad/s instead, one border
sample (k_p W_b / η = 0.125 rad/s) turns the next 2.6 s gait cycle by 18°
and by 54° over its stay in the history: measured, the robot then loops on the road instead of
realigning (docs/touch.md).

Until a first terrain is predicted (not enough gait cycles yet) the terrain is On and θ̇ = 0 (§5.4).
``update(None)`` (a cycle that was not classified) leaves the history unchanged.

For the fusion (§4.4.2): :meth:`TactileController.variance` is σ²_TC of Eq. 4.18 over the
contributions w_i s_i of the history; :meth:`TactileController.n_changes` is n_CH, the number of
i with T_i != T_{i+1}.

§4.2.3: the SVM is trained on straight steps, so while the turn rate exceeds
``turn_threshold_rad_s``, turning steps alternate with straight ones and only the straight ones are classified;
:class:`StepScheduler` makes that decision for whichever controller steers.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass

from control.escape import EscapeConfig
from control.params import param
from perception.terrain.classes import TerrainClass


@dataclass(frozen=True)
class TactileParams:
    """The control law's constants with their §5.2.1 defaults, units and bounds (settings section ``tactile``)."""

    history: int = param(10, "History length N [samples] (Eq. 4.3)", ge=1, le=1000)
    eta: float = param(2.0, "Ageing factor η [-] (Eq. 4.3)", gt=0, le=100)
    kp: float = param(
        0.5,
        "Proportional gain k_p [-] (Eq. 4.3); θ̇ is a fraction of the gait's full turn rate (control/tactile.py)",
        ge=0,
        le=10,
    )
    w_off: float = param(1.0, "Off-road weight W_off [-] (Eq. 4.4, 4.6)", ge=0, le=100)
    w_b: float = param(0.5, "Border weight W_b [-] (Eq. 4.4, 4.6; 0 <= W_b <= W_off, Eq. 4.5)", ge=0, le=100)
    n_off: int = param(5, "Off-road count N_off [samples] (Eq. 4.6)", ge=0, le=1000)
    n_b: int = param(4, "Border count N_b [samples] (Eq. 4.6)", ge=0, le=1000)
    turn_threshold_rad_s: float = param(
        0.04,
        "Turn rate above which turning steps alternate with straight, classified ones [rad/s] (§4.2.3)",
        ge=0,
        le=10,
    )
    escape_turn: float = param(
        1.0,
        "Turn while a border or Off is felt, a fraction of the gait's full turn rate; 0 = the seed's law alone [-] "
        "(hexroad's escape and realign, control/escape.py)",
        ge=0,
        le=1,
    )
    escape_max_deg: float = param(
        50.0,
        "Largest turn of one escape from the heading the border was felt at, then straight on [deg] "
        "(control/escape.py)",
        ge=0,
        le=180,
    )
    realign_baseline_m: float = param(
        10.0,
        "Shortest dead-reckoned distance between the two border crossings for their line to set the turn back; "
        "shorter: turn back realign_fraction of the escape. 10 = always the fraction (measured better, "
        "docs/touch.md) [m] (control/escape.py)",
        ge=0,
        le=10,
    )
    realign_fraction: float = param(
        0.6,
        "Part of the escape turn turned back when the road is felt again [-] (control/escape.py; 0.5 = mirror images, "
        "0.6 measured better: the return to On is felt late, docs/touch.md)",
        ge=0,
        le=1,
    )
    realign_max_deg: float = param(
        60.0, "Largest turn back along the border after an escape [deg] (control/escape.py)", ge=0, le=180
    )
    inset_m: float = param(
        0.53,
        "After turning back along a border, walk this far into the road (dead reckoning) before following it; "
        "0 = stay where the road was felt again [m] (control/escape.py)",
        ge=0,
        le=2,
    )
    inset_deg: float = param(
        30.0,
        "Heading into the road while walking the inset, from the border's direction [deg] (control/escape.py)",
        gt=0,
        le=60,
    )
    wrong_side_cycles: int = param(
        3,
        "After an escape has turned its full escape_max_deg, this many classified Off cycles in a row reverse its "
        "side (it turned into the verge); 0 = never [cycles] (control/escape.py)",
        ge=0,
        le=20,
    )
    guess_reverse_deg: float = param(
        25.0,
        "An escape begun on Off (no border side felt: its side a guess) reverses sooner: once turned this far "
        "[deg] (control/escape.py)",
        ge=0,
        le=180,
    )
    guess_reverse_cycles: int = param(
        1,
        "Classified Off cycles in a row after guess_reverse_deg that reverse a guessed side; 0 = the "
        "wrong_side_cycles rule alone [cycles] (control/escape.py)",
        ge=0,
        le=20,
    )
    persist_cycles: int = param(
        3,
        "After an escape has turned its full escape_max_deg, this many classified cycles in a row that are not On "
        "extend its turn by persist_deg; 0 = never [cycles] (control/escape.py)",
        ge=0,
        le=20,
    )
    persist_deg: float = param(
        15.0, "The extension of a persisting escape's turn [deg] (control/escape.py)", ge=0, le=90
    )
    persist_max_deg: float = param(
        90.0,
        "Largest turn of one escape with its extensions, from the heading the border was felt at [deg] "
        "(control/escape.py)",
        ge=0,
        le=180,
    )
    initial_sign: int = 1  # s before any sample (Eq. 4.8, fourth case, for the first sample); not a setting

    def __post_init__(self) -> None:
        if self.history < 1:
            raise ValueError("tactile: history N must be >= 1")
        if self.eta <= 0:
            raise ValueError("tactile: ageing factor η must be > 0")
        if not 0 <= self.w_b <= self.w_off:
            raise ValueError(f"tactile: need 0 <= W_b <= W_off (Eq. 4.5), got W_b={self.w_b}, W_off={self.w_off}")
        if self.initial_sign not in (-1, 1):
            raise ValueError("tactile: initial_sign must be -1 or +1 (Eq. 4.7)")

    def escape(self) -> EscapeConfig:
        """The escape-and-realign rule's constants (control/escape.py)."""
        return EscapeConfig(
            self.escape_turn,
            self.escape_max_deg,
            self.realign_baseline_m,
            self.realign_fraction,
            self.realign_max_deg,
            self.inset_m,
            self.inset_deg,
            self.wrong_side_cycles,
            self.guess_reverse_deg,
            self.guess_reverse_cycles,
            self.persist_cycles,
            self.persist_deg,
            self.persist_max_deg,
        )


@dataclass(frozen=True)
class TerrainSample:
    """One history entry: the terrain T_i with the weight w_i and sign s_i it entered with."""

    terrain: TerrainClass
    weight: float
    sign: int

    @property
    def contribution(self) -> float:
        """w_i s_i."""
        return self.weight * self.sign


class TactileController:
    """The terrain history and θ̇ of Eq. 4.3; see the module docstring."""

    def __init__(self, params: TactileParams | None = None) -> None:
        self.params = params or TactileParams()
        self._history: deque[TerrainSample] = deque(maxlen=self.params.history)  # [0] = T_1, newest
        self._action = 0.0
        self._samples = 0

    def reset(self) -> None:
        self._history.clear()
        self._action = 0.0

    @property
    def samples(self) -> int:
        """How many predictions have entered the history since it was made (a counter)."""
        return self._samples

    @property
    def history(self) -> tuple[TerrainSample, ...]:
        """T_1 (newest) .. T_N (oldest)."""
        return tuple(self._history)

    @property
    def terrain(self) -> TerrainClass:
        """The newest terrain T_1; On before the first prediction (§5.4)."""
        return self._history[0].terrain if self._history else TerrainClass.ON

    @property
    def action(self) -> float:
        """θ̇ of Eq. 4.3 [fraction of the gait's full turn rate] (+ = counter-clockwise)."""
        return self._action

    def update(self, terrain: TerrainClass | str | None) -> float:
        """Add the newly predicted terrain (None: no prediction this cycle) and return θ̇."""
        if terrain is None:
            return self._action
        t = TerrainClass(terrain)
        self._samples += 1
        p = self.params
        prev = self._history[0] if self._history else None
        s_prev = prev.sign if prev is not None else p.initial_sign
        # Eq. 4.8
        if t is TerrainClass.OFF_LEFT:
            sign = -1
        elif t is TerrainClass.OFF_RIGHT:
            sign = 1
        elif t is TerrainClass.ON and prev is not None and prev.terrain is not TerrainClass.ON:
            sign = -s_prev
        else:
            sign = s_prev
        # the new sample enters; the oldest leaves when the history is full (deque maxlen)
        self._history.appendleft(TerrainSample(t, 0.0, sign))
        # Eq. 4.4 / 4.6
        if t is TerrainClass.OFF:
            weight = p.w_off
        elif t in (TerrainClass.OFF_LEFT, TerrainClass.OFF_RIGHT):
            weight = p.w_b
        else:
            n_off = sum(1 for h in self._history if h.terrain is TerrainClass.OFF)
            n_b = sum(1 for h in self._history if h.terrain in (TerrainClass.OFF_LEFT, TerrainClass.OFF_RIGHT))
            weight = p.w_off if n_off >= p.n_off else p.w_b if n_b >= p.n_b else 0.0
        self._history[0] = TerrainSample(t, weight, sign)
        self._action = control_law(self._history, p.kp, p.eta)
        return self._action

    def variance(self) -> float:
        """σ²_TC (Eq. 4.18): population variance of w_i s_i over the history (0 when empty).

        N in Eq. 4.18 is the number of samples in the history (fewer than N before it fills).
        """
        x = [h.contribution for h in self._history]
        if not x:
            return 0.0
        mean = sum(x) / len(x)
        return sum((v - mean) ** 2 for v in x) / len(x)

    def n_changes(self) -> int:
        """n_CH (§4.4.2): the number of terrain changes T_i != T_{i+1} in the history."""
        h = self._history
        return sum(1 for a, b in zip(h, list(h)[1:]) if a.terrain is not b.terrain)

    def non_on_run(self) -> int:
        """How many of the newest samples in a row are not On (0 if T_1 is On or no sample)."""
        n = 0
        for h in self._history:
            if h.terrain is TerrainClass.ON:
                break
            n += 1
        return n


def turn_rate(action: float, full_turn_rad_s: float) -> float:
    """The turn rate [rad/s] the gait is given for θ̇ (a fraction of its full turn rate)."""
    return action * full_turn_rad_s


def control_law(history: Iterable[TerrainSample], kp: float, eta: float) -> float:
    """θ̇ = k_p Σ_i s_i w_i / (η i), i = 1 for the newest sample (Eq. 4.3)."""
    return kp * sum(h.sign * h.weight / (eta * i) for i, h in enumerate(history, start=1))


@dataclass(frozen=True)
class StepCommand:
    """What the next gait cycle does: its turn rate, and whether it is classified (§4.2.3)."""

    turn_rad_s: float
    classify: bool


class StepScheduler:
    """Alternation of turning and straight steps (§4.2.3).

    ``next(turn)`` for each new gait cycle: if |turn| <= threshold, the cycle turns by ``turn`` and
    is classified ("the terrain prediction is carried out for all steps"); above it, cycles
    alternate: a turning one (``turn``, not classified) after a classified one, then a straight
    one (0, classified), and so on. Only classified cycles go into the feature window.
    """

    def __init__(self, threshold_rad_s: float) -> None:
        if threshold_rad_s < 0:
            raise ValueError("step scheduler: threshold must be >= 0")
        self.threshold = threshold_rad_s
        self._last_turned = False

    def reset(self) -> None:
        self._last_turned = False

    def next(self, turn_rad_s: float) -> StepCommand:
        if abs(turn_rad_s) <= self.threshold:
            self._last_turned = False
            return StepCommand(turn_rad_s, True)
        if self._last_turned:
            self._last_turned = False
            return StepCommand(0.0, True)
        self._last_turned = True
        return StepCommand(turn_rad_s, False)
