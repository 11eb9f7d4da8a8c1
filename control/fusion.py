"""Fusion of the visual and tactile controllers: a two-state switch (§4.4.1-4.4.3, Fig. 4.5).

Exactly one controller steers. The switch starts in ``visual`` and

* visual → tactile when **either** criterion asks to disable vision:

  1. image quality (Eq. 4.17) below the low hysteresis threshold: ``q < quality_low`` (§4.4.1);
  2. the terrain criterion (§4.4.2): the newest terrain is not On, σ²_TC (Eq. 4.18) < its
     threshold, n_CH < its threshold, and the tactile action is large enough,
     ``|θ̇_tactile| >= action_threshold``; and (hexroad's addition, see below) the last
     ``confirm_cycles`` predictions are all not On;

* tactile → visual only when the image quality is above the high threshold **and** the terrain is
  On: ``q > quality_high and T_1 == On`` (§4.4.3; in Fig. 5.13 vision returns "not at the moment
  the image quality raised, but rather until the On terrain has been reported"); and (hexroad's
  addition) when vision itself led the robot off — the terrain criterion fired while the image
  was good — only after ``retrust_cycles`` classified On cycles in a row under touch, doubled each
  time vision leads it off again, until vision has steered ``forgive_cycles`` classified cycles on
  the road. A vision that takes a road-coloured verge for road keeps its high image quality, and
  without this rule the switch hands the robot back to it at the first On, to be led off again.
  ``retrust_cycles = 0`` is the seed's hand-back. With ``wait_for_realign`` (off by default:
  measured no better, docs/fusion.md) not while touch is still escaping or turning back along the
  border.

The thresholds are the seed's, with values the seed does not give chosen here:

* quality 0.3 / 0.5: Fig. 4.4 rates an acceptable image 0.71 and a dark one 0.22;
* σ²_TC < 0.3: a history whose contributions w_i s_i share one sign has σ²_TC <= W_off²/4 = 0.25
  (half Off, half On), so every consistent history passes, while histories mixing strong
  contributions of opposite signs (an Off steered left next to an Off steered right, the
  seed's "radical impact") reach up to W_off² = 1 and are refused;
* n_CH < 4: one excursion to a border and back (On → Off_right → On) makes 2 changes, a second
  one within the history 4: frequent altering between terrains is refused;
* |θ̇| >= 0.15 (θ̇ of Eq. 4.3, a fraction of the gait's full turn rate): one border sample alone
  gives k_p W_b / η = 0.125 and is not enough, two in a row give 0.19;
* ``confirm_cycles`` = 2: a single Off sample gives k_p W_off / η = 0.25 with σ²_TC and
  n_CH indistinguishable from the first sample of a real excursion, so no criterion of the seed
  can tell a lone misclassified cycle (the seed's §5.4 lab run, "two misclassified samples …
  filtered") from a real one at that moment; requiring two non-On predictions in a row does, at the
  cost of one gait cycle of delay. ``confirm_cycles = 1`` gives the seed's criteria alone.

Call :meth:`FusionSwitch.update` whenever the quality or the terrain changes (camera rate or
gait-cycle rate; the switch has no notion of time), with anything that has the
:class:`TerrainIndicators` members — a ``control.tactile.TactileController``.

Runtime recipe, per gait cycle::

    turn = visual_turn if switch.active is VISUAL else turn_rate(tactile.action, full_turn_rad_s)
    cmd = scheduler.next(turn)  # §4.2.3
    ... walk the cycle with cmd.turn_rad_s ...
    if cmd.classify: window.push(cycle_features(cycle))
    tactile.update(model.predict_one(window.combined()) if cmd.classify and window.ready else None)
    decision = switch.update(quality, tactile)
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Protocol

from control.params import param
from perception.terrain.classes import TerrainClass


class ActiveController(StrEnum):
    """Who steers now: the switch's state."""

    VISUAL = "visual"
    TACTILE = "tactile"


class Controller(StrEnum):
    """What autonomous mode steers with: one controller alone, or the switch between them (fused)."""

    VISUAL = "visual"
    TACTILE = "tactile"
    FUSED = "fused"


class TerrainIndicators(Protocol):
    """What the switch reads from the tactile side (control.tactile.TactileController has it)."""

    @property
    def terrain(self) -> TerrainClass: ...

    @property
    def action(self) -> float: ...

    def variance(self) -> float: ...

    def n_changes(self) -> int: ...

    def non_on_run(self) -> int: ...

    @property
    def samples(self) -> int: ...


