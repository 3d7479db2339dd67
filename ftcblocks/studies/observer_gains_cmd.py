"""Observer-gain study: exact stability, estimation accuracy and the paper's conditions.

The ``ftcblocks observer-gains`` command.  The study itself (its tables and the writer
:func:`~ftcblocks.studies.observer_gains.run`) is :mod:`ftcblocks.studies.observer_gains`,
imported by :func:`main` only, so that ``ftcblocks observer-gains --help`` and its argument
errors import nothing heavy.
"""

from __future__ import annotations

import argparse

from ..cli_options import int_at_least

__all__ = ["add_parser", "main"]

_DEFAULT_OUT = "results/observer_gains/"


def main(args: argparse.Namespace) -> int:
    """Entry point of the ``observer-gains`` sub-command; returns the exit code."""
    from . import observer_gains

    res = observer_gains.run(args.out, grid_size=args.grid_size)
    print(
        f"observer-gains: wrote {len(res['files'])} files to {args.out} in {res['elapsed']:.1f} s"
    )
    return 0


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``observer-gains`` sub-command.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command registry of the ``ftcblocks`` parser.

    Returns
    -------
    argparse.ArgumentParser
        The sub-command's parser (``func`` set to :func:`main`).
    """
    p = subparsers.add_parser(
        "observer-gains",
        help="exact stability/accuracy analysis of the learning observers' gains",
        description=__doc__.splitlines()[0],
    )
    p.add_argument("--out", default=_DEFAULT_OUT, help=f"output folder (default {_DEFAULT_OUT})")
    p.add_argument(
        "--grid-size",
        type=int_at_least(3),
        default=21,
        help="points per axis of the stability charts (default 21)",
    )
    p.set_defaults(func=main)
    return p
