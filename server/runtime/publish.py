"""The snapshot the loops publish after every gait tick, for telemetry (REST, dashboard, rerun)."""

from __future__ import annotations

import collections
import time
from typing import Any, Protocol

from control.gait.kinematics import ticks_to_angles
from control.gait.tripod import Stage, TripodGait
from control.tactile import TactileController, turn_rate
from perception.records import PHASES
from server.robot.interfaces import Backend, Frame, GroundTruth
from server.runtime.meters import LoopMeter
from server.runtime.servos import ServoLink
from server.runtime.snapshot import Snapshot, TrackPoint, VisionView


class TrackView:
    """An immutable view of the runtime's track, rebuilt only when the track has grown."""

    def __init__(self) -> None:
        self._view: tuple[TrackPoint, ...] = ()

    def of(self, track: collections.deque[TrackPoint]) -> tuple[TrackPoint, ...]:
        if len(self._view) != len(track) or (track and self._view[-1] is not track[-1]):
            self._view = tuple(track)
        return self._view


class Published(Protocol):
    """What of the runtime a snapshot shows (server.runtime.loops.Loops has it)."""

    backend: Backend
    world: Any
    mode: str
    controller: str
    gait: TripodGait
    tactile: TactileController
    quality: float
    steer: tuple[float, float]
    visual: tuple[float, float]
    servos: ServoLink
    frame: Frame | None
    vision_view: VisionView | None
    meters: dict[str, LoopMeter]
    track: collections.deque[TrackPoint]
    track_view: TrackView
    events: collections.deque[str]
    wizard: Any  # server.runtime.wizard.WizardLink: its session's view
    terrain_model_info: dict | None

    def active_controller(self) -> str: ...

    def limits(self) -> tuple[float, float]: ...


def snapshot_of(rt: Published, t: float, gt: GroundTruth | None = None) -> Snapshot:
    """The runtime's state at robot time ``t`` as a frozen Snapshot (measured joint angles where
    read, the goals elsewhere)."""
    ticks = rt.gait.goals.copy()
    for j, v in rt.servos.present.items():
        ticks[j] = v
    phase = rt.gait.phase
    session = rt.wizard.session
    return Snapshot(
        t=t,
        wall=time.time(),
        backend=rt.backend.kind,
        world=None if rt.world is None else rt.world.name,
        mode=rt.mode,
        controller=rt.controller,
        running=rt.gait.stage is Stage.WALK,
        active_controller=rt.active_controller(),
        terrain=rt.tactile.terrain.value,
        true_terrain=None if gt is None else gt.terrain_class,
        true_sub_terrain=None if gt is None else gt.sub_terrain,
        image_quality=float(rt.quality),
        steering=rt.steer,
        visual_steering=rt.visual,
        tactile_steering=turn_rate(rt.tactile.action, rt.limits()[1]),
        pose=rt.backend.pose(),
        gait_cycle=rt.gait.cycle_index,
        phase=None if phase is None else PHASES[phase],
        joint_angles=ticks_to_angles(ticks),
        frame=rt.frame,
        vision=rt.vision_view,
        loops={k: m.stats() for k, m in rt.meters.items()},
        track=rt.track_view.of(rt.track),
        faults=rt.backend.faults(),
        bus_health=rt.backend.health(),
        e_threshold=rt.gait.e_threshold,
        events=tuple(rt.events),
        learning=None if session is None else session.view(),
        terrain_model=rt.terrain_model_info,
    )
