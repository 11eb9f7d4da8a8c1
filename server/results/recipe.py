"""A recipe: one command whose output is one or more figures of the README's measured section."""

from __future__ import annotations

import shlex
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

Row = tuple[str, str, str]  # what (without the command), figure, target / seed


@dataclass(frozen=True)
class Recipe:
    """``argv`` is what `hexroad` runs (``python -m server.cli.main ARGV``); ``quick_argv`` a short
    variant for a smoke test; ``rows(output)`` the table rows of the command's JSON output;
    ``block(output)`` Markdown printed after the table (a table of its own), if any."""

    name: str
    argv: tuple[str, ...]
    minutes: float  # roughly, on the 2-core machine of the README, idle
    rows: Callable[[dict[str, Any]], list[Row]]
    quick_argv: tuple[str, ...] | None = None
    heavy: bool = False  # an hour-scale or load-sensitive run: the lead's final run, never a test
    shared_data: str | None = None  # the folder of shared real data the figure is measured on
    block: Callable[[dict[str, Any]], str] | None = None
    parse: str = "json"  # "json": the last JSON object on stdout; "pytest": its summary line
    captures: dict[str, str] = field(default_factory=dict)  # pytest: figure -> regex of one number the tests print
    program: tuple[str, ...] = field(default=("hexroad",))  # how the README shows the command

    def command(self, quick: bool = False) -> str:
        """The command as the README shows it."""
        argv = self.quick_argv if quick and self.quick_argv is not None else self.argv
        return shlex.join([*self.program, *argv])
