"""Escape and realign: hexroad's blind steering at a border (beyond the seed's §4.2; docs/touch.md).

The seed's law (Eq. 4.3-4.8, control.tactile) turns away from a border gently: one border sample
gives k_p W_b / η = 0.125 of the gait's full turn, and the turn grows only as border samples pile
up in the history. Measured on the seed's lid run, the blind robot then spends 15-19 gait cycles
astride the verge, and overshoots by ~45° before the counter-action of Eq. 4.6/4.8 brings it back.

Escape and realign steers on the same predictions, with two rules:

* **escape** — while the newest terrain T_1 is not On, turn away at ``escape_turn`` (a fraction of
  the gait's full turn rate, as θ̇ of Eq. 4.3) in the direction s_1 of Eq. 4.8 (Off_left: clockwise,
  Off_right: counter-clockwise; Off keeps the side of the last border felt — not Eq. 4.8's s_1,
  which the return to On flips for the seed's counter-action — and +1 before any), by at most ``escape_max_deg`` from
  the heading at which the border was felt, then straight on until the road is felt again (the
  classification lags a cycle or more: turning on until then overshoots by one turn per lagging
  cycle);
* **realign** — when T_1 is On again, turn back until the heading is along the border. Its
  direction comes from dead reckoning of the commanded motion (speed and turn rate of every gait
  cycle): the border was crossed between the last classified cycle on the road and the first one
  that felt it (p_in, their midpoint), and again between the last one that felt it and the first
  one back on the road (p_out), so the border runs along p_out - p_in. When the two points are
  closer than ``realign_baseline_m`` that direction is noise, and the robot turns back
  ``realign_fraction`` of the angle it turned while escaping instead (the seed's counter-action
  of Eq. 4.8, s = -s_prev on the return to On, in angle rather than weight). The realign turn is
  at most ``realign_max_deg``;
* **inset** — realigned along the border, the robot still walks astride it or just inside: a road
  that curves toward that side, or a heading a few degrees off, brings it back onto the verge
  within a few cycles. With ``inset_m > 0`` the turn back is short of the border's direction by
  ``inset_deg`` (toward the road), the robot walks ``inset_m / sin(inset_deg)`` on that heading —
  ``inset_m`` into the road, by dead reckoning — and then turns the ``inset_deg`` along the border.
  Touch knows nothing of the road's width: ``inset_m`` is a fraction of the narrowest road's half
  width (0.75 m of a 1.5 m path);
* **interrupted** — a border felt again before the turn back of the last escape is done (a
  window of several cycles, the seed's 3, still holds border cycles on the first cycles back on the
  road, or the inset walks onto the verge) starts a new escape from a heading that is not along the road: the turn back
  still owed then (the realign's rest and the inset's turn back along the border) is carried into
  the new escape's turn back, else the robot ends up that much off the road's direction (seen on
  lid, seed 4, with a model trained on today's gait: the inset's 30° lost, the robot walked across
  the road at 68° to the other verge);
* **wrong side** — the side of the first border predictions can be wrong (a verge that feels like
  the other one, or Off before any side was felt: +1). An escape turned the wrong way walks deeper
  into the verge, where every foot is off and T_1 is Off. With ``wrong_side_cycles > 0``, once the
  escape has turned its full ``escape_max_deg`` and then T_1 is Off for that many classified cycles
  in a row, the side is reversed (once an escape): the robot turns back through the heading the
  border was felt at, to ``escape_max_deg`` on the other side of it. An escape turned the right
  way but short of a steep approach stays astride the verge, feeling a border side, not Off (see
  persist);
* **persist** — an escape turned the right way but short of a steep approach, or walking along a
  raised verge that pushes it back, stays astride the verge, feeling a border side (or Off, its
  side already reversed) cycle after cycle while it walks straight: with ``persist_cycles > 0``,
  once it has turned its full angle and then ``persist_cycles`` classified cycles in a row are not
  On, the escape's limit grows by ``persist_deg``, up to ``persist_max_deg`` from the entry heading
  (the seed's law, too, turns harder as border samples pile up in its history, Eq. 4.3-4.6). The
  realign then turns back its ``realign_fraction`` of the larger escape. Measured on the
  false-positive scenario (docs/fusion.md);
* **guessed side** — an escape that begins on Off, with no border side felt, turns the side of the
  last border felt (or +1), a guess. With ``guess_reverse_cycles > 0`` its side is reversed sooner,
  once it has turned ``guess_reverse_deg`` and T_1 is still Off for that many classified cycles in a
  row; a border side felt on the way makes the side a fact again (the rule above applies). Measured
  on the false-positive scenario, where the first thing felt past the road-coloured gravel is Off
  (docs/fusion.md).

Where the classification is late (a cycle's lag, or the seed's 3-cycle window), p_in lies inside
the verge and p_out inside the road, so the estimated direction leans away from the verge: a bias to the safe side.
``escape_turn = 0`` switches the rules off: the seed's law steers alone.

Pure state machine: call :meth:`BorderEscape.moved` after every gait cycle with its commanded
motion, :meth:`BorderEscape.update` after every classified one with T_1, and read
:meth:`BorderEscape.action` for the next cycle's turn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

from perception.terrain.classes import TerrainClass


class EscapeState(StrEnum):
    ROAD = "road"  # on the road, nothing owed: straight on
    ESCAPE = "escape"  # a border (or Off) is felt: turning away
    REALIGN = "realign"  # back on the road: turning back along the border
    INSET = "inset"  # realigned: walking into the road, away from the border just felt


@dataclass(frozen=True)
class EscapeConfig:
    """The rule's constants (settings section ``tactile``, see control.tactile.TactileParams)."""

    escape_turn: float  # fraction of the full turn rate while a border is felt; 0 = off
    escape_max_deg: float  # the largest turn of one escape, from the heading the border was felt at
    realign_baseline_m: float
    realign_fraction: float
    realign_max_deg: float
    inset_m: float = 0.0  # how far into the road to walk after realigning [m]; 0 = not at all
    inset_deg: float = 30.0  # the heading into the road while doing so [deg]
    wrong_side_cycles: int = 0  # Off cycles after the full escape turn that reverse its side; 0 = never
    guess_reverse_deg: float = 25.0  # an escape begun on Off (its side a guess) may reverse once turned this far [deg]
    guess_reverse_cycles: int = 0  # Off cycles in a row after that turn that reverse a guessed side; 0 = never
    persist_cycles: int = 0  # cycles still off the road after the full turn that extend it; 0 = never
    persist_deg: float = 15.0  # the extension of the escape's turn each time [deg]
    persist_max_deg: float = 90.0  # the largest turn of one escape with its extensions [deg]


