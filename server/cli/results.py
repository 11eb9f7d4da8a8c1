"""`hexroad bench all`: run every recipe of the README's measured section and regenerate it.

Each recipe (server/results/recipes.py) is the command a README row names, run as a child process;
its output is kept in ``results/<recipe>.json`` with the commit, settings, machine, load and wall
time, and the README's table between ``<!-- results:begin -->`` and ``<!-- results:end -->`` is
rendered from those files (``--render-only``: from the files alone, nothing run). ``--quick`` runs
a short variant of each into ``results/quick/`` for a smoke test and leaves the README alone
unless ``--readme`` is given.
"""

from __future__ import annotations

import argparse
import functools
import sys
from pathlib import Path
from typing import Any

from server.results.recipe import Recipe
from server.results.store import ROOT


def _names(text: str | None) -> list[str] | None:
    return [t.strip() for t in text.split(",") if t.strip()] if text else None


def register(sub: argparse._SubParsersAction, bench: argparse._SubParsersAction) -> None:
    b = bench.add_parser(
        "all",
        help="run every recipe behind the README's measured figures and regenerate that section",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    b.add_argument("--only", help="comma-separated recipe names to run (default: all)")
    b.add_argument("--skip", help="comma-separated recipe names not to run")
    b.add_argument("--list", action="store_true", help="list the recipes, their durations and stored results")
    b.add_argument("--render-only", action="store_true", help="run nothing: render the README from the stored files")
    b.add_argument("--quick", action="store_true", help="short variants into OUT/quick/, a smoke test")
    b.add_argument("--out", type=Path, default=ROOT / "results", help="folder of the results files (default results/)")
    b.add_argument("--readme", type=Path, default=None, help="the document to rewrite (default README.md)")
    b.set_defaults(func=run)


def staleness(record: dict[str, Any]) -> str | None:
    """Why a stored record is not a figure of the code checked out, or None: a commit since its
    own changed code the recipe can run (server/results/deps.py)."""
    from server.results.deps import relevant
    from server.results.machine import CODE_PATHS, changed_since
    from server.results.recipes import BY_NAME

    rev = record.get("commit")
    if not rev:
        return "measured outside a git checkout"
    recipe = BY_NAME.get(record["recipe"])
    paths: tuple[str, ...] = CODE_PATHS + (("tests",) if recipe is not None and recipe.parse == "pytest" else ())
    changed = changed_since(ROOT, rev, paths)
    if changed is None:
        return f"measured at {rev}, a commit this checkout does not have"
    moved = changed if recipe is None else relevant(changed, recipe_code(recipe), ROOT)
    if not moved:
        return None
    more = f" and {len(moved) - 1} more" if len(moved) > 1 else ""
    return f"measured at {rev}; its code has changed since ({moved[0]}{more})"


@functools.cache
def _parser() -> argparse.ArgumentParser:
    from server.cli.main import build_parser

    return build_parser()


def recipe_code(recipe: Recipe) -> set[Path]:
    """The project files the recipe's command can import (server/results/deps.py)."""
    from server.cli.main import COMMAND_MODULES
    from server.results.deps import closure, module_file, pytest_files

    if recipe.program == ("pytest",):
        return closure(ROOT, pytest_files(ROOT, recipe.argv))
    if recipe.program != ("hexroad",):
        raise ValueError(f"recipe {recipe.name}: cannot tell the code of program {recipe.program!r}")
    func = _parser().parse_args(list(recipe.argv)).func
    entry = [module_file(ROOT, m) for m in ("server.cli.main", func.__module__)]
    registered = [module_file(ROOT, m) for m in COMMAND_MODULES]
    return closure(ROOT, [f for f in entry if f], [f for f in registered if f])


def run(args: argparse.Namespace) -> int:
    from server.results.recipes import RECIPES, select
    from server.results.render import render, rewrite, split
    from server.results.store import read_record, run_recipe, write_atomic

    out: Path = args.out / "quick" if args.quick else args.out
    readme: Path | None = args.readme or (None if args.quick else ROOT / "README.md")
    picked = select(_names(args.only), _names(args.skip))
    if args.list:
        for r in RECIPES:
            rec = read_record(out, r.name)
            state = "no results file" if rec is None else (staleness(rec) or f"current, measured at {rec['commit']}")
            flags = ", ".join((["heavy"] if r.heavy else []) + ([] if r.quick_argv else ["no quick variant"]))
            print(f"{r.name:14s} {f'~{r.minutes:g} min':9s} {flags:24s} {state}\n    {r.command()}")
        print(f"all: ~{sum(r.minutes for r in RECIPES):.0f} min on the README's 2-core machine, idle")
        return 0
    if readme is not None:
        split(readme.read_text(), str(readme))  # markers checked before an hour of runs, not after

    def rewrite_readme() -> None:
        if readme is not None:
            records = {r.name: read_record(out, r.name) for r in RECIPES}
            _, previous, _ = split(readme.read_text(), str(readme))
            write_atomic(readme, rewrite(readme, render(RECIPES, records, previous, staleness)))

    failed: list[str] = []
    if not args.render_only:
        for k, r in enumerate(picked, 1):
            if args.quick and r.quick_argv is None and (r.heavy or r.minutes > 1):
                print(f"bench all: [{k}/{len(picked)}] {r.name}: no quick variant, skipped", file=sys.stderr)
                continue
            # the README as the records stand before each recipe: a run stopped midway leaves it
            # consistent, and the suite (a recipe) checks the README against them
            rewrite_readme()
            print(
                f"bench all: [{k}/{len(picked)}] {r.name}: {r.command(args.quick)} (~{r.minutes:g} min)",
                file=sys.stderr,
            )
            try:
                rec = run_recipe(r, out, quick=args.quick, config=args.config)
            except RuntimeError as e:
                print(f"bench all: {e}; its previous results file stays", file=sys.stderr)
                failed.append(r.name)
                continue
            print(
                f"bench all: {r.name}: {rec['wall_s']:.0f} s, load {rec['load_before'][0]} → {rec['load_after'][0]}",
                file=sys.stderr,
            )
    if readme is not None:
        rewrite_readme()
        print(f"bench all: {readme} rewritten from {out}", file=sys.stderr)
    if failed:
        print(f"bench all: failed: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed else 0
