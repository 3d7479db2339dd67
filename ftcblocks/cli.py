"""The ``ftcblocks`` console command (also ``python -m ftcblocks``).

Each sub-command lives in the module that does the work; this file only dispatches.  A
module listed in :data:`_COMMANDS` provides ``add_parser(subparsers)`` which registers its
sub-command and sets ``func`` (called with the parsed arguments, returns an exit code).

What the user got wrong (a bad option value, an unreadable scenario file, an output folder
that cannot be written) is reported here once for every sub-command: one line on stderr,
``ftcblocks COMMAND: error: ...``, and exit code 2; ``--traceback`` shows the full
traceback instead.  Ctrl-C ends with one line (what to run to resume, where that applies)
and exit code 130.  An output folder the command created is removed again if the command
is refused and left it empty.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import tempfile
from pathlib import Path

__all__ = ["main", "build_parser", "check_writable", "version", "USAGE_ERROR", "INTERRUPTED"]

#: Sub-command → (module providing ``add_parser``, one-line help).  Only the module of the
#: sub-command given is imported: ``ftcblocks --help`` and ``--version`` import nothing
#: heavy (no python-control, numba, pandas, SciPy or matplotlib).
_COMMANDS = {
    "simulate": ("ftcblocks.studies.simulate_cmd", "simulate one closed loop"),
    "reproduce": ("ftcblocks.studies.reproduce", "reproduce the paper's Section 5 study"),
    "margins": ("ftcblocks.studies.margins", "stability margins at steady state"),
    "observer-gains": (
        "ftcblocks.studies.observer_gains_cmd",
        "exact stability/accuracy analysis of the learning observers' gains",
    ),
    "campaign": (
        "ftcblocks.studies.campaign_cmd",
        "run a Monte Carlo fault campaign from a TOML file",
    ),
    "tune": ("ftcblocks.studies.tune_cmd", "tune loop parameters against campaign statistics"),
    "sensitivity": (
        "ftcblocks.studies.sensitivity_cmd",
        "Sobol indices of campaign outcomes (Saltelli design, SALib)",
    ),
}

#: Exit code of a usage error (argparse uses the same).
USAGE_ERROR = 2
#: Exit code after Ctrl-C (128 + SIGINT, the shells' convention).
INTERRUPTED = 130


def version() -> str:
    """The installed distribution's version, else the package's ``__version__``."""
    from importlib import metadata

    try:
        return metadata.version("ftcblocks")
    except metadata.PackageNotFoundError:
        from . import __version__

        return __version__


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (``PROG: error: ...``), exit code 2."""

    def error(self, message: str):
        self.exit(USAGE_ERROR, f"{self.prog}: error: {_one_line(message)} (see {self.prog} -h)\n")


def _command_in(argv: list[str]) -> str | None:
    """The sub-command named in ``argv`` (the first word that is one), else None."""
    for word in argv:
        if word == "--":
            return None
        if not word.startswith("-"):
            return word if word in _COMMANDS else None
    return None


def build_parser(command: str | None = "*") -> argparse.ArgumentParser:
    """Build the argument parser.

    Parameters
    ----------
    command : str or None, optional
        The sub-command whose module is imported to declare its options: ``'*'`` (the
        default) every one, None none (enough for ``--help`` and ``--version``).  The
        others are listed with their one-line help.
    """
    parser = _Parser(
        prog="ftcblocks",
        description="Fault-tolerant spacecraft attitude control as python-control blocks.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {version()}")
    parser.add_argument(
        "--traceback", action="store_true", help="show the full traceback of an error"
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module, help_text) in _COMMANDS.items():
        if command not in ("*", name):
            sub.add_parser(name, help=help_text)
            continue
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:  # a study not yet built is simply absent
            if exc.name == module:
                continue
            raise
        mod.add_parser(_HelpFromTable(sub, help_text))
    return parser


class _HelpFromTable:
    """The sub-parser collection, with the help line of :data:`_COMMANDS` (one source)."""

    def __init__(self, sub, help_text: str):
        self._sub, self._help = sub, help_text

    def add_parser(self, name: str, **kwargs):
        kwargs["help"] = self._help
        return self._sub.add_parser(name, **kwargs)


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


def _one_line(err: BaseException | str) -> str:
    return " ".join(str(err).split()) or type(err).__name__


def _missing_folders(path: Path) -> list[Path]:
    """``path`` and its ancestors that do not exist yet, deepest first."""
    out = []
    while not path.exists() and path != path.parent:
        out.append(path)
        path = path.parent
    return out


def _remove_if_empty(folders: list[Path]) -> None:
    for folder in folders:  # deepest first; only empty ones: a refused command leaves no trace
        try:
            folder.rmdir()
        except OSError:
            return


def main(argv: list[str] | None = None) -> int:
    """Run the console command; returns the process exit code.

    What the user got wrong is one line on stderr, ``ftcblocks COMMAND: error: ...``, and
    exit code 2 (``--traceback`` raises it instead); Ctrl-C is one line and exit code 130.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(_command_in(argv))
    args = parser.parse_args(argv)
    prog = f"{parser.prog} {args.command}"
    from .errors import SimulationError

    created: list[Path] = []
    try:
        out = getattr(args, "out", None)
        if out is not None:
            created = _missing_folders(Path(out))
            try:
                check_writable(out)
            except OSError as err:
                raise OSError(f"cannot write the output folder {str(out)!r}: {err}") from err
        code = int(args.func(args) or 0)
        created = []
        return code
    except (OSError, ValueError, SimulationError) as err:
        if args.traceback:
            raise
        print(f"{prog}: error: {_one_line(err)}", file=sys.stderr)
        return USAGE_ERROR
    except KeyboardInterrupt:
        if args.traceback:
            raise
        hint = getattr(args, "on_interrupt", None)
        print(f"{prog}: interrupted{'; ' + hint if hint else ''}", file=sys.stderr)
        return INTERRUPTED
    finally:
        _remove_if_empty(created)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
