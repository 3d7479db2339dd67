"""Observer-gain study of the learning observers (thin wrapper of the library's study).

Usage::

    python analysis/observer_gains.py --out results/observer_gains/

Same as ``ftcblocks observer-gains``; see :mod:`ftcblocks.studies.observer_gains`.
"""

from __future__ import annotations

import argparse
import sys

from ftcblocks.studies.observer_gains import run


def main(argv: list[str] | None = None) -> int:
    """Parse ``--out``/``--grid-size``, run the study, return the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/observer_gains/", help="output folder")
    parser.add_argument("--grid-size", type=int, default=21, help="chart points per axis")
    args = parser.parse_args(argv)
    res = run(args.out, grid_size=args.grid_size)
    print(f"wrote {len(res['files'])} files to {args.out} in {res['elapsed']:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
