"""The settings model: defaults from the seed, TOML and environment sources, clear errors."""

import subprocess
import sys
from pathlib import Path

import pytest

from server.config.settings import ConfigError, Settings, parameter_table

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
        ("[terrain]\nsvm_gamma = -0.1\n", "a number > 0"),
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
