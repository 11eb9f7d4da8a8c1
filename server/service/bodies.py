"""The REST API's request bodies, their error messages, and the teleop limits it checks against."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Literal, TypeAlias

from pydantic import BaseModel, ConfigDict, Field

from control.fusion import Controller
from server.config.settings import Settings
from server.learning.session import LEARNING_ACTIONS
from server.robot.interfaces import CameraFault
from server.runtime.snapshot import Mode

# The enums' values as Literals: the OpenAPI schema lists them inline and pydantic names them in its
# errors. A type checker cannot evaluate a Literal built at run time; for it they are plain str.
if TYPE_CHECKING:
    ModeName: TypeAlias = str
    ControllerName: TypeAlias = str
    FaultKind: TypeAlias = str
else:
    ModeName = Literal[tuple(m.value for m in Mode)]
    ControllerName = Literal[tuple(c.value for c in Controller)]
    FaultKind = Literal[tuple(f.value for f in CameraFault)]


class _Body(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class ModeBody(_Body):
    mode: ModeName = Field(description="idle | teleop | autonomous | learning")


class ControllerBody(_Body):
    controller: ControllerName = Field(description="visual | tactile | fused: what autonomous mode steers with")


class TeleopBody(_Body):
    speed: float = Field(description="Forward speed [m/s], within ± teleop_limits.speed (GET /api/info)")
    turn_rate: float = Field(0.0, description="Turn rate [rad/s], CCW positive, within ± teleop_limits.turn_rate")


class FaultBody(_Body):
    kind: FaultKind | None = Field(description="Camera fault to inject; null clears every fault")
    seconds: float | None = Field(None, gt=0, description="Duration [s]; null = until cleared")


class PushBody(_Body):
    yaw_deg: float = Field(ge=-180, le=180, description='Yaw disturbance [deg], CCW positive ("turned by hand")')


class PlaceBody(_Body):
    x: float = Field(description="[m] world frame")
    y: float = Field(description="[m] world frame")
    heading_deg: float = Field(0.0, ge=-360, le=360, description="[deg] CCW from +x")


class LearningStartBody(_Body):
    terrains: list[str] = Field(
        min_length=2,
        description=(
            "Sub-terrain labels in the order they are walked, Table 5.1 naming: 'grass', 'grass-asphalt' (left "
            "legs - right legs)"
        ),
    )
    cycles: int | None = Field(
        None, ge=1, description="Straight gait cycles per terrain; null = learning.cycles_per_terrain"
    )
    drive: Literal["semi-autonomous", "manual"] | None = Field(
        None, description="Who walks the robot; null = learning.drive"
    )
    out: str | None = Field(
        None,
        min_length=1,
        description="Session directory under learning.out_root (a relative name, no '..'); null = <world>-<UTC time>",
    )
    extend: str | None = Field(
        None,
        min_length=1,
        description=(
            "An earlier session's directory under learning.out_root (relative, no '..') whose kept rounds and "
            "validation walk count; the new rounds go there unless out is given"
        ),
    )
    merge: list[str] = Field(
        default_factory=list,
        max_length=100,
        description="Datasets under learning.out_root (relative names, no '..') trained on with the session's rounds",
    )
    validation_cycles: int | None = Field(
        None,
        ge=0,
        le=10_000,
        description=(
            "Cycles per terrain of the validation walk after the training rounds (gamma and C are chosen on it, "
            "the model waits for accept); 0 = none (the model is loaded at once); null = learning.validation_cycles"
        ),
    )


if TYPE_CHECKING:
    LearningAction = str
else:
    LearningAction = Literal[LEARNING_ACTIONS]


class TerrainModelPath(_Body):
    path: str = Field(min_length=1, description="Path of a terrain model file on the server")


class FieldError(BaseModel):
    field: str = Field(description="Dotted name of the field, or 'body'")
    message: str


class ErrorBody(BaseModel):
    """Every 4xx answer: ``detail`` is ``field: message`` of the first error; request validation also lists all."""

    detail: str = Field(description="field: message")
    errors: list[FieldError] | None = Field(None, description="Every field error (request validation only)")


def errors(*codes: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI ``responses`` for the 4xx ``codes`` an operation answers, each with :class:`ErrorBody`."""
    what = {
        404: "Not there yet",
        409: "Not on this robot (the simulator's hand on the real robot)",
        413: "Too large",
        415: "Unsupported body type",
        422: "Invalid input: the field is named, nothing changed",
    }
    return {code: {"model": ErrorBody, "description": what[code]} for code in codes}


def teleop_limits(settings: Settings) -> dict[str, float]:
    """Largest teleop speed [m/s] and turn rate [rad/s] the gait can do (control's GaitParams.limits)."""
    speed, turn_rate = settings.gait.params().limits()
    return {"speed": speed, "turn_rate": turn_rate}


def field_errors(errors: list[Any], request_locs: bool = True) -> tuple[str, list[dict[str, str]]]:
    """``field: message`` of the first error, and all of them; ``request_locs``: drop the leading
    "body"/"query"/"path" of FastAPI's request validation."""
    out = []
    for e in errors:
        if e.get("type") == "json_invalid":  # its loc is ("body", character position), not a field
            why = e.get("ctx", {}).get("error", e.get("msg"))
            out.append({"field": "body", "message": f"invalid JSON at character {e['loc'][-1]}: {why}"})
            continue
        loc = [str(p) for p in e.get("loc", ())]
        if request_locs and loc and loc[0] in ("body", "query", "path", "header"):
            loc = loc[1:]
        field = ".".join(loc) or "body"
        msg = str(e.get("msg", "invalid")).removeprefix("Value error, ")
        out.append({"field": field, "message": msg})
    first = out[0] if out else {"field": "body", "message": "invalid"}
    return f"{first['field']}: {first['message']}", out


def ok(command: str, **extra: Any) -> dict[str, Any]:
    """The answer to an accepted command."""
    return {"ok": True, "command": command, "applies": "at the next gait tick", **extra}
