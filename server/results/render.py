"""The README's generated measured section: the table of every recipe's rows from the stored
records, between ``<!-- results:begin -->`` and ``<!-- results:end -->``.

A recipe with no record keeps the figure the section had for its command (marked as not yet run
by `bench all`); a record from older code is marked with its commit, never passed off as current.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

from server.results.recipe import Recipe

BEGIN = "<!-- results:begin -->"
END = "<!-- results:end -->"
HEADER = "| what | figure | target / seed |\n|---|---|---|"
Staleness = Callable[[dict[str, Any]], str | None]  # a record -> why it is not current, or None


def split(text: str, source: str = "README.md") -> tuple[str, str, str]:
    """(before, generated, after) of a document; ValueError naming the source when the markers are
    missing, repeated or out of order."""
    nb, ne = text.count(BEGIN), text.count(END)
    if nb != 1 or ne != 1:
        raise ValueError(f"{source}: expected one {BEGIN} and one {END}, found {nb} and {ne}")
    head, _, rest = text.partition(BEGIN)
    body, _, tail = rest.partition(END)
    if END in head:
        raise ValueError(f"{source}: {END} comes before {BEGIN}")
    return head, body, tail


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def _commands(cell: str) -> set[str]:
    """The backticked commands of a cell, with and without the leading ``hexroad``."""
    out = set()
    for c in re.findall(r"`([^`]+)`", cell):
        out |= {c, c.removeprefix("hexroad ")}
    return out


def previous_rows(body: str, recipe: Recipe) -> list[str]:
    """The table rows of an earlier section that name the recipe's command."""
    want = recipe.command().removeprefix("hexroad ")
    return [ln for ln in body.splitlines() if ln.startswith("| ") and want in _commands(_cells(ln)[0])]


def previous_block(body: str, recipe: Recipe) -> str | None:
    """An earlier section's block (heading line naming ``recipe `NAME` `` and the table after it)."""
    lines = body.splitlines()
    for k, ln in enumerate(lines):
        if f"(recipe `{recipe.name}`" in ln:
            end = k + 1
            while end < len(lines) and (lines[end].startswith("|") or not lines[end].strip()):
                end += 1
            return "\n".join(lines[k:end]).rstrip()
    return None


def provenance(record: dict[str, Any], stale: str | None) -> str:
    """What a figure was measured at: commit, load, and why it is not current."""
    load = f"load {record['load_before'][0]:g} → {record['load_after'][0]:g}" if record.get("load_before") else ""
    notes = [f"{record['commit'] or 'no commit'}" + (" + uncommitted changes" if record.get("dirty") else "")]
    notes += [load] if load else []
    notes += [f"settings from {record['config']}, not the defaults"] if record.get("config") else []
    text = "; ".join(notes)
    if record.get("quick"):
        text = f"**quick smoke run, not the figure**: {text}"
    if stale:
        text = f"**{stale}**: {text}"
    return f" ({text})"


NEVER = "not measured yet"
NOT_RUN = "not yet run by `bench all`; the figure measured earlier by hand: "


def recipe_rows(recipe: Recipe, record: dict[str, Any] | None, body: str, stale: str | None) -> list[str]:
    cmd = f"`{recipe.command(bool(record and record.get('quick')))}`"
    if record is None:
        kept = [ln for ln in previous_rows(body, recipe) if NEVER not in ln]
        if kept:
            out = []
            for ln in kept:
                what, figure, *rest = _cells(ln)
                figure = figure if figure.startswith(NOT_RUN) else NOT_RUN + figure
                out.append("| " + " | ".join([what, figure, *rest]) + " |")
            return out
        return [f"| {recipe.name} ({cmd}) | {NEVER}: `hexroad bench all --only {recipe.name}` | |"]
    rows = recipe.rows(record["output"])
    if recipe.shared_data:
        rows = [
            (w if recipe.shared_data in w else f"{w}, shared data in `{recipe.shared_data}`", f, t) for w, f, t in rows
        ]
    note = provenance(record, stale)
    return [f"| {what} ({cmd}) | {figure}{note} | {target} |" for what, figure, target in rows]


def recipe_block(recipe: Recipe, record: dict[str, Any] | None, body: str, stale: str | None) -> str | None:
    if recipe.block is None:
        return None
    if record is None:
        return previous_block(body, recipe)
    head = f"`{recipe.command(bool(record.get('quick')))}` (recipe `{recipe.name}`; {provenance(record, stale)[2:-1]}):"
    return f"{head}\n\n{recipe.block(record['output']).rstrip()}"


def machines(records: list[dict[str, Any]]) -> str:
    seen = []
    for r in records:
        m = r.get("machine") or {}
        text = f"{m.get('cores')}-core {m.get('cpu')}, {m.get('ram_gib')} GiB, Python {m.get('python')}"
        if text not in seen:
            seen.append(text)
    return "; ".join(seen)


def render(
    recipes: list[Recipe], records: dict[str, dict[str, Any] | None], previous: str = "", stale: Staleness | None = None
) -> str:
    """The generated section (without the markers) for ``recipes`` in order; ``previous`` is the
    section as it stood (for the recipes with no record)."""
    stale = stale or (lambda r: None)
    rows, blocks = [], []
    for recipe in recipes:
        rec = records.get(recipe.name)
        why = stale(rec) if rec is not None else None
        rows += recipe_rows(recipe, rec, previous, why)
        block = recipe_block(recipe, rec, previous, why)
        if block:
            blocks.append(block)
    present = [r for r in records.values() if r is not None]
    lines = [
        "",
        f"Generated by `hexroad bench all` (`make results`) from `results/<recipe>.json`: each figure it measured "
        "gives the commit it was measured at and the 1-minute load average before → after; a row marked "
        f"“{NOT_RUN.split(';')[0]}” quotes the last figure measured by hand.",
    ]
    if present:
        lines.append(f"`bench all` measured on: {machines(present)}.")
    lines += ["", HEADER, *rows, ""]
    for b in blocks:
        lines += [b, ""]
    return "\n".join(lines) + "\n"  # a blank line before the end marker: the table ends there


def rewrite(readme: Path, section: str) -> str:
    """The README's text with ``section`` between its markers."""
    head, _, tail = split(readme.read_text(), str(readme))
    return f"{head}{BEGIN}{section}{END}{tail}"