@dataclass(frozen=True)
class FusionParams:
    """Switch thresholds with their defaults, units and bounds (settings section ``fusion``; see above)."""

    quality_low: float = param(
        0.3, "Image quality below which vision is disabled [-] (Eq. 4.17, §4.4.1 hysteresis low)", ge=0, le=1
    )
    quality_high: float = param(
        0.5, "Image quality above which vision may steer again, with terrain On [-] (§4.4.1, 4.4.3)", ge=0, le=1
    )
    variance_threshold: float = param(
        0.3, "σ²_TC of w_i s_i must be below this for the terrain criterion [-] (Eq. 4.18)", ge=0, le=100
    )
    changes_threshold: int = param(
        4, "Terrain changes n_CH in the history must be below this [changes] (§4.4.2)", ge=1, le=1000
    )
    action_threshold: float = param(
        0.15, "Tactile action |θ̇| must reach this for the terrain criterion [-] (Eq. 4.3, §4.4.2)", ge=0, le=10
    )
    confirm_cycles: int = param(
        2,
        "Newest predictions in a row that must be not On; 1 = the seed's criteria alone [cycles] (§5.4)",
        ge=1,
        le=100,
    )

    retrust_cycles: int = param(
        4,
        "After vision has led the robot onto the verge (terrain criterion, good image): classified On cycles in a "
        "row under touch before it may steer again, doubled each time it does so again; 0 = the seed's hand-back at "
        "the first On [cycles] (hexroad, §4.4.3)",
        ge=0,
        le=1000,
    )
    wait_for_realign: bool = param(
        False,
        "Hand back to vision only once touch has finished turning back along the border (control/escape.py; "
        "hexroad, measured no better: docs/fusion.md) [-]",
    )
    forgive_cycles: int = param(
        20,
        "Classified cycles vision steers on the road after which its past excursions are forgiven [cycles] (hexroad)",
        ge=1,
        le=10000,
    )

    def __post_init__(self) -> None:
        if not 0 <= self.quality_low <= self.quality_high <= 1:
            raise ValueError(
                f"fusion: need 0 <= quality_low <= quality_high <= 1, got {self.quality_low}, {self.quality_high}"
            )
        if self.confirm_cycles < 1:
            raise ValueError("fusion: confirm_cycles must be >= 1")


@dataclass(frozen=True)
class FusionDecision:
    active: ActiveController
    switched: bool  # this update changed the active controller
    reason: str  # why the controller is (or became) the active one
    quality_low: bool  # criterion (1) asks to disable vision
    terrain_criterion: bool  # criterion (2) asks to disable vision


class FusionSwitch:
    """The state machine of Fig. 4.5; see the module docstring."""

    def __init__(self, params: FusionParams | None = None) -> None:
        self.params = params or FusionParams()
        self.reset()

    def reset(self) -> None:
        self.active = ActiveController.VISUAL
        self.required = 0  # classified On cycles in a row touch must walk before vision may steer again
        self.on_streak = 0  # classified On cycles in a row (while touch steers) / on the road (vision)
        self._seen = -1  # the tactile sample counter last looked at

    def _count(self, tactile: TerrainIndicators) -> None:
        """Count the new classified cycle, if there is one, into the On streak; forgive vision."""
        n = tactile.samples
        if n == self._seen:
            return
        self._seen = n
        on = TerrainClass(tactile.terrain) is TerrainClass.ON
        self.on_streak = self.on_streak + 1 if on else 0
        if self.active is ActiveController.VISUAL and self.on_streak >= self.params.forgive_cycles:
            self.required = 0

    def terrain_criterion(self, tactile: TerrainIndicators) -> tuple[bool, str]:
        """(fires, explanation) of §4.4.2."""
        p = self.params
        terrain = TerrainClass(tactile.terrain)
        var, nch, act, run = tactile.variance(), tactile.n_changes(), tactile.action, tactile.non_on_run()
        why = (
            f"terrain {terrain.value}, σ²_TC {var:.3f} (< {p.variance_threshold}), n_CH {nch} "
            f"(< {p.changes_threshold}), |θ̇| {abs(act):.3f} (>= {p.action_threshold}), "
            f"{run} non-On in a row (>= {p.confirm_cycles})"
        )
        fires = (
            terrain is not TerrainClass.ON
            and var < p.variance_threshold
            and nch < p.changes_threshold
            and abs(act) >= p.action_threshold
            and run >= p.confirm_cycles
        )
        return fires, why

    def update(self, quality: float, tactile: TerrainIndicators, manoeuvring: bool = False) -> FusionDecision:
        """One step with the current image quality q in [0, 1] (Eq. 4.17) and terrain indicators;
        ``manoeuvring``: touch is escaping or turning back along a border (``wait_for_realign``)."""
        p = self.params
        q = float(quality) if quality == quality else 0.0  # NaN (no frame) counts as 0
        q_low = q < p.quality_low
        t_fires, t_why = self.terrain_criterion(tactile)
        self._count(tactile)
        before = self.active
        if self.active is ActiveController.VISUAL:
            if q_low or t_fires:
                self.active = ActiveController.TACTILE
                self.on_streak = 0
                if q_low:
                    reason = f"image quality {q:.2f} < {p.quality_low}"
                else:  # vision led the robot off with a good image: trust it less (retrust_cycles)
                    self.required = min(2 * self.required, 1000) if self.required else p.retrust_cycles
                    reason = t_why
            else:
                reason = "vision kept"
        else:
            on = TerrainClass(tactile.terrain) is TerrainClass.ON
            trusted = self.on_streak >= self.required
            settled = not (manoeuvring and p.wait_for_realign)
            if q > p.quality_high and on and trusted and settled:
                self.active = ActiveController.VISUAL
                self.on_streak = 0
                reason = f"image quality {q:.2f} > {p.quality_high} and terrain On"
            else:
                reason = (
                    f"tactile kept: image quality {q:.2f} (needs > {p.quality_high}), "
                    f"terrain {TerrainClass(tactile.terrain).value} (needs On)"
                    + ("" if trusted else f", {self.on_streak} of {self.required} On cycles since vision led off")
                    + ("" if settled else ", touch still turning back along the border")
                )
        return FusionDecision(self.active, self.active is not before, reason, q_low, t_fires)
