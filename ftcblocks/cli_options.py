"""Checked values of the console command's options (argparse ``type=`` functions).

Each refuses a value that is not what the option needs (``inf``, ``nan``, a negative step)
with a message argparse prefixes with the option's name::

    ftcblocks simulate: error: argument --t-final: must be a finite number > 0; got 'inf'

This module imports only the standard library, so that ``ftcblocks --help`` stays fast.
"""

from __future__ import annotations

import argparse
import math

__all__ = [
    "positive_float",
    "nonnegative_float",
    "finite_float",
    "positive_int",
    "nonnegative_int",
    "int_at_least",
    "SCHEDULERS",
]


def _float(text: str, what: str) -> float:
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(f"must be {what}; got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be {what}; got {text!r}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0 (a horizon, a step, a width).

    Parameters
    ----------
    text : str
        The option's value.
    """
    value = _float(text, "a finite number > 0")
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0; got {text!r}")
    return value


def nonnegative_float(text: str) -> float:
    """A finite number >= 0.

    Parameters
    ----------
    text : str
        The option's value.
    """
    value = _float(text, "a finite number >= 0")
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0; got {text!r}")
    return value


def finite_float(text: str) -> float:
    """Any finite number.

    Parameters
    ----------
    text : str
        The option's value.
    """
    return _float(text, "a finite number")


def int_at_least(minimum: int):
    """A type function accepting a whole number >= ``minimum``.

    Parameters
    ----------
    minimum : int
        The smallest value allowed.
    """

    def check(text: str) -> int:
        what = f"a whole number >= {minimum}"
        try:
            value = int(text.strip())
        except (AttributeError, TypeError, ValueError):
            raise argparse.ArgumentTypeError(f"must be {what}; got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be {what}; got {text!r}")
        return value

    check.__name__ = f"int_at_least_{minimum}"
    return check


#: A whole number >= 1 (a count of runs, workers, grid points).
positive_int = int_at_least(1)
#: A whole number >= 0 (a seed).
nonnegative_int = int_at_least(0)

#: Named executors of the campaign runner (anything else is taken as a Dask scheduler
#: address); defined here, where the commands' ``--help`` reads them without importing the
#: runner, and re-exported as :data:`ftcblocks.campaigns.runner.SCHEDULERS`.
SCHEDULERS = ("inproc", "processes", "dask")
