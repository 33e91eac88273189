"""The ``masctl`` command line: one subcommand per module in `masctl.commands`."""

from __future__ import annotations

import argparse
import importlib
import sys

#: Subcommands, each a module of masctl.commands with ``register(subparsers)``.
COMMANDS = ("simulate", "sweep", "pareto", "tune", "reproduce", "bench")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="masctl",
        description="Batched simulator of event-triggered, fault-tolerant bipartite consensus "
        "(see README.md). Run 'masctl COMMAND --help' for each command.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"masctl.commands.{name}")
        except ModuleNotFoundError as err:
            if err.name != f"masctl.commands.{name}":
                raise
            continue  # a command whose module is not installed in this build
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from masctl.params import ParameterError
    from masctl.scenario import ScenarioError
    from masctl.sweep.spec import SweepError
    from masctl.topology import TopologyError

    try:
        return int(args.func(args) or 0)
    except (ParameterError, ScenarioError, SweepError, TopologyError) as err:
        print(f"masctl {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
