"""Which code a recipe's figures depend on: the project modules its command can import.

A figure goes stale when code it can run changes, not when any code does. The import graph is read
from the sources (``ast``, no import executed): every ``import`` of a project package, in a function
body too (the project imports heavy modules where they are used), followed to the end. What a
recipe runs (a child process started as ``python -m MODULE`` counts as an import of MODULE):

- ``hexroad ARGS``: ``server.cli.main`` and the module of the subcommand ARGS pick, followed in
  full; the other command modules only at module level (main imports each to register its parser);
- ``pytest ARGS``: the test files ARGS name (every test when none), their ``conftest.py`` files
  and ``tests/*.py`` helpers, followed in full.

Files that are not Python (worlds, models, settings, the dashboard's assets) are read by path, so a
change to one counts for every recipe that imports a module of the same top-level package; the pins
(pyproject.toml, requirements.lock) count for all. An import made from a computed name is not seen:
the one the project has (main's registry) is read from its list.
"""

from __future__ import annotations

import ast
import functools
import itertools
from collections.abc import Iterable
from pathlib import Path

PACKAGES = ("perception", "control", "server", "web", "tests")
PINS = ("pyproject.toml", "requirements.lock")
FUNCTIONS = (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)


def module_file(root: Path, name: str) -> Path | None:
    """The file of project module ``name`` (a package's ``__init__.py``), or None."""
    if not name or name.split(".")[0] not in PACKAGES:
        return None
    p = root.joinpath(*name.split("."))
    if (p / "__init__.py").is_file():
        return p / "__init__.py"
    return p.with_suffix(".py") if p.with_suffix(".py").is_file() else None


def _package(root: Path, file: Path) -> str:
    """The package a module's relative imports start from (a package's own, for ``__init__.py``)."""
    return ".".join(file.relative_to(root).parts[:-1])


def _nodes(tree: ast.AST, module_level: bool) -> Iterable[ast.AST]:
    """Every node, or (``module_level``) those run on import: function bodies left out."""
    if not module_level:
        yield from ast.walk(tree)
        return
    todo = [tree]
    while todo:
        node = todo.pop()
        yield node
        todo.extend(c for c in ast.iter_child_nodes(node) if not isinstance(c, FUNCTIONS))


def _literal(node: ast.AST) -> object:
    return node.value if isinstance(node, ast.Constant) else None


def imported(root: Path, file: Path, module_level: bool = False) -> set[Path]:
    """The project files ``file`` imports (each module of a dotted name: its packages too)."""
    return set(_imported(root, file, module_level))


@functools.cache  # read once a process: `bench all --list` asks for every recipe's closure
def _imported(root: Path, file: Path, module_level: bool) -> frozenset[Path]:
    package = _package(root, file)
    names: list[str] = []
    for node in _nodes(ast.parse(file.read_text(encoding="utf-8"), str(file)), module_level):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: max(0, len(package.split(".")) - node.level + 1)]
                base = ".".join([*up, *([base] if base else [])])
            names += [base, *(f"{base}.{a.name}" for a in node.names)]
        elif isinstance(node, (ast.Call, ast.List, ast.Tuple)):  # a child process: [python, "-m", module, ...]
            items = map(_literal, node.args if isinstance(node, ast.Call) else node.elts)
            names += [b for a, b in itertools.pairwise(items) if a == "-m" and isinstance(b, str)]
    out: set[Path] = set()
    for name in names:
        parts = name.split(".")
        out |= {f for k in range(1, len(parts) + 1) if (f := module_file(root, ".".join(parts[:k]))) is not None}
    return frozenset(out)


def closure(root: Path, full: Iterable[Path], module_level: Iterable[Path] = ()) -> set[Path]:
    """The files reachable from ``full`` (every import followed) and from ``module_level`` (only
    what importing them runs; a file reached both ways is followed in full)."""
    seen: dict[Path, bool] = {}  # file -> followed in full
    todo = [(f, True) for f in full] + [(f, False) for f in module_level]
    while todo:
        f, whole = todo.pop()
        if seen.get(f) is True or (f in seen and not whole):
            continue
        seen[f] = whole
        todo += [(g, whole) for g in _imported(root, f, not whole)]
    return set(seen)


def relevant(changed: Iterable[str], code: set[Path], root: Path) -> list[str]:
    """Of the files ``changed`` (repository paths), those that can move a figure of a recipe whose
    code is ``code``: its Python files, other files of the packages it imports, the pins."""
    rel = {p.relative_to(root).as_posix() for p in code}
    tops = {r.split("/")[0] for r in rel}
    return [
        c
        for c in changed
        if c in PINS or (c.endswith(".py") and c in rel) or (not c.endswith(".py") and c.split("/")[0] in tops)
    ]


def pytest_files(root: Path, args: Iterable[str]) -> list[Path]:
    """The test modules and shared helpers a pytest command line collects (``tests`` when it names none)."""
    named = [a.split("::")[0] for a in args if a.startswith("tests")] or ["tests"]
    files: set[Path] = set(root.glob("tests/*.py"))
    for a in named:
        p = root / a
        found = sorted(p.rglob("*.py")) if p.is_dir() else [p] if p.is_file() else []
        files.update(found)
        for f in found:  # the conftest.py of each folder up to tests/
            for d in f.parents:
                if (d / "conftest.py").is_file():
                    files.add(d / "conftest.py")
                if d == root / "tests":
                    break
    return sorted(files)
