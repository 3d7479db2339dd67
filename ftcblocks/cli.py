"""The ``ftcblocks`` console command.

Each sub-command lives in the module that does the work; this file only dispatches.  A
module listed in :data:`_COMMANDS` provides ``add_parser(subparsers)`` which registers its
sub-command and sets ``func`` (called with the parsed arguments, returns an exit code).
"""

from __future__ import annotations

import argparse
import importlib
import sys

_COMMANDS = {
    "simulate": "ftcblocks.studies.simulate_cmd",
    "reproduce": "ftcblocks.studies.reproduce",
    "margins": "ftcblocks.studies.margins",
    "observer-gains": "ftcblocks.studies.observer_gains",
}


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser with every available sub-command."""
    parser = argparse.ArgumentParser(
        prog="ftcblocks",
        description="Fault-tolerant spacecraft attitude control as python-control blocks.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for module in _COMMANDS.values():
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:  # a study not yet built is simply absent
            if exc.name == module:
                continue
            raise
        mod.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the console command; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
