"""Scenarios: a world plus a run — start pose, duration and timed events (faults, pushes).

A scenario file is a world file (server/robot/sim/world.py) with two more tables, so that a new
experiment needs no code::

    [scenario]
    name = "lid"
    world = "park-curved"       # optional: take the world from this shipped name / file instead
                                # of [road], [verge]... in this file ([start] here still applies)
    duration_s = 240.0
    description = "..."

    [[event]]
    at_s = 100.0
    kind = "fault"              # fault | clear | push
    fault = "lens_covered"      # lens_covered | darkness | overexposure | no_frames
    duration_s = 120.0          # optional; else until a "clear" event

    [[event]]
    at_s = 110.0
    kind = "push"
    yaw_deg = -35.0             # turned by hand about the vertical axis (CCW positive)

Shipped scenarios are in ``server/scenarios/`` (``lid``, ``false-positive``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from server.resources import SCENARIOS_DIR
from server.robot.interfaces import CameraFault
from server.robot.sim.world import World, WorldError, load_world, read_toml, world_from_dict


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message names the file and the field."""


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ScenarioInfo(_Model):
    name: str = "scenario"
    description: str = ""
    world: str | None = None
    duration_s: float = Field(gt=0, le=36000)


class Event(_Model):
    at_s: float = Field(ge=0)
    kind: Literal["fault", "clear", "push"]
    fault: str | None = None
    duration_s: float | None = Field(None, gt=0)
    yaw_deg: float | None = Field(None, ge=-180, le=180)

    @model_validator(mode="after")
    def _fields_of_kind(self) -> Event:
        if self.kind == "fault":
            if self.fault not in tuple(CameraFault):
                raise ValueError(f"fault: must be one of {', '.join(CameraFault)}, got {self.fault!r}")
        elif self.fault is not None or self.duration_s is not None:
            raise ValueError(f"fault/duration_s: only for kind 'fault', not {self.kind!r}")
        if self.kind == "push":
            if self.yaw_deg is None:
                raise ValueError("yaw_deg: a push needs yaw_deg")
        elif self.yaw_deg is not None:
            raise ValueError(f"yaw_deg: only for kind 'push', not {self.kind!r}")
        return self

    def apply(self, runtime) -> None:
        if self.kind in ("fault", "clear") and not runtime.has_camera:
            return  # a blind (tactile) run has no camera to cover
        if self.kind == "fault":
            runtime.inject_fault(self.fault, self.duration_s)
        elif self.kind == "clear":
            runtime.inject_fault(None)
        else:
            runtime.push(self.yaw_deg)


@dataclass(frozen=True)
class Scenario:
    info: ScenarioInfo
    world: World
    world_source: str  # what to hand Runtime.for_sim (a name or a file path)
    start: tuple[float, float, float]
    events: tuple[Event, ...]
    source: str

    @property
    def name(self) -> str:
        return self.info.name

    @property
    def duration_s(self) -> float:
        return self.info.duration_s


def _err(source: str, e: ValidationError, prefix: str = "") -> ScenarioError:
    err = e.errors()[0]
    field = prefix + ".".join(str(p) for p in err["loc"])
    return ScenarioError(f"{source}: {field}: {err['msg'].removeprefix('Value error, ')}")


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A shipped scenario by name or a scenario TOML file; ScenarioError names file and field."""
    data, path = read_toml(name_or_path, SCENARIOS_DIR, "scenario", ScenarioError)
    return scenario_from_dict(data, str(path))


def scenario_from_dict(data: dict, source: str = "<memory>") -> Scenario:
    if "scenario" not in data:
        raise ScenarioError(f"{source}: scenario: missing table [scenario] (with at least duration_s)")
    try:
        info = ScenarioInfo.model_validate(data["scenario"])
    except ValidationError as e:
        raise _err(source, e, "scenario.") from None
    raw_events = data.get("event", [])
    if not isinstance(raw_events, list):
        raise ScenarioError(f"{source}: event: must be an array of tables [[event]]")
    events = []
    for i, ev in enumerate(raw_events):
        try:
            events.append(Event.model_validate(ev))
        except ValidationError as e:
            raise _err(source, e, f"event[{i}].") from None
        if events[-1].at_s > info.duration_s:
            raise ScenarioError(
                f"{source}: event[{i}].at_s: {events[-1].at_s} s is after the end of the run ({info.duration_s} s)"
            )
    try:
        if info.world is not None:
            world_source = info.world
            if Path(world_source).suffix and not Path(world_source).is_absolute():
                world_source = str(Path(source).parent / world_source)
            world = load_world(world_source)
        else:
            world = world_from_dict({k: v for k, v in data.items() if k not in ("scenario", "event")}, source)
            world_source = source
    except WorldError as e:
        raise ScenarioError(str(e)) from None
    start = world.spec.start.pose
    if "start" in data:
        pose = data["start"].get("pose") if isinstance(data["start"], dict) else None
        if not (isinstance(pose, list) and len(pose) == 3 and all(isinstance(v, (int, float)) for v in pose)):
            raise ScenarioError(f"{source}: start.pose: expected [x, y, heading_deg]")
        if not world.contains(pose[0], pose[1], inset=0.3):
            raise ScenarioError(
                f"{source}: start.pose: ({pose[0]}, {pose[1]}) is off the map {[round(b, 2) for b in world.bounds]}"
            )
        start = (float(pose[0]), float(pose[1]), float(pose[2]))
    return Scenario(info, world, world_source, start, tuple(events), source)


def shipped_scenarios() -> list[str]:
    return sorted(p.stem for p in SCENARIOS_DIR.glob("*.toml"))
