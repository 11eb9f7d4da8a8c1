"""Property tests (hypothesis) of settings files: a few random changes to the default settings, a
random document or random bytes give Settings or one ConfigError naming the file and the field,
never another exception."""

from __future__ import annotations

from pathlib import Path

from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from toml_data import mutated, to_toml, values

from server.config.settings import ConfigError, Settings

DEFAULTS = Settings().model_dump(mode="json")
# sections with a handful of their fields: a whole default file makes each example slow to load
BASE = {sec: dict(list(fields.items())[:4]) for sec, fields in DEFAULTS.items() if isinstance(fields, dict)}
WORDS = sorted({*DEFAULTS, *(k for v in DEFAULTS.values() if isinstance(v, dict) for k in v), "scale", "auto"})
SETTINGS = settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def _load(path: Path) -> None:
    try:
        s = Settings.load(path)
    except ConfigError as e:
        msg = str(e)
        assert msg.startswith(f"{path}: "), msg
        assert msg[len(str(path)) + 2 :].split(":")[0].strip(), msg
    else:
        assert isinstance(s, Settings)


@SETTINGS
@given(doc=mutated(BASE, WORDS))
def test_a_mutated_settings_file_loads_or_names_the_field(doc: dict, tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text(to_toml(doc))
    _load(path)


@SETTINGS
@given(doc=st.dictionaries(st.sampled_from(WORDS), values(WORDS), max_size=4))
def test_a_random_settings_document_loads_or_names_the_field(doc: dict, tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text(to_toml(doc))
    _load(path)


@SETTINGS
@given(data=st.binary(max_size=200))
@example(data=b"\r")  # valid TOML as text ("\n"), not as bytes: the file was parsed one way and loaded the other
def test_random_bytes_as_a_settings_file_are_one_config_error(data: bytes, tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_bytes(data)
    _load(path)
