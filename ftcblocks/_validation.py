"""Argument checks shared by the blocks (each check written once)."""

from __future__ import annotations

import numbers

import numpy as np
from numpy.typing import ArrayLike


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
    """Return ``value`` as a finite float, else raise a ValueError naming it."""
    try:
        val = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number; got {value!r}") from None
    if not np.isfinite(val):
        raise ValueError(f"{name} must be finite; got {value!r}")
    return val


def as_integer(value: int, name: str, *, minimum: int = 1) -> int:
    """Return ``value`` as an int >= ``minimum``; bools and floats (even 2.0) are refused."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}; got {value!r}")
    return int(value)


def as_positive_scalar(value: float, name: str) -> float:
    """Return ``value`` as a finite float > 0, else raise a ValueError naming it."""
    val = float(value)
    if not np.isfinite(val) or val <= 0:
        raise ValueError(f"{name} must be a finite number > 0; got {value!r}")
    return val


def diagonal_gain(value: ArrayLike, n: int, name: str) -> np.ndarray:
    """Return the diagonal of a positive diagonal gain given as scalar, vector or matrix.

    A full matrix is accepted only if it is diagonal (the PPB proof uses
    ηΛ₁η⁻¹ = Λ₁, which needs Λ₁ diagonal).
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


TIMEBASES = ("continuous", "sampled")


def timebase_dt(timebase: str, h: float | None):
    """python-control ``dt`` of a block: 0 for continuous, ``h`` for sampled."""
    if timebase == "continuous":
        return 0
    if timebase == "sampled":
        if h is None or not np.isfinite(h) or not h > 0:
            raise ValueError(f"a sampled block needs a sample time h > 0 [s]; got {h!r}")
        return float(h)
    raise ValueError(f"timebase must be one of {TIMEBASES}; got {timebase!r}")