def wrap(angle: float) -> float:
    """An angle [rad] in (-π, π]."""
    return math.atan2(math.sin(angle), math.cos(angle))


def _midpoint(a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float]:
    return (a[0] + b[0]) / 2, (a[1] + b[1]) / 2


class BorderEscape:
    """Dead reckoning and the escape/realign state; see the module docstring."""

    def __init__(self, config: EscapeConfig) -> None:
        self.config = config
        self.reset()

    def reset(self) -> None:
        self.x = self.y = self.heading = 0.0  # dead-reckoned pose [m, m, rad]
        self.state = EscapeState.ROAD
        self.side = 1
        self.entry: tuple[float, float] | None = None
        self.last_classified = (0.0, 0.0)  # the pose of the previous classified cycle
        self.escaped = 0.0  # angle turned while escaping [rad]
        self.deep = 0  # classified Off cycles in a row since the escape turned its full angle
        self.reversed = False  # the escape's side was reversed (wrong side; once an escape)
        self.guessed = False  # the escape began on Off and has felt no border side since: its side is a guess
        self.stuck = 0  # classified cycles not On in a row since the escape turned its full angle (persist)
        self.extra = 0.0  # the escape's turn added by the persist rule [rad]
        self.owed = 0.0  # angle still to turn while realigning [rad], + = counter-clockwise
        self.carried = 0.0  # the turn back an escape interrupted was still owing when this one began [rad]
        self.inset_left = 0.0  # distance still to walk into the road [m] (INSET), or to come after REALIGN
        self.inset_turn = 0.0  # the turn back along the border owed once the inset is walked [rad]
        self.last_dt = 0.0

    @property
    def enabled(self) -> bool:
        return self.config.escape_turn > 0

    @property
    def manoeuvring(self) -> bool:
        """Escaping or turning back along a border (the rules on): the fusion waits for it to end."""
        return self.enabled and self.state is not EscapeState.ROAD

    def moved(self, speed_m_s: float, turn_rad_s: float, dt: float) -> None:
        """Dead reckoning of one gait cycle's commanded motion (midpoint heading)."""
        if dt <= 0 or not (math.isfinite(speed_m_s) and math.isfinite(turn_rad_s)):
            return
        turned = turn_rad_s * dt
        mid = self.heading + turned / 2
        self.x += speed_m_s * dt * math.cos(mid)
        self.y += speed_m_s * dt * math.sin(mid)
        self.heading = wrap(self.heading + turned)
        self.last_dt = dt
        if self.state is EscapeState.ESCAPE:
            self.escaped += turned
        elif self.state is EscapeState.REALIGN:
            before = self.owed
            self.owed -= turned
            if self.owed == 0 or (before > 0) != (self.owed > 0):
                self.owed = 0.0
                self._next()
        elif self.state is EscapeState.INSET:
            self.inset_left -= speed_m_s * dt
            if self.inset_left <= 1e-9:  # walked (within rounding)
                self.inset_left = 0.0
                self._next()

    def _next(self) -> None:
        """After the escape or a finished leg: the turn owed, then the inset's walk, then its turn back."""
        if self.owed == 0 and self.inset_left <= 0 and self.inset_turn != 0:
            self.owed, self.inset_turn = self.inset_turn, 0.0
        if self.owed != 0:
            self.state = EscapeState.REALIGN
        elif self.inset_left > 0:
            self.state = EscapeState.INSET
        else:
            self.state = EscapeState.ROAD

    def update(self, terrain: TerrainClass | str) -> None:
        """A classified cycle: the newest terrain T_1."""
        t = TerrainClass(terrain)
        here, before = (self.x, self.y), self.last_classified
        self.last_classified = here
        if t is not TerrainClass.ON:
            if self.state is not EscapeState.ESCAPE:
                self.carried = self.owed + self.inset_turn if self.state is not EscapeState.ROAD else 0.0
                self.state = EscapeState.ESCAPE
                self.entry = _midpoint(before, here)
                self.escaped = 0.0
                self.deep, self.reversed = 0, False
                self.stuck, self.extra = 0, 0.0
                self.guessed = True  # narrowed to Off just below
            c = self.config
            self.guessed = self.guessed and t is TerrainClass.OFF and c.guess_reverse_cycles > 0
            if self.guessed:
                far = self.side * self.escaped >= math.radians(c.guess_reverse_deg)
                n = c.guess_reverse_cycles
            else:
                far, n = self._turned_away(), c.wrong_side_cycles
            self.deep = self.deep + 1 if t is TerrainClass.OFF and far else 0
            self.stuck = self.stuck + 1 if self._turned_away() else 0
            if n > 0 and self.deep >= n and not self.reversed:
                self.side, self.reversed = -self.side, True  # the side felt was wrong: trust no side felt since
                self.stuck = 0
            else:
                if c.persist_cycles > 0 and self.stuck >= c.persist_cycles:
                    self._persist()
                if not self.reversed and t is TerrainClass.OFF_LEFT:
                    self.side = -1
                elif not self.reversed and t is TerrainClass.OFF_RIGHT:
                    self.side = 1
            # Off: the side of the last border felt (before any: +1, Eq. 4.8's initial sign)
            return
        if self.state is EscapeState.ESCAPE:
            self.owed = self._realign_angle(_midpoint(before, here))
            self.inset_left, self.inset_turn = 0.0, 0.0
            c = self.config
            if c.inset_m > 0 and c.inset_deg > 0:
                inward = self.side * math.radians(c.inset_deg)  # the escape's direction: away from the border
                self.owed += inward
                self.inset_turn = -inward
                self.inset_left = c.inset_m / math.sin(math.radians(c.inset_deg))
            self._next()

    def _room(self) -> float:
        """The angle [rad] the escape may still turn toward its side (its limit is from the entry heading)."""
        return math.radians(self.config.escape_max_deg) + self.extra - self.side * self.escaped

    def _persist(self) -> None:
        """Still off the road after the full turn: turn ``persist_deg`` further, up to ``persist_max_deg``."""
        c = self.config
        most = max(0.0, math.radians(c.persist_max_deg - c.escape_max_deg))
        self.extra = min(self.extra + math.radians(c.persist_deg), most)
        self.stuck = 0

    def _turned_away(self) -> bool:
        return self._room() <= 1e-6

    def _realign_angle(self, exit_point: tuple[float, float]) -> float:
        """The turn [rad] that puts the heading along the border (module docstring)."""
        c = self.config
        limit = math.radians(c.realign_max_deg)
        assert self.entry is not None
        dx, dy = exit_point[0] - self.entry[0], exit_point[1] - self.entry[1]
        if math.hypot(dx, dy) >= c.realign_baseline_m:
            turn = wrap(math.atan2(dy, dx) - self.heading)
        else:
            turn = self.carried - c.realign_fraction * self.escaped
        return max(-limit, min(limit, turn))

    def after_cycle(self, speed_m_s: float, turn_rad_s: float, dt: float, predicted: TerrainClass | str | None) -> None:
        """One finished gait cycle: :meth:`moved`, then :meth:`update` if it was classified."""
        self.moved(speed_m_s, turn_rad_s, dt)
        if predicted is not None:
            self.update(predicted)

    def action(self, seed_action: float, full_turn_rad_s: float) -> float:
        """θ̇ for the next cycle [fraction of the full turn rate]; the seed's θ̇ when the rules are off."""
        if not self.enabled:
            return seed_action
        if self.state is EscapeState.ESCAPE:
            room = self._room()
            if room <= 0:
                return 0.0  # turned away far enough: walk out straight
            cycle = full_turn_rad_s * (self.last_dt or 1.0)
            limit = room / cycle if cycle > 0 else 0.0
            return self.side * min(limit, max(self.config.escape_turn, abs(seed_action)))
        if self.state is EscapeState.REALIGN:
            cycle = full_turn_rad_s * (self.last_dt or 1.0)  # the angle of one cycle at the full rate
            return max(-1.0, min(1.0, self.owed / cycle)) if cycle > 0 else 0.0
        # inset: straight into the road; on the road nothing is owed (old border samples must not turn it away)
        return 0.0

    def clear(self) -> None:
        """Vision steers: nothing is owed any more (the pose and a running escape are kept)."""
        if self.state in (EscapeState.REALIGN, EscapeState.INSET):
            self.state, self.owed = EscapeState.ROAD, 0.0
            self.inset_left = self.inset_turn = 0.0
