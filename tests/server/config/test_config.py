"""The settings model: defaults from the seed, TOML and environment sources, clear errors."""

import re
import subprocess
import sys
from pathlib import Path

import pytest
from pydantic import ValidationError

from control.fusion import FusionParams
from control.gait.tripod import GaitParams
from control.params import parameters
from control.tactile import TactileParams
from server.config.settings import ConfigError, Settings, config_path
from server.config.table import parameter_table
from server.resources import CONFIGS_DIR

ROOT = Path(__file__).resolve().parents[3]


def test_seed_defaults_of_the_tactile_controller():
    t = Settings().tactile  # §5.2.1
    assert (t.history, t.eta, t.kp, t.w_off, t.w_b, t.n_off, t.n_b) == (10, 2.0, 0.5, 1.0, 0.5, 5, 4)


def test_toml_file_and_environment(tmp_path, monkeypatch):
    f = tmp_path / "hexroad.toml"
    f.write_text("[tactile]\nkp = 0.4\n[gait]\ntick_hz = 20.0\n")
    s = Settings.load(f)
    assert s.tactile.kp == 0.4 and s.gait.tick_hz == 20.0
    monkeypatch.setenv("HEXROAD_TACTILE__KP", "0.3")
    assert Settings.load(f).tactile.kp == 0.3  # the environment wins over the file


def test_svm_gamma_is_scale_auto_or_a_positive_number(tmp_path, monkeypatch):
    f = tmp_path / "g.toml"
    f.write_text("[terrain]\nsvm_gamma = 1e-3\n")
    assert Settings.load(f).terrain.svm_gamma == 0.001
    monkeypatch.setenv("HEXROAD_TERRAIN__SVM_GAMMA", "0.0003")  # a string from the environment: a number
    assert Settings.load(None).terrain.svm_gamma == 0.0003
    monkeypatch.setenv("HEXROAD_TERRAIN__SVM_GAMMA", "auto")
    assert Settings.load(None).terrain.svm_gamma == "auto"


@pytest.mark.parametrize(
    "body, needle",
    [
        ("[tactile]\nkp = 'x'\n", "tactile.kp"),
        ("[tactile\n", "malformed TOML"),
        ("[nope]\na = 1\n", "nope"),
        ("[terrain]\nsvm_gamma = 'wide'\n", "terrain.svm_gamma"),
        ("[terrain]\nsvm_gamma = -0.1\n", "a number in (0, 1000]"),
    ],
)
def test_bad_settings_files_name_file_and_field(tmp_path, body, needle):
    f = tmp_path / "bad.toml"
    f.write_text(body)
    with pytest.raises(ConfigError) as e:
        Settings.load(f)
    assert needle in str(e.value) and str(f) in str(e.value)


def test_every_parameter_is_documented_and_the_reference_table_is_current():
    table = parameter_table()
    for section, sf in Settings.model_fields.items():
        assert sf.annotation is not None
        for name, f in sf.annotation.model_fields.items():
            assert f.description, f"{section}.{name} has no description"
            assert f"`{section}.{name}`" in table
    doc = (ROOT / "docs" / "parameters.md").read_text()
    assert table in doc, "docs/parameters.md is stale: regenerate it with `hexroad config table`"


def test_cli_config_error_is_one_line(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[tactile]\nkp = 'x'\n")
    r = subprocess.run(
        [sys.executable, "-m", "server.cli.main", "--config", str(f), "config", "show"], capture_output=True, text=True
    )
    assert r.returncode == 2 and "Traceback" not in r.stderr and "tactile.kp" in r.stderr


#: The settings sections built from control's parameter dataclasses (control/params.py).
PARAM_SECTIONS = [("gait", GaitParams), ("tactile", TactileParams), ("fusion", FusionParams)]
_SCHEMA_BOUNDS = {"gt": "exclusiveMinimum", "ge": "minimum", "lt": "exclusiveMaximum", "le": "maximum"}


@pytest.mark.parametrize("section, params_cls", PARAM_SECTIONS)
def test_sections_are_controls_parameter_dataclasses(section, params_cls):
    s = getattr(Settings(), section)
    assert s.params() == params_cls()  # same defaults
    props = type(s).model_json_schema()["properties"]
    names = [f.name for f in parameters(params_cls)]
    assert list(type(s).model_fields)[: len(names)] == names
    for f in parameters(params_cls):
        sf = type(s).model_fields[f.name]
        assert sf.default == f.default and sf.description == f.metadata["description"]
        schema = next(s for s in props[f.name].get("anyOf", [props[f.name]]) if s.get("type") != "null")  # Optional
        bounds = {k: schema[v] for k, v in _SCHEMA_BOUNDS.items() if v in schema}
        assert bounds == f.metadata["bounds"], f"{section}.{f.name}"
    extra = set(type(s).model_fields) - set(names)
    assert extra == ({"default_speed_m_s"} if section == "gait" else set())


def _out_of_bounds() -> list:
    out = []
    for section, params_cls in PARAM_SECTIONS:
        for f in parameters(params_cls):
            for bound, v in f.metadata["bounds"].items():
                out.append((section, f.name, {"gt": v, "ge": v - 1, "lt": v, "le": v + 1}[bound]))
    return out


@pytest.mark.parametrize("section, name, value", _out_of_bounds())
def test_an_out_of_bounds_parameter_is_refused_naming_the_field(section, name, value, tmp_path):
    with pytest.raises(ConfigError, match=rf"environment: {section}\.{name}: "):
        Settings.load(None, **{section: {name: value}})
    f = tmp_path / "p.toml"
    f.write_text(f"[{section}]\n{name} = {value!r}\n")
    with pytest.raises(ConfigError, match=rf"{section}\.{name}: "):
        Settings.load(f)
    s = Settings()
    with pytest.raises(ValidationError, match=re.escape(name)):
        setattr(getattr(s, section), name, value)  # validate_assignment
    assert getattr(s, section).params() == dict(PARAM_SECTIONS)[section]()  # unchanged


def test_sections_forbid_unknown_fields():
    with pytest.raises(ConfigError, match=r"gait\.max_stride"):
        Settings.load(None, gait={"max_stride": 1.0})


def test_the_shipped_seed_configuration_is_found_by_name_and_sets_the_seeds_choices(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no seed.toml here: the shipped one
    assert config_path("seed.toml") == config_path("seed") == CONFIGS_DIR / "seed.toml"
    seed = Settings.load(config_path("seed.toml"))
    assert seed.tactile.escape_turn == 0.0  # the seed's law (Eq. 4.3-4.8) alone
    assert seed.fusion.confirm_cycles == 1 and seed.fusion.retrust_cycles == 0 and seed.vision.forward_speed == "path"
    assert seed.tactile.kp == Settings().tactile.kp  # the §5.2.1 constants are the defaults
    (tmp_path / "seed.toml").write_text("[tactile]\nkp = 0.4\n")
    assert config_path("seed.toml") == Path("seed.toml")  # a file of that name here wins
    with pytest.raises(ConfigError, match=r"nope.toml: no such settings file \(shipped: seed.toml\)"):
        config_path("nope.toml")
