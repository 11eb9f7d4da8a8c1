"""Property tests (hypothesis) of world files: any content, a mutated shipped world or random bytes,
gives a World or one WorldError naming the file and the field, never another exception."""

from __future__ import annotations

import contextlib
import tomllib
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from toml_data import mutated, to_toml, values

from server.robot.sim.world import TERRAINS, WORLDS_DIR, World, WorldError, load_world, world_from_dict

BASE = tomllib.loads((WORLDS_DIR / "park-straight.toml").read_text())
WORDS = sorted(
    {"world", "road", "verge", "patch", "obstacle", "start", "sun", "name", "description", "margin_m"}
    | {"terrain", "width_m", "points", "smooth", "left", "right", "center", "radius_m", "kind", "position"}
    | {"scale", "yaw_deg", "pose", "azimuth_deg", "elevation_deg", "tree", "bush", "bench", *TERRAINS}
)
SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def _load(path: Path) -> None:
    try:
        w = load_world(path)
    except WorldError as e:
        msg = str(e)
        assert msg.startswith(f"{path}: "), msg
        assert msg[len(str(path)) + 2 :].split(":")[0].strip(), msg  # a field (or "malformed TOML") is named
    else:
        assert isinstance(w, World)


@SETTINGS
@given(doc=mutated(BASE, WORDS))
def test_a_mutated_world_file_loads_or_names_the_field(doc: dict, tmp_path: Path) -> None:
    path = tmp_path / "w.toml"
    path.write_text(to_toml(doc))
    _load(path)


@SETTINGS
@given(doc=st.dictionaries(st.sampled_from(WORDS), values(WORDS), max_size=6))
def test_a_random_world_document_loads_or_names_the_field(doc: dict, tmp_path: Path) -> None:
    try:
        world_from_dict(doc, "doc")
    except WorldError as e:
        assert str(e).startswith("doc: ") and str(e)[5:].split(":")[0].strip(), str(e)


@SETTINGS
@given(data=st.binary(max_size=200) | st.text(max_size=200).map(str.encode))
def test_random_bytes_as_a_world_file_are_one_world_error(data: bytes, tmp_path: Path) -> None:
    path = tmp_path / "w.toml"
    path.write_bytes(data)
    _load(path)


@SETTINGS
@given(name=st.text(max_size=300))
def test_any_world_name_is_a_world_or_one_world_error(name: str) -> None:
    with contextlib.suppress(WorldError):
        assert isinstance(load_world(name), World)
