"""`hexroad ...`: the command line.

Each area registers its own commands from a module of ``server/cli/`` (see COMMAND_MODULES),
so that the vision, terrain, simulator, bus and service commands live beside their code.
Errors a user can fix (a bad file, a bad value) print one line naming the problem, no traceback;
``HEXROAD_DEBUG=1`` shows the traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

COMMAND_MODULES = [
    "server.cli.config",
    "server.cli.terrain",
    "server.cli.terrain_model",
    "server.cli.sim",
    "server.cli.roads",
    "server.cli.servo",
    "server.cli.vision",
    "server.cli.photos",
    "server.cli.serve",
    "server.cli.client",
    "server.cli.results",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hexroad", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--config", help="settings TOML file (see docs/parameters.md), or a shipped one: seed.toml (the seed's own)"
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    bench = sub.add_parser("bench", help="benchmarks (speed, rates) printed as JSON").add_subparsers(
        dest="bench", required=True, metavar="WHAT"
    )
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub, bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.config:
            from server.config.settings import config_path

            args.config = str(config_path(args.config))
            os.environ["HEXROAD_CONFIG"] = args.config
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130
    except (ValueError, OSError) as e:
        if os.environ.get("HEXROAD_DEBUG"):
            raise
        print(f"hexroad: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
