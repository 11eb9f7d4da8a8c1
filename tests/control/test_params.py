"""control/params.py: a parameter's default, description and bounds declared once, in control."""

import dataclasses
import subprocess
import sys

import pytest

from control.params import param, parameters


@dataclasses.dataclass(frozen=True)
class _Example:
    a: float = param(1.0, "A length [m]", gt=0, le=2)
    b: int = param(3, "A count [-]", lt=10)
    own: int = 7  # not a parameter


def test_param_keeps_default_description_and_only_the_given_bounds():
    fa, fb = parameters(_Example)
    assert (fa.name, fa.default, fa.metadata["description"]) == ("a", 1.0, "A length [m]")
    assert fa.metadata["bounds"] == {"gt": 0, "le": 2}
    assert (fb.name, fb.metadata["bounds"]) == ("b", {"lt": 10})
    assert _Example() == _Example(1.0, 3, 7)


def test_a_parameter_without_an_upper_bound_is_refused():
    """Every parameter can be set at run time: one without an upper bound once let ``tactile.kp = 1e300`` in."""
    with pytest.raises(TypeError, match="upper bound"):
        param(0.5, "A gain [-]", ge=0)


def test_control_imports_neither_server_nor_pydantic():
    code = (
        "import sys, control.gait.tripod, control.tactile, control.fusion, control.params\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('server', 'pydantic'))\n"
        "assert not bad, bad\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
