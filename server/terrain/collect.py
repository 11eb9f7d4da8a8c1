"""Collect a labelled gait-cycle dataset in the simulator (§5.2: the seed's training data).

The seed trained its classifier on gait cycles of *straight* steps, walked by joystick on every
terrain and along every border (§5.2.2, Table 5.1). Here the runtime itself walks the simulated
robot, in lockstep (a driver and a cycle hook, server/runtime/supervisor.py): it is put down by
hand (``SimRobot.place``, between two gait ticks) at **stations** of the world, stands ``gait.stand_s``, and walks for a
short **episode** at each:

=============  =========================================  ==========================================
station        where the body centre is put               expected sub-terrain (Table 5.1)
=============  =========================================  ==========================================
``road``       on the road, all six feet on it             ``asphalt`` / ``wood``            (On)
``left``       on the left verge, all feet off the road    ``grass`` / ``gravel`` / ...      (Off)
``right``      on the right verge                          ``dirt`` / ``grass`` / ...        (Off)
``left_off``   astride the left border: left legs on the   ``<left verge>-<road>``     (Off_left)
               verge, right legs on the road
``right_off``  astride the right border                    ``<road>-<right verge>``   (Off_right)
``left_cross``  on the road just inside the left border,   whatever the feet stand on: ``asphalt``,
               heading 15-45° toward the verge, or on the  ``<left verge>-<road>``, ``<left verge>``
               verge just outside it, heading as much
               back toward the road
``right_cross`` the same at the right border
=============  =========================================  ==========================================

The crossings (``stations.CROSSINGS``) are not among the default stations: the seed trained on
straight walks along each terrain, while the closed loop crosses a border at an angle (a drift off
at a bend, an escape's turn, the turn back onto the road), and a cycle of such a crossing is what
the runtime classifies when it matters most. ``bench terrain-model`` adds one crossings session per
world (server/terrain/rebuild.py); ``terrain collect --stations left_cross,right_cross`` records
them alone (a held-out set of crossings).

Stations are visited round-robin, each time at a random arc length along the road (away from its
ends), a random lateral offset within the station's band and a random heading relative to the
road (±10° on a single terrain, ±6° astride a border, so that the front legs stay on their side
for the whole episode). The lateral bands follow from the Mk II's footprint: the front and rear
feet stand 0.167 m, the middle ones 0.253 m, from the body axis.

Labels come from ground truth only, never from the station: each cycle is labelled with the
simulator's ``sub_terrain`` (left-right majority of the feet, Table 5.1 naming). A cycle is
**kept only if its label is unambiguous at every tick** of it (``purity`` = 1.0 by default):

* every tick has the same ``sub_terrain`` and the same generic class ``terrain_class`` (Eq. 4.1);
* that class is the one the label maps to (``ClassMap``): e.g. a tick with the middle left foot
  over the border but the front and rear ones on the road is labelled ``asphalt`` by the feet's
  majority yet is ``Off_left`` by Eq. 4.1 — such a cycle is ambiguous and skipped;
* the two front feet, whose servos give the features (§2.2.3), stand on the terrains the label
  names (LF on the left name, RF on the right) — except at the crossings: a middle foot over a
  raised verge tilts the body and changes the front legs' loads (measured on park-gravel: such
  cycles read as Off by a model that never saw them), and Eq. 4.1's class is what the runtime
  must answer there. With ``crossing_label="eq41"`` (``terrain collect --crossing-label eq41``)
  each tick of a crossing is first named for its Eq. 4.1 class, from the feet on each side
  (:func:`eq41_sub_terrain`: ``asphalt`` with the middle left foot on grass is ``grass-asphalt``,
  Off_left), so that with ``purity`` < 1 the mixed cycles of a border crossed at an angle are kept
  (tried for the shipped model, not adopted: docs/touch.md).

Turning steps (§4.2.3). While the tactile controller acts, turning cycles alternate with straight
ones and only the straight ones are classified; a straight cycle right after a turn starts from a
turned stance, and its servo errors differ from those of a long straight walk. So in a fraction
``turn_mix`` (default 0.5) of the episodes the collector asks, for every cycle after a classified
one, for a turn back toward the road's direction, and the runtime's step scheduler
(control.tactile.StepScheduler) walks it. Half of those turns are sharp (above
``tactile.turn_threshold_rad_s`` up to 0.8 rad/s, the gait clips it to ``max_turn_deg``): the
scheduler walks a turning step, which the runtime does not classify and is never recorded, then a
straight, classified one. The other half are gentle (0.02 rad/s up to the threshold): walked and
classified, so recorded like the straight ones (their ``turn_rad_s`` says so). The other episodes
walk straight throughout.

Recorded are the cycles the runtime classifies: not the turning steps, and not the first cycle
after the standstill at each station (a transient from the standing stance, which the runtime never
classifies). ``warmup_cycles`` more classified cycles at the start of each episode may be left out.

Skipped cycles (transitional: drifting across a border, ambiguous as above; turning steps; first
steps; warm-up) are counted per reason, never written. An episode whose robot faults (tips over,
leaves the world: server/robot/sim/faults.py) is given up ("episode faulted") and the next begins.

Crash-safe through :class:`server.terrain.dataset.DatasetWriter`: every kept cycle is fsync'ed as
one JSON line; a kill -9 loses at most the cycle in progress.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from perception.terrain.classes import ClassMap, TerrainClass
from server.config.settings import Settings
from server.robot.sim.truth import CycleTruth
from server.robot.sim.world import sub_terrain_label
from server.terrain.stations import CROSSINGS, STATIONS, check_stations, draw_station, station_pose


@dataclass
class CollectStats:
    kept: Counter = field(default_factory=Counter)  # label -> cycles written
    skipped: Counter = field(default_factory=Counter)  # reason -> cycles
    episodes: int = 0
    sim_s: float = 0.0
    wall_s: float = 0.0

    def to_dict(self) -> dict:
        return {
            "kept": dict(sorted(self.kept.items())),
            "kept_total": int(sum(self.kept.values())),
            "skipped": dict(sorted(self.skipped.items())),
            "skipped_total": int(sum(self.skipped.values())),
            "episodes": self.episodes,
            "sim_s": round(self.sim_s, 1),
            "wall_s": round(self.wall_s, 1),
            "real_time_factor": round(self.sim_s / self.wall_s, 2) if self.wall_s else None,
        }


def eq41_sub_terrain(sub: str, cls: str, feet: Sequence[str], class_map: ClassMap) -> str:
    """A tick's sub-terrain named for its Eq. 4.1 class ``cls``, from what the feet stand on.

    ``sub`` is the feet's left-right majority (Table 5.1 naming); with a middle foot over the border
    it names the road while Eq. 4.1 says the robot is off on that side. Then each side is named by
    the most common terrain of its feet (``feet``: LF, LM, LR, RF, RM, RR) that is off the road when
    Eq. 4.1 has that side off, on the road otherwise: ``asphalt`` with class Off_left and the middle
    left foot on grass is ``grass-asphalt``. ``sub`` is returned when it already maps to ``cls``, or
    when a side has no such foot (the cycle is then skipped as "class disagrees with label").
    """
    try:
        if class_map.generic(sub) == cls:
            return sub
    except ValueError:
        return sub
    off_left = cls in (TerrainClass.OFF, TerrainClass.OFF_LEFT)
    off_right = cls in (TerrainClass.OFF, TerrainClass.OFF_RIGHT)

    def side(names: Sequence[str], off: bool) -> str | None:
        pick = [n for n in names if (n not in class_map.road) == off]
        return Counter(pick).most_common(1)[0][0] if pick else None

    left, right = side(feet[:3], off_left), side(feet[3:], off_right)
    if left is None or right is None:
        return sub
    return sub_terrain_label(left, right)


class _TickRecorder:
    """Per-tick ground truth of the cycle in progress, to judge the cycle's label purity."""

    def __init__(self) -> None:
        self.keys: list[tuple[str, str, str, str]] = []  # (sub_terrain, class, LF terrain, RF terrain)
        self.feet: list[tuple[str, ...]] = []  # every foot's terrain (LF, LM, LR, RF, RM, RR)

    def add(self, gt) -> None:
        self.keys.append((gt.sub_terrain, gt.terrain_class, gt.foot_terrain[0], gt.foot_terrain[3]))
        self.feet.append(tuple(gt.foot_terrain))

    def judge(
        self, class_map: ClassMap, purity: float, crossing: bool = False, eq41: bool = False
    ) -> tuple[str | None, str]:
        """(label or None, reason). The label is kept when ``purity`` of the ticks agree on
        sub-terrain and class, and the class is the label's; on the default stations the front feet
        must stand on the label's terrains too. At a ``crossing`` the front feet are not asked, and
        with ``eq41`` each tick is first named for its Eq. 4.1 class (:func:`eq41_sub_terrain`)."""
        keys, self.keys = self.keys, []
        feet, self.feet = self.feet, []
        if not keys:
            return None, "no ticks"
        if crossing and eq41:
            keys = [(eq41_sub_terrain(k[0], k[1], f, class_map), k[1], "", "") for k, f in zip(keys, feet)]
        (sub, cls, lf, rf), n = Counter(keys).most_common(1)[0]
        if n / len(keys) < purity - 1e-9:
            return None, "transitional"
        try:
            mapped = class_map.generic(sub)
        except ValueError:
            return None, "unmappable label"
        if mapped != cls:
            return None, "class disagrees with label"
        left, _, right = sub.partition("-")
        right = right or left
        if not crossing and (lf, rf) != (left, right):
            return None, "front feet not on the labelled terrains"
        return sub, "ok"


