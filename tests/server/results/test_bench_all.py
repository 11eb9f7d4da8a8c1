"""`hexroad bench all`: the registry against the README, and a quick run end to end."""

import json
import os
import re
import subprocess
import sys

from server.results.recipes import RECIPES
from server.results.render import BEGIN, END, split

RUNNABLE = re.compile(r"^(hexroad |sim |bench |pytest |terrain |\.ci/)")


def measured_section(root):
    text = (root / "README.md").read_text()
    return text.split("## Measured results", 1)[1].split("\n## ", 1)[0]


def figure_tables(text):
    """The rows of every `| what | figure | ...` table in ``text``."""
    rows, inside = [], False
    for ln in text.splitlines():
        if ln.startswith("| what | figure |"):
            inside = True
        elif inside and ln.startswith("|") and not ln.startswith("|---"):
            rows.append(ln)
        elif not ln.startswith("|"):
            inside = False
    return rows


def test_every_figure_row_of_the_measured_section_is_a_recipe(repo_root):
    section = measured_section(repo_root)
    _, generated, _ = split(section)
    outside = section.replace(generated, "")
    assert figure_tables(outside) == [], "figure rows outside the generated part: nobody regenerates them"
    commands = {r.command() for r in RECIPES} | {r.command(quick=True) for r in RECIPES}
    commands |= {c.removeprefix("hexroad ") for c in commands}
    rows = figure_tables(generated)
    assert rows
    for row in rows:
        what = row.strip("|").split("|")[0]
        named = [c for c in re.findall(r"`([^`]+)`", what) if RUNNABLE.match(c)]
        assert named, f"a row names no command: {row[:80]}"
        assert any(c in commands for c in named), f"a row's command is no recipe's: {named}"


def test_every_recipe_has_its_row_in_the_readme(repo_root):
    _, generated, _ = split(measured_section(repo_root))
    for r in RECIPES:
        assert f"`{r.command()}`" in generated or f"`{r.command().removeprefix('hexroad ')}`" in generated, r.name


def test_quick_run_of_two_recipes_writes_results_and_the_section(tmp_path, repo_root):
    readme = tmp_path / "README.md"
    readme.write_text(f"# hexroad\n\nhand-written\n{BEGIN}\nold\n{END}\nafter, hand-written\n")
    env = {**os.environ, "PYTHONPATH": str(repo_root), "MUJOCO_GL": "egl"}
    argv = ["bench", "all", "--quick", "--only", "terrain,vision", "--out", str(tmp_path), "--readme", str(readme)]
    proc = subprocess.run(
        [sys.executable, "-m", "server.cli.main", *argv], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    for name, key in (("terrain", "total_ms"), ("vision", "cpu_fps")):
        rec = json.loads((tmp_path / "quick" / f"{name}.json").read_text())
        assert rec["recipe"] == name and rec["quick"] is True
        assert key in rec["output"]
        assert rec["machine"]["cores"] >= 1 and len(rec["load_before"]) == 3
    text = readme.read_text()
    assert text.startswith("# hexroad\n\nhand-written\n") and text.endswith(f"{END}\nafter, hand-written\n")
    _, section, _ = split(text)
    assert "old" not in section
    assert "(`hexroad bench terrain --cycles 20 --json`)" in section
    assert "(`hexroad bench vision --frames 20 --json`)" in section
    assert "not measured yet: `hexroad bench all --only soak`" in section  # the others: no results in tmp
    assert not list(tmp_path.glob("**/*.tmp"))


def test_an_unknown_recipe_or_a_readme_without_markers_fails_before_any_run(tmp_path, repo_root):
    env = {**os.environ, "PYTHONPATH": str(repo_root)}

    def bench_all(*args):
        cmd = [sys.executable, "-m", "server.cli.main", "bench", "all", "--out", str(tmp_path), *args]
        return subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True)

    bad = bench_all("--only", "nope")
    assert bad.returncode == 2 and "no recipe 'nope'" in bad.stderr
    (tmp_path / "R.md").write_text("no markers\n")
    bad = bench_all("--only", "terrain", "--readme", str(tmp_path / "R.md"))
    assert bad.returncode == 2 and "R.md: expected one <!-- results:begin -->" in bad.stderr
    assert not (tmp_path / "terrain.json").exists()


def test_the_readme_quotes_the_stored_results(repo_root):
    # the table is what --render-only makes of results/*.json (the staleness marks aside: they
    # follow the commits after the measurement)
    from server.results.render import render
    from server.results.store import read_record

    _, generated, _ = split((repo_root / "README.md").read_text())
    records = {r.name: read_record(repo_root / "results", r.name) for r in RECIPES}
    assert any(records.values())
    unmarked = re.sub(r"\*\*measured at [^*]+\*\*: ", "", generated)
    assert render(RECIPES, records, generated) == unmarked
