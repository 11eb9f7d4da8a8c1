"""Property tests (hypothesis) of scenario files: a mutated shipped scenario or random bytes gives a
Scenario or one ScenarioError naming the file and the field, never another exception."""

from __future__ import annotations

import tomllib
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from toml_data import mutated, to_toml

from server.experiments.scenario import Scenario, ScenarioError, load_scenario, scenario_from_dict
from server.resources import SCENARIOS_DIR
from server.robot.interfaces import CameraFault
from server.robot.sim.world import TERRAINS, WORLDS_DIR

LID = tomllib.loads((SCENARIOS_DIR / "lid.toml").read_text())
# a scenario with its world inline: the world's tables beside [scenario] and [[event]]
INLINE = {
    **tomllib.loads((WORLDS_DIR / "park-straight.toml").read_text()),
    "scenario": {"name": "s", "duration_s": 60.0},
    "event": [
        {"at_s": 1.0, "kind": "fault", "fault": "darkness", "duration_s": 2.0},
        {"at_s": 5.0, "kind": "push", "yaw_deg": 20.0},
        {"at_s": 9.0, "kind": "clear"},
    ],
}
WORDS = sorted(
    {"scenario", "event", "name", "description", "world", "duration_s", "at_s", "kind", "fault", "yaw_deg"}
    | {"clear", "push", "start", "pose", "road", "points", "park-curved", "park-straight", "lab.toml", "../x.toml"}
    | {*TERRAINS, *(f.value for f in CameraFault)}
)
SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def _load(path: Path) -> None:
    try:
        s = load_scenario(path)
    except ScenarioError as e:
        msg = str(e)
        # the scenario's file, or the world file it names
        assert ": " in msg and msg.split(": ")[1].strip(), msg
        assert msg.startswith(f"{path}: ") or ".toml: " in msg or "unknown world" in msg, msg
    else:
        assert isinstance(s, Scenario)


@SETTINGS
@given(doc=mutated(LID, WORDS) | mutated(INLINE, WORDS))
def test_a_mutated_scenario_file_loads_or_names_the_field(doc: dict, tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text(to_toml(doc))
    _load(path)


@SETTINGS
@given(data=st.binary(max_size=200))
def test_random_bytes_as_a_scenario_file_are_one_scenario_error(data: bytes, tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_bytes(data)
    _load(path)


def test_the_inline_base_is_valid() -> None:
    assert scenario_from_dict(INLINE, "inline").events[1].yaw_deg == 20.0
