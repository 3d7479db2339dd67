"""The checks and timebase helpers every block uses, each written once (public: a new block
uses them too).

- argument checks that raise a :class:`ValueError` saying what is wrong and what would be
  right: :func:`as_vector`, :func:`as_real_scalar`, :func:`as_integer`,
  :func:`as_positive_scalar`, :func:`diagonal_gain`, :func:`step_count`;
- :class:`EntryCheck`: a per-entry check in the ``check(value, key)`` form a
  :class:`~ftcblocks.kernels.Param` takes, for a block's run-time parameters;
- the timebase of a block: :data:`TIMEBASES`, :func:`timebase_dt` (``'sampled'`` / h →
  python-control's ``dt``) and :func:`static_timebase` (a stateless block that fits a loop of
  either kind).
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from .names import TIMEBASES  # the two timebases of a block (defined where --help reads it)

__all__ = [
    "as_vector",
    "as_real_scalar",
    "as_integer",
    "as_positive_scalar",
    "diagonal_gain",
    "step_count",
    "EntryCheck",
    "TIMEBASES",
    "timebase_dt",
    "static_timebase",
]


def as_vector(
    value: ArrayLike, n: int, name: str, *, positive: bool = False, nonnegative: bool = False
) -> np.ndarray:
    """Return ``value`` as a float vector of length ``n`` (a scalar is broadcast).

    Parameters
    ----------
    value : array_like
        Scalar or sequence of length ``n``.
    n : int
        Required length.
    name : str
        Name used in the error message.
    positive, nonnegative : bool
        Require every entry > 0 (or ≥ 0).
    """
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have shape ({n},); got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite; got {arr}")
    if positive and np.any(arr <= 0):
        raise ValueError(f"{name} must be > 0 in every entry; got {arr}")
    if nonnegative and np.any(arr < 0):
        raise ValueError(f"{name} must be >= 0 in every entry; got {arr}")
    return arr


def as_real_scalar(value: float, name: str) -> float:
    """Return ``value`` as a finite float, else raise a ValueError naming it.

    Parameters
    ----------
    value : float
        The value.
    name : str
        Name used in the message.
    """
    try:
        val = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number; got {value!r}") from None
    if not np.isfinite(val):
        raise ValueError(f"{name} must be finite; got {value!r}")
    return val


def as_integer(value: int, name: str, *, minimum: int = 1) -> int:
    """Return ``value`` as an int >= ``minimum``; bools and floats (even 2.0) are refused.

    Parameters
    ----------
    value : int
        The value.
    name : str
        Name used in the message.
    minimum : int, optional
        Smallest value allowed.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}; got {value!r}")
    return int(value)


def as_positive_scalar(value: float, name: str) -> float:
    """Return ``value`` as a finite float > 0, else raise a ValueError naming it (the
    arguments are those of :func:`as_real_scalar`)."""
    val = float(value)
    if not np.isfinite(val) or val <= 0:
        raise ValueError(f"{name} must be a finite number > 0; got {value!r}")
    return val


def diagonal_gain(value: ArrayLike, n: int, name: str) -> np.ndarray:
    """Return the diagonal of a positive diagonal gain given as scalar, vector or matrix.

    A full matrix is accepted only if it is diagonal (the PPB proof uses
    ηΛ₁η⁻¹ = Λ₁, which needs Λ₁ diagonal).

    Parameters
    ----------
    value : array_like
        Scalar, vector of length n or n × n diagonal matrix.
    n : int
        Dimension.
    name : str
        Name used in the message.
    """
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 2:
        if arr.shape != (n, n):
            raise ValueError(f"{name} must be {n}x{n}; got shape {arr.shape}")
        if np.any(arr - np.diag(np.diag(arr))):
            raise ValueError(
                f"{name} must be diagonal (the stability proof needs a diagonal gain); "
                f"got off-diagonal entries in {arr.tolist()}"
            )
        arr = np.diag(arr)
    return as_vector(arr, n, name, positive=True)


def step_count(duration: float, h: float, name: str, *, minimum: int = 1) -> int:
    """Return ``duration / h`` as an int, or raise if it is not a whole number of steps.

    Parameters
    ----------
    duration : float
        A duration [s] (a learning interval, a delay).
    h : float
        The step [s].
    name : str
        Name used in the error message.
    minimum : int, optional
        Fewest steps allowed (0 lets a delay channel pass through).
    """
    ratio = duration / h
    count = int(round(ratio))
    if count < minimum or abs(ratio - count) > 1e-9 * max(1.0, ratio):
        raise ValueError(
            f"{name} = {duration!r} s must be a whole multiple of the step h = {h!r} s "
            f"(ratio {ratio:.6g}); choose h = {name}/N for an integer N >= {max(minimum, 1)}"
        )
    return count


@dataclass(frozen=True)
class EntryCheck:
    """A parameter check, ``check(value, key) -> array``: finite entries, optionally > 0 / ≥ 0.

    A scalar passes as a scalar (the layout broadcasts it to the entry's shape); the shape
    itself is checked by the layout.

    Parameters
    ----------
    positive, nonnegative : bool, optional
        Require every entry > 0 (or ≥ 0).
    """

    positive: bool = False
    nonnegative: bool = False

    def __call__(self, value, key: str) -> np.ndarray:
        """Return ``value`` as a float array, or raise ValueError naming ``key``.

        Parameters
        ----------
        value : array_like
            The value.
        key : str
            The parameter's key.
        """
        arr = np.asarray(value, dtype=float)
        as_vector(arr.reshape(-1), arr.size, key, positive=self.positive,
                  nonnegative=self.nonnegative)  # fmt: skip
        return arr




def timebase_dt(timebase: str, h: float | None):
    """python-control ``dt`` of a block: 0 for continuous, ``h`` for sampled.

    Parameters
    ----------
    timebase : {'continuous', 'sampled'}
        The block's timebase.
    h : float or None
        Sample time [s] (sampled).
    """
    if timebase == "continuous":
        return 0
    if timebase == "sampled":
        if h is None or not np.isfinite(h) or not h > 0:
            raise ValueError(f"a sampled block needs a sample time h > 0 [s]; got {h!r}")
        return float(h)
    raise ValueError(f"timebase must be one of {TIMEBASES}; got {timebase!r}")


def static_timebase(sys: ct.InputOutputSystem) -> ct.InputOutputSystem:
    """Mark a stateless block timebase-free (dt = None), so it fits a loop of either kind.

    :func:`~ftcblocks.kernels.kernel_system` does it already for ``dt=None``; this is for a
    block made otherwise (``ct.nlsys`` defaults to continuous).

    Parameters
    ----------
    sys : InputOutputSystem
        A block without states.
    """
    if sys.nstates:
        raise ValueError(
            f"{sys.name}: only a stateless block can be timebase-free; it has {sys.nstates} "
            "states (give it dt = 0 or the loop's h)"
        )
    sys.dt = None
    return sys
