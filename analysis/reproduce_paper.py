"""Reproduce the paper's Section 5 study (same as ``ftcblocks reproduce``).

Usage::

    python analysis/reproduce_paper.py [--out results/paper/] [--t-final 20] [--quick]
"""

from __future__ import annotations

import argparse
import sys

from ftcblocks.studies.reproduce import add_parser


def main(argv: list[str] | None = None) -> int:
    """Parse the same arguments as ``ftcblocks reproduce`` and run the study.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (``sys.argv[1:]`` if omitted).
    """
    parser = argparse.ArgumentParser(prog="reproduce_paper.py")
    sub = parser.add_subparsers(dest="command")
    add_parser(sub)
    args = parser.parse_args(["reproduce", *(sys.argv[1:] if argv is None else argv)])
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