class _Collector:
    """The driver and cycle hook of a collection run: stations, turn requests, judging, writing."""

    def __init__(
        self,
        rt,
        writer,
        world,
        cycles: int,
        rng: np.random.Generator,
        *,
        seed: int,
        episode_cycles: int,
        warmup_cycles: int,
        turn_mix: float,
        purity: float,
        stations: tuple[str, ...],
        class_map: ClassMap,
        progress: Callable[[int, CollectStats], None] | None,
        eq41: bool = False,
    ) -> None:
        self.rt, self.writer, self.world, self.cycles, self.rng = rt, writer, world, cycles, rng
        self.seed, self.warmup, self.want = seed, warmup_cycles, warmup_cycles + episode_cycles
        self.turn_mix, self.purity, self.stations, self.class_map = turn_mix, purity, stations, class_map
        self.progress, self.eq41 = progress, eq41
        g = rt.settings.gait
        self.speed, self.stand_s = g.default_speed_m_s, g.stand_s
        self.threshold = rt.settings.tactile.turn_threshold_rad_s
        self.walk_m = 0.1 * (2 * episode_cycles + warmup_cycles + 1)  # <= 0.1 m per cycle (0.03-0.045 m/s)
        self.budget_s = 2 * self.want * 6.0 + self.stand_s + 1.0  # sim time an episode may take
        self.stats = CollectStats()
        self.total = 0
        self._k = 0

    def next_episode(self) -> None:
        """Put the robot at the next station (round-robin), standing until ``walk_at``."""
        name = self.stations[self._k % len(self.stations)]
        self._k += 1
        self.station = draw_station(self.world, name, self.rng, self.walk_m)
        self.placed = station_pose(self.world, self.station)
        # In the gait loop, between a tick and the physics step (lockstep): the robot is put down
        # here, keeping the physics clock (Runtime.place restarts it at 0; the clock would replay it).
        controls = self.rt.backend.sim_controls
        assert controls is not None  # collect() runs the simulated robot only
        controls.place(*self.placed)  # between two ticks, keeping the clock; clears a physics fault
        self.stats.episodes += 1
        now = self.rt.clock.now()
        self.walk_at, self.deadline = now + self.stand_s, now + self.budget_s
        self.alternate = bool(self.rng.random() < self.turn_mix)
        self.turn = 0.0
        self.classified = 0
        self.prev_turn = 0.0

    def on_tick(self, ev) -> None:
        """A physics fault (tipped over, off the world: server/robot/sim/faults.py) halted the gait:
        the episode is given up and the robot put down at the next station."""
        if self.rt.backend.health() == "ok":
            return
        self.stats.skipped["episode faulted"] += 1
        self.next_episode()
        self.rt.gait.resume()

    def command(self) -> tuple[float, float]:
        """The runtime's driver: stand after a placement, then walk with the turn asked for."""
        if self.rt.clock.now() < self.walk_at - 1e-9:
            return 0.0, 0.0
        return self.speed, self.turn

    def on_cycle(self, ev) -> None:
        rec = _TickRecorder()
        for gt in ev.truth:
            rec.add(gt)
        label, reason = rec.judge(self.class_map, self.purity, crossing=self.station.name in CROSSINGS, eq41=self.eq41)
        cycle = ev.cycle
        turned = abs(cycle.turn_rad_s) > self.threshold  # a turning step of the alternation (§4.2.3)
        n_new = 0
        if turned:
            self.stats.skipped["turning step"] += 1
        elif not ev.classifiable:
            self.stats.skipped["first step"] += 1  # the first after the standstill
        else:
            self.classified += 1
            if self.classified <= self.warmup:
                self.stats.skipped["warm-up"] += 1
            elif label is None:
                self.stats.skipped[reason] += 1
            else:
                x, y, h = self.placed
                meta = CycleTruth.of(cycle, ev.truth).as_dict()
                meta.update(
                    station=self.station.name,
                    episode=self.stats.episodes,
                    sim_seed=self.seed,
                    placed=[round(x, 4), round(y, 4), round(h, 2)],
                    after_turn_rad_s=round(self.prev_turn, 4),
                )
                self.writer.write(cycle, label, meta=meta)
                self.stats.kept[label] += 1
                self.total += 1
                n_new = 1
        self.prev_turn = cycle.turn_rad_s
        if self.alternate and not turned:  # the next cycle turns, back toward the road's direction
            sign = -1.0 if ev.truth[-1].heading_error > 0 else 1.0
            if self.rng.random() < 0.5:  # gentle: walked and classified
                self.turn = sign * float(self.rng.uniform(0.02, self.threshold))
            else:  # sharp: the scheduler walks it as a turning step, then a straight one
                self.turn = sign * float(self.rng.uniform(self.threshold + 0.01, 0.8))
        if self.total >= self.cycles:
            self.rt.close()
        elif self.classified >= self.want:
            self.next_episode()
        elif cycle.t_end > self.deadline:
            self.stats.skipped["episode timed out"] += 1
            self.next_episode()
        if self.progress:
            self.progress(n_new, self.stats)


