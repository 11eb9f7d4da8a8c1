"""`hexroad config ...`: show the settings and their reference table."""

from __future__ import annotations

import argparse
import json

from server.config.settings import Settings
from server.config.table import parameter_table


def register(sub: argparse._SubParsersAction, bench: argparse._SubParsersAction) -> None:
    p = sub.add_parser("config", help="print the settings (JSON) or the parameter reference table")
    p.add_argument("what", choices=["show", "table"], nargs="?", default="show")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.what == "table":
        print(parameter_table(), end="")
    else:
        print(json.dumps(Settings.load(args.config).model_dump(mode="json"), indent=2))  # the token as ***
    return 0
