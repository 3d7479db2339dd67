"""The ``ftcblocks`` console command (also ``python -m ftcblocks``).

Each sub-command lives in the module that does the work; this file only dispatches.  A
module listed in :data:`_COMMANDS` provides ``add_parser(subparsers)`` which registers its
sub-command and sets ``func`` (called with the parsed arguments, returns an exit code).

What the user got wrong (a bad value, an unreadable scenario file, an output folder that
cannot be written) is reported here once for every sub-command: one line on stderr and exit
code 2; ``--traceback`` shows the full traceback instead.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import tempfile
from importlib import metadata
from pathlib import Path

__all__ = ["main", "build_parser", "check_writable", "version", "USAGE_ERROR"]

#: Sub-command → module providing ``add_parser`` (one line per sub-command).
_COMMANDS = {
    "simulate": "ftcblocks.studies.simulate_cmd",
    "reproduce": "ftcblocks.studies.reproduce",
    "margins": "ftcblocks.studies.margins",
    "observer-gains": "ftcblocks.studies.observer_gains",
    "campaign": "ftcblocks.studies.campaign_cmd",
}

#: Exit code of a usage error (argparse uses the same).
USAGE_ERROR = 2


def version() -> str:
    """The installed distribution's version, else the package's ``__version__``."""
    try:
        return metadata.version("ftcblocks")
    except metadata.PackageNotFoundError:
        from . import __version__

        return __version__


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser with every available sub-command."""
    parser = argparse.ArgumentParser(
        prog="ftcblocks",
        description="Fault-tolerant spacecraft attitude control as python-control blocks.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {version()}")
    parser.add_argument(
        "--traceback", action="store_true", help="show the full traceback of an error"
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


def check_writable(folder: str | Path) -> Path:
    """Create ``folder`` if needed and check a file can be written in it.

    Parameters
    ----------
    folder : str or Path
        The output folder.

    Returns
    -------
    Path
        The folder.

    Raises
    ------
    OSError
        When it cannot be created or written (before any long computation starts).
    """
    path = Path(folder)
    path.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryFile(dir=path):
        pass
    return path


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split()) or type(err).__name__


def main(argv: list[str] | None = None) -> int:
    """Run the console command; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    prog = f"{parser.prog} {args.command}"
    from .errors import SimulationError

    try:
        out = getattr(args, "out", None)
        if out is not None:
            try:
                check_writable(out)
            except OSError as err:
                raise OSError(f"cannot write the output folder {str(out)!r}: {err}") from err
        return int(args.func(args) or 0)
    except (OSError, ValueError, SimulationError) as err:
        if args.traceback:
            raise
        print(f"{prog}: error: {_one_line(err)}", file=sys.stderr)
        return USAGE_ERROR


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