def collect(
    world,
    cycles: int,
    out: str | Path,
    *,
    seed: int = 0,
    settings: Settings | None = None,
    episode_cycles: int = 5,
    warmup_cycles: int = 0,
    turn_mix: float = 0.5,
    purity: float = 1.0,
    stations: tuple[str, ...] = STATIONS,
    crossing_label: str = "feet",
    class_map: ClassMap | None = None,
    session: str | None = None,
    progress: Callable[[int, CollectStats], None] | None = None,
) -> tuple[Path, CollectStats]:
    """Walk ``world`` station by station until ``cycles`` labelled cycles are written to ``out``.

    ``crossing_label``: "feet" (the feet's majority) or "eq41" (:func:`eq41_sub_terrain`) at the
    crossing stations. Returns the dataset file and the statistics. ``progress(n_new, stats)`` is called after each
    finished gait cycle (n_new = 1 when it was kept, else 0).
    """
    import asyncio
    import time

    from server.runtime.supervisor import Runtime
    from server.terrain.dataset import DatasetWriter

    if cycles < 1:
        raise ValueError(f"--cycles must be >= 1, got {cycles}")
    if episode_cycles < 1 or warmup_cycles < 0:
        raise ValueError("episode_cycles must be >= 1 and warmup_cycles >= 0")
    if not 0.0 <= turn_mix <= 1.0:
        raise ValueError(f"turn_mix must be in [0, 1], got {turn_mix}")
    if crossing_label not in ("feet", "eq41"):
        raise ValueError(f"crossing_label must be 'feet' or 'eq41', got {crossing_label!r}")
    if not 0.5 < purity <= 1.0:
        raise ValueError(f"purity must be in (0.5, 1], got {purity}")
    stations = check_stations(stations)
    settings = settings or Settings()
    class_map = class_map or ClassMap(road=frozenset({world.road_terrain}))
    rt = Runtime.for_sim(world, settings, lockstep=True, seed=seed, camera=False)
    t0 = time.perf_counter()
    try:
        with DatasetWriter(out, world=world.name, session=session) as writer:
            c = _Collector(
                rt,
                writer,
                world,
                cycles,
                np.random.default_rng(seed),
                seed=seed,
                episode_cycles=episode_cycles,
                warmup_cycles=warmup_cycles,
                turn_mix=turn_mix,
                purity=purity,
                stations=stations,
                class_map=class_map,
                progress=progress,
                eq41=crossing_label == "eq41",
            )
            sim0 = rt.clock.now()
            c.next_episode()
            rt.set_driver(c.command)
            rt.add_cycle_hook(c.on_cycle)
            rt.add_tick_hook(c.on_tick)
            rt.start()
            asyncio.run(rt.run())
            path = writer.path
    finally:
        rt.backend.close()
    c.stats.sim_s = rt.clock.now() - sim0
    c.stats.wall_s = time.perf_counter() - t0
    return path, c.stats
