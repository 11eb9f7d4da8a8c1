"""Scenario files: the shipped ones load; bad ones give one line naming the file and the field."""

import subprocess
import sys

import pytest

from server.experiments.scenario import ScenarioError, load_scenario, shipped_scenarios


def test_shipped_scenarios_load_with_their_worlds_and_events():
    assert {"lid", "false-positive"} <= set(shipped_scenarios())
    lid = load_scenario("lid")
    assert lid.world.name == "park-curved" and lid.duration_s == 240
    kinds = [(e.kind, e.at_s) for e in lid.events]
    assert ("fault", 100.0) in kinds and ("push", 110.0) in kinds
    fault = next(e for e in lid.events if e.kind == "fault")
    assert fault.duration_s is not None
    assert fault.fault == "lens_covered" and fault.at_s + fault.duration_s == 220.0
    fp = load_scenario("false-positive")
    assert fp.world.name == "park-gravel" and fp.world.spec.verge.left == "gravel"


BASE = '[scenario]\nworld = "park-straight"\nduration_s = 60\n'


@pytest.mark.parametrize(
    "body, field",
    [
        (BASE + '[[event]]\nat_s = 5\nkind = "explode"\n', "event[0].kind"),
        (BASE + '[[event]]\nat_s = 90\nkind = "push"\nyaw_deg = 10\n', "event[0].at_s"),
        (BASE + '[[event]]\nat_s = 5\nkind = "fault"\nfault = "rain"\n', "event[0]"),
        (BASE + '[[event]]\nat_s = 5\nkind = "push"\n', "event[0]"),
        (BASE + "[start]\npose = [500.0, 0.0, 0.0]\n", "start.pose"),
        ('[scenario]\nworld = "park-straight"\n', "scenario.duration_s"),
        ('[scenario]\nworld = "nowhere"\nduration_s = 5\n', "unknown world"),
        ("[scenario\n", "malformed TOML"),
    ],
)
def test_bad_scenarios_name_the_field(tmp_path, body, field):
    f = tmp_path / "bad.toml"
    f.write_text(body)
    with pytest.raises(ScenarioError) as e:
        load_scenario(f)
    assert field in str(e.value)
    assert "\n" not in str(e.value)


def test_cli_reports_a_bad_scenario_in_one_line(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(BASE + '[[event]]\nat_s = 5\nkind = "explode"\n')
    r = subprocess.run(
        [sys.executable, "-m", "server.cli.main", "sim", "follow", "--controller", "fused", "--scenario", str(f)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert "bad.toml" in r.stderr and "event[0].kind" in r.stderr
