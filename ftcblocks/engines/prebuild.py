"""Compile the standard diagrams when the package is built, so a fresh install starts warm.

numba keys a cached function's machine code by a hash of its source file's *contents*, the
CPU it was compiled for, numba's version and the function's bytecode.  ``pip install .``
builds the package on the machine it installs it on, so code compiled while building is
valid at run time: the build (``setup.py``'s ``build_py``) runs this module on the freshly
copied package, which

- compiles every kernel the paper's loops use, numba writing the machine code next to
  each kernel's source (``__pycache__``) as it does at run time, and
- compiles the diagrams of the paper's study (ILO/TLO × PPB/without, sampled-data, at the
  paper's and the halved sample time: what ``ftcblocks reproduce`` and a default
  ``ftcblocks simulate`` run), writing their generated modules and machine code to
  :func:`~ftcblocks.engines.cache.prebuilt_dir`, which
  :func:`~ftcblocks.engines.cache.load_source` reads before its own cache.

All of it ships in the installed package.  Nothing here is required: a build without it
(``FTCBLOCKS_PREBUILD=0``, a wheel built on another machine, another numba) finds no valid
entry and compiles on first use, as before.  It takes effect only where numba looks next to
the sources, i.e. when ``NUMBA_CACHE_DIR`` is not set (numba then uses that directory only).

Usage (what the build runs)::

    python -m ftcblocks.engines.prebuild --out <package>/_prebuilt
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

__all__ = ["PREBUILD_ENV", "prebuild_enabled", "standard_loops", "prebuild"]

#: Environment variable that turns the build-time compilation off (``0``, ``off``, ``no``).
PREBUILD_ENV = "FTCBLOCKS_PREBUILD"

#: Horizon of the run that compiles a diagram [s] (ten steps of the paper's sample time).
_T_COMPILE = 0.01


def prebuild_enabled(environ=None) -> bool:
    """Whether the build compiles the standard diagrams (``FTCBLOCKS_PREBUILD``, default on).

    Parameters
    ----------
    environ : mapping, optional
        The environment to read (default ``os.environ``).
    """
    value = (environ if environ is not None else os.environ).get(PREBUILD_ENV, "1")
    value = value.strip().lower()
    if value in ("1", "on", "yes", "true", ""):
        return True
    if value in ("0", "off", "no", "false"):
        return False
    raise ValueError(f"{PREBUILD_ENV}={value!r}: expected 1/on/yes/true or 0/off/no/false")


def standard_loops() -> list[tuple[str, object]]:
    """The loops whose diagrams the build compiles: those of the paper's study.

    ``ftcblocks reproduce`` runs them (the four ILO/TLO × PPB/without loops for the paper's
    scenario and every interpretation variant, the halved sample time included: a longer
    delay register is another diagram); ``ftcblocks simulate``'s default is the first.
    Loops whose diagrams coincide compile once.

    Returns
    -------
    list of (str, Loop)
        A label (``'paper ilo/ppb'`` …) and the loop.
    """
    from ..studies.paper_runs import case_loop, study_cases

    return [(case.label, case_loop(case)) for case in study_cases()]


def prebuild(out: Path, *, log=print) -> dict[str, float]:
    """Compile the standard loops' kernels and diagrams, the diagrams into ``out``.

    Parameters
    ----------
    out : Path
        Directory for the generated diagram modules (created; the
        :func:`~ftcblocks.engines.cache.prebuilt_dir` of the package being built).
    log : callable, optional
        Receives one line per compiled loop.

    Returns
    -------
    dict
        Seconds spent per loop label.
    """
    from .api import simulate
    from .cache import CACHE_ENV

    if os.environ.get("NUMBA_CACHE_DIR"):
        raise ValueError(
            "NUMBA_CACHE_DIR is set: numba would write the machine code there, not next to "
            "the package's sources; unset it to prebuild"
        )
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.glob("ftcblocks_diagram_*.py"):
        stale.unlink()  # an earlier build's diagrams (another source) would ship as dead weight
    os.environ[CACHE_ENV] = str(out)
    seconds = {}
    for label, loop in standard_loops():
        start = time.perf_counter()
        simulate(loop, _T_COMPILE, engine="compiled")
        seconds[label] = time.perf_counter() - start
        log(f"prebuilt {label}: {seconds[label]:.1f} s")
    return seconds


def main(argv: list[str] | None = None) -> int:
    """Command line of the build step (see the module docstring)."""
    parser = argparse.ArgumentParser(prog="python -m ftcblocks.engines.prebuild")
    parser.add_argument("--out", type=Path, default=None, help="diagram directory")
    args = parser.parse_args(argv)
    if args.out is None:
        from .cache import prebuilt_dir

        args.out = prebuilt_dir()
    total = sum(prebuild(args.out).values())
    print(f"prebuilt {args.out}: {total:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
