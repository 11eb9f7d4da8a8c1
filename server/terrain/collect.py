"""Collect a labelled gait-cycle dataset in the simulator (§5.2: the seed's training data).

The seed trained its classifier on gait cycles of *straight* steps, walked by joystick on every
terrain and along every border (§5.2.2, Table 5.1). Here the robot is put down by hand
(``SimRobot.place``) instead, at **stations** of the world, and walks straight (turn rate 0) for a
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
=============  =========================================  ==========================================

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
  names (LF on the left name, RF on the right).

Turning steps (§4.2.3). While the tactile controller acts, turning cycles alternate with straight
ones and only the straight ones are classified; a straight cycle right after a turn starts from a
turned stance, and its servo errors differ from those of a long straight walk. So in a fraction
``turn_mix`` (default 0.5) of the episodes every recorded straight cycle follows one turning cycle
(turning back toward the road's direction). Half of those turns are sharp (above
``tactile.turn_threshold_rad_s`` up to 0.8 rad/s, the gait clips it to ``max_turn_deg``): the
runtime does not classify such a cycle, so it is never recorded. The other half are gentle (0.02 rad/s
up to the threshold): the runtime walks and classifies those, so they are recorded like the
straight ones (their ``turn_rad_s`` says so). The other episodes walk straight
throughout. The first cycle after the robot is put down (the first step from the neutral stance) is
recorded too when pure (``warmup_cycles`` = 0): the shipped model was trained with such cycles as
extra data, though the runtime no longer classifies that transient — for an evaluation set of what
the runtime classifies, set ``warmup_cycles`` = 1.

Skipped cycles (transitional: drifting across a border, ambiguous as above; turning steps) are
counted per reason, never written.

Crash-safe through :class:`server.terrain.dataset.DatasetWriter`: every kept cycle is fsync'ed as
one JSON line; a kill -9 loses at most the cycle in progress.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from perception.terrain.classes import ClassMap
from server.config.settings import Settings
from server.terrain.stations import STATIONS, draw_station, station_pose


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


class _TickRecorder:
    """Per-tick ground truth of the cycle in progress, to judge the cycle's label purity."""

    def __init__(self) -> None:
        self.keys: list[tuple[str, str, str, str]] = []  # (sub_terrain, class, LF terrain, RF terrain)

    def add(self, gt) -> None:
        self.keys.append((gt.sub_terrain, gt.terrain_class, gt.foot_terrain[0], gt.foot_terrain[3]))

    def judge(self, class_map: ClassMap, purity: float) -> tuple[str | None, str]:
        """(label or None, reason). The label is kept when ``purity`` of the ticks agree on
        sub-terrain and class, the class is the label's, and the front feet match it."""
        keys, self.keys = self.keys, []
        if not keys:
            return None, "no ticks"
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
        if (lf, rf) != (left, right):
            return None, "front feet not on the labelled terrains"
        return sub, "ok"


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
    class_map: ClassMap | None = None,
    session: str | None = None,
    progress: Callable[[int, CollectStats], None] | None = None,
) -> tuple[Path, CollectStats]:
    """Walk ``world`` station by station until ``cycles`` labelled cycles are written to ``out``.

    Returns the dataset file and the statistics. ``progress(n_new, stats)`` is called after each
    finished gait cycle (n_new = 1 when it was kept, else 0).
    """
    import time

    from server.runtime.lockstep import LockstepWalker
    from server.robot.sim.simulator import SimRobot
    from server.terrain.dataset import DatasetWriter

    if cycles < 1:
        raise ValueError(f"--cycles must be >= 1, got {cycles}")
    if episode_cycles < 1 or warmup_cycles < 0:
        raise ValueError("episode_cycles must be >= 1 and warmup_cycles >= 0")
    if not 0.0 <= turn_mix <= 1.0:
        raise ValueError(f"turn_mix must be in [0, 1], got {turn_mix}")
    if not 0.5 < purity <= 1.0:
        raise ValueError(f"purity must be in (0.5, 1], got {purity}")
    settings = settings or Settings()
    class_map = class_map or ClassMap(road=frozenset({world.road_terrain}))
    rng = np.random.default_rng(seed)
    robot = SimRobot(world, settings, seed=seed)
    speed = settings.gait.default_speed_m_s
    threshold = settings.tactile.turn_threshold_rad_s
    stats = CollectStats()
    walk_m = 0.1 * (2 * episode_cycles + warmup_cycles + 1)  # <= 0.1 m per cycle (0.03-0.045 m/s)
    t0 = time.perf_counter()
    with DatasetWriter(out, world=world.name, session=session) as writer:
        k = 0
        total = 0
        while total < cycles:
            name = stations[k % len(stations)]
            k += 1
            st = draw_station(world, name, rng, walk_m)
            x, y, h = station_pose(world, st)
            robot.place(x, y, h)
            walker = LockstepWalker(robot, settings)
            walker.gait.command(speed, 0.0)
            stats.episodes += 1
            rec = _TickRecorder()
            sim0 = robot.time
            alternate = bool(rng.random() < turn_mix)
            want = warmup_cycles + episode_cycles
            straight = 0
            prev_turn = 0.0
            max_ticks = int(2 * want * 6.0 * settings.gait.tick_hz) + int(settings.gait.stand_s * settings.gait.tick_hz) + 50
            ticks = 0
            while straight < want and total < cycles and ticks < max_ticks:
                out_ = walker.tick()
                ticks += 1
                if out_.sample is not None:
                    rec.add(robot.ground_truth())
                if out_.cycle is None:
                    continue
                label, reason = rec.judge(class_map, purity)
                n_new = 0
                # a turning step: above the threshold the runtime does not classify it (§4.2.3)
                turned = abs(out_.cycle.turn_rad_s) > threshold
                if alternate and not turned:  # the next cycle turns, back toward the road's direction
                    h_err = robot.ground_truth().heading_error
                    sign = -1.0 if h_err > 0 else 1.0
                    if rng.random() < 0.5:  # a gentle turn, walked and classified by the runtime
                        rate = float(rng.uniform(0.02, threshold))
                    else:
                        rate = float(rng.uniform(threshold + 0.01, 0.8))
                    walker.gait.command(speed, sign * rate)
                else:
                    walker.gait.command(speed, 0.0)
                if turned:
                    stats.skipped["turning step"] += 1
                    prev_turn = out_.cycle.turn_rad_s
                    continue
                straight += 1
                if straight <= warmup_cycles:
                    stats.skipped["warm-up"] += 1
                elif label is None:
                    stats.skipped[reason] += 1
                else:
                    meta = dict(walker.truths[-1].as_dict())
                    meta.update(
                        station=st.name,
                        episode=stats.episodes,
                        sim_seed=seed,
                        placed=[round(x, 4), round(y, 4), round(h, 2)],
                        after_turn_rad_s=round(prev_turn, 4),
                    )
                    writer.write(out_.cycle, label, meta=meta)
                    stats.kept[label] += 1
                    total += 1
                    n_new = 1
                prev_turn = out_.cycle.turn_rad_s
                if progress:
                    progress(n_new, stats)
            if ticks >= max_ticks:
                stats.skipped["episode timed out"] += 1
            stats.sim_s += robot.time - sim0
        path = writer.path
    stats.wall_s = time.perf_counter() - t0
    return path, stats
