"""Issue 17: every parameter settable at run time (``PATCH /api/params`` takes every section) has
finite physical bounds; a value beyond them is refused naming the field and the bound.

Before, ``{"gait": {"max_step_m": 1e9}}`` was accepted and ``/api/info`` then reported a teleop
limit of 777,202,072 m/s, and ``tactile.kp = 1e300`` was accepted.
"""

from __future__ import annotations

import math
import re
import types
import typing

import pytest
from fake_runtime import FakeRuntime
from fastapi.testclient import TestClient

from server.config.settings import ConfigError, Settings
from server.config.table import parameter_table
from server.service.api import create_app


def _kinds(annotation: object) -> set[str]:
    """'int', 'float' and 'tuple' for the numbers a field's annotation admits (str, bool: none)."""
    if annotation is bool or annotation is str or annotation is type(None):
        return set()
    if annotation is int:
        return {"int"}
    if annotation is float:
        return {"float"}
    origin = typing.get_origin(annotation)
    if origin is tuple:
        return {"tuple"} if _kinds(typing.get_args(annotation)[0]) else set()
    if origin in (typing.Union, types.UnionType):
        return set().union(*(_kinds(a) for a in typing.get_args(annotation)))
    if origin is typing.Annotated:
        return _kinds(typing.get_args(annotation)[0])
    return set()


def _numeric_parameters() -> list[tuple[str, str, set[str]]]:
    """(section, name, kinds) of every numeric parameter of the settings (the parameter table's rows)."""
    out = []
    for sname, sfield in Settings.model_fields.items():
        for fname, f in sfield.annotation.model_fields.items():  # type: ignore[union-attr]
            kinds = _kinds(f.annotation)
            if kinds:
                out.append((sname, fname, kinds))
    return out


NUMERIC = _numeric_parameters()


def test_the_table_has_the_parameters_of_the_issue():
    names = {f"{s}.{n}" for s, n, _ in NUMERIC}
    assert {"gait.max_step_m", "tactile.kp", "fusion.variance_threshold", "bus.servo_ids"} <= names
    assert len(NUMERIC) > 80


@pytest.mark.parametrize("section, name, kinds", NUMERIC, ids=[f"{s}.{n}" for s, n, _ in NUMERIC])
def test_every_numeric_parameter_has_a_finite_upper_bound(section, name, kinds):
    huge: list[object] = []
    if "float" in kinds:
        huge += [1e300, math.inf]
    if "int" in kinds:
        huge.append(10**12)
    if "tuple" in kinds:
        huge.append([10**12] * 18)
    for value in huge:
        with pytest.raises(ConfigError, match=rf"environment: {section}\.{name}(\.\d+)?: "):
            Settings.load(None, **{section: {name: value}})
    if "float" in kinds:  # NaN is no number either
        with pytest.raises(ConfigError, match=rf"{section}\.{name}"):
            Settings.load(None, **{section: {name: math.nan}})


def test_the_parameter_table_shows_each_bound():
    rows = {
        m.group(1): m.group(2) for m in re.finditer(r"^\| `([\w.]+)` \| [^|]* \| ([^|]*) \|", parameter_table(), re.M)
    }
    assert rows["gait.max_step_m"].strip() == "(0, 0.1]"
    assert rows["tactile.kp"].strip() == "[0, 10]"
    for section, name, _ in NUMERIC:
        assert re.search(r"\d\]|\d\)", rows[f"{section}.{name}"]), f"{section}.{name}: {rows[f'{section}.{name}']}"


@pytest.fixture
def client():
    return TestClient(create_app(FakeRuntime()))


@pytest.mark.parametrize(
    "changes, field, bound",
    [
        ({"gait": {"max_step_m": 1e9}}, "gait.max_step_m", "less than or equal to 0.1"),
        ({"tactile": {"kp": 1e300}}, "tactile.kp", "less than or equal to 10"),
        ({"gait": {"tick_hz": 1e6}}, "gait.tick_hz", "less than or equal to 500"),
        ({"gait": {"lift_s": 1e-9}}, "gait.lift_s", "greater than or equal to 0.05"),
        ({"fusion": {"variance_threshold": 1e12}}, "fusion.variance_threshold", "less than or equal to"),
        ({"camera": {"fps": 1e9}}, "camera.fps", "less than or equal to"),
    ],
)
def test_patch_beyond_a_bound_is_422_naming_field_and_bound(client, changes, field, bound):
    before = client.get("/api/info").json()["teleop_limits"]
    r = client.patch("/api/params", json=changes)
    assert r.status_code == 422, r.text
    detail = r.json()["detail"]
    assert field in detail and bound in detail, detail
    assert client.get("/api/info").json()["teleop_limits"] == before


def test_the_teleop_limit_stays_physical_at_the_bounds(client):
    """The fastest gait the bounds allow: longest step and yaw, shortest phases."""
    r = client.patch(
        "/api/params",
        json={
            "gait": {"max_step_m": 0.1, "max_turn_deg": 45, "levelling_s": 0.02, "lift_s": 0.05, "forward_s": 0.05}
            | {"lift_height_m": 0.005, "down_speed_m_s": 1.0}
        },
    )
    assert r.status_code == 200, r.text
    lim = client.get("/api/info").json()["teleop_limits"]
    assert lim["speed"] < 1.1 and lim["turn_rate"] < 7.0, lim  # 4/3 · 0.1 m / 0.125 s = 1.07 m/s
