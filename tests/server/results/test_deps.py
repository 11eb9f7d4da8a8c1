"""Which code a recipe's figures depend on: the import graph read from the sources."""

from pathlib import Path

from server.cli.results import recipe_code
from server.results.deps import closure, imported, module_file, pytest_files, relevant
from server.results.recipes import BY_NAME
from server.results.store import ROOT


def tree(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)


FILES = {
    "server/__init__.py": "",
    "server/cli/__init__.py": "",
    "server/cli/main.py": "import argparse\nNAMES = ['server.cli.walk', 'server.cli.other']\n",
    "server/cli/walk.py": "from server.sim import world\n\ndef run():\n    from control.gait import step\n",
    "server/cli/other.py": "import server.cheap\n\ndef run():\n    import server.heavy\n",
    "server/sim/__init__.py": "",
    "server/sim/world.py": "from . import terrain\nimport subprocess, sys\n"
    "def spawn():\n    subprocess.run([sys.executable, '-m', 'server.sim.child', 'x'])\n",
    "server/sim/terrain.py": "from ..cheap import x\n",
    "server/sim/child.py": "",
    "server/cheap.py": "x = 1\n",
    "server/heavy.py": "import web.page\n",
    "control/__init__.py": "",
    "control/gait.py": "import numpy as np\nfrom perception import features\n",
    "perception/__init__.py": "",
    "perception/features.py": "",
    "web/__init__.py": "",
    "web/page.py": "",
}


def rel(root: Path, files: set[Path]) -> set[str]:
    return {f.relative_to(root).as_posix() for f in files}


def test_imports_in_function_bodies_relative_ones_and_child_processes_are_followed(tmp_path):
    tree(tmp_path, FILES)
    walk, other = tmp_path / "server/cli/walk.py", tmp_path / "server/cli/other.py"
    assert module_file(tmp_path, "server.sim") == tmp_path / "server/sim/__init__.py"
    assert module_file(tmp_path, "numpy") is None and module_file(tmp_path, "server.nothing") is None
    terrain = imported(tmp_path, tmp_path / "server/sim/terrain.py")  # from ..cheap import x
    assert rel(tmp_path, terrain) == {"server/__init__.py", "server/cheap.py"}
    code = rel(tmp_path, closure(tmp_path, [walk], [other]))
    assert code == {
        "server/cli/walk.py",
        "server/cli/other.py",
        "server/__init__.py",
        "server/cheap.py",
        "server/sim/__init__.py",
        "server/sim/world.py",
        "server/sim/terrain.py",
        "server/sim/child.py",  # python -m server.sim.child
        "control/__init__.py",
        "control/gait.py",  # imported inside run()
        "perception/__init__.py",
        "perception/features.py",
    }  # not server/heavy.py nor web/: only other.py's module level runs (it is imported, never run)
    assert "server/heavy.py" in rel(tmp_path, closure(tmp_path, [walk, other]))


def test_a_change_counts_where_the_recipe_can_run_it(tmp_path):
    tree(tmp_path, FILES)
    code = closure(tmp_path, [tmp_path / "server/cli/walk.py"])
    changed = ["web/page.py", "web/static/app.js", "server/heavy.py", "control/gait.py", "server/worlds/park.toml"]
    assert relevant(changed, code, tmp_path) == ["control/gait.py", "server/worlds/park.toml"]
    assert relevant(["requirements.lock"], code, tmp_path) == ["requirements.lock"]
    assert relevant(["README.md", "docs/fusion.md"], code, tmp_path) == []


def test_a_pytest_line_collects_its_files_their_conftests_and_the_shared_helpers(tmp_path):
    tree(tmp_path, {"tests/conftest.py": "", "tests/helper.py": "", "tests/a/conftest.py": "", "tests/a/test_x.py": "",
                    "tests/b/test_y.py": ""})  # fmt: skip
    assert rel(tmp_path, set(pytest_files(tmp_path, ["-q", "tests/a/test_x.py::test_one"]))) == {
        "tests/conftest.py",
        "tests/helper.py",
        "tests/a/conftest.py",
        "tests/a/test_x.py",
    }
    assert "tests/b/test_y.py" in rel(tmp_path, set(pytest_files(tmp_path, ["-q", "-n", "2"])))


def test_the_shipped_recipes_depend_on_what_their_commands_run():
    roads = rel(ROOT, recipe_code(BY_NAME["roads"]))
    assert {"control/fusion.py", "server/experiments/roads.py", "server/robot/sim/camera.py"} <= roads
    assert not any(f.startswith("web/") for f in roads)  # the dashboard cannot move a simulated walk
    assert "server/service/bench_browsers.py" not in roads
    serve_long = rel(ROOT, recipe_code(BY_NAME["serve-long"]))
    assert {"server/service/bench_browsers.py", "web/dashboard.py", "control/fusion.py"} <= serve_long
    vision = rel(ROOT, recipe_code(BY_NAME["vision"]))
    assert "server/experiments/roads.py" not in vision and "perception/vision/path.py" in vision
