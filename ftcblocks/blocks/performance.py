"""Prescribed performance bound (equations: :doc:`/model`).

Performance function φᵢ(t) = (φᵢ₀ − φᵢ∞) e^{−δᵢ t} + φᵢ∞, and the bound
−ϕ̲ᵢ φᵢ(t) < e₁ᵢ(t) < ϕ̄ᵢ φᵢ(t) on the tracking error e₁ = y − y_d.  The error is mapped
to an unconstrained γ through β = e/φ, γ = M⁻¹(β), with

    M(γ)  = [ϕ̄ e^{γ+ε} − ϕ̲ e^{−(γ+ε)}] / [e^{γ+ε} + e^{−(γ+ε)}],   ε = ½ ln(ϕ̲/ϕ̄),
    M⁻¹(β) = ½ ln(ϕ̄β + ϕ̄ϕ̲) − ½ ln(ϕ̄ϕ̲ − ϕ̲β),
    γ̇ = η (ė − e φ̇/φ),  η = (ϕ̲ + ϕ̄) / (2 φ (β + ϕ̲)(ϕ̄ − β)) > 0.

With ϕ̲ = ϕ̄ = 1: M = tanh, γ = artanh(e/φ), η⁻¹ = φ − e²/φ.

Each formula is written once, as a compiled scalar function (:func:`phi_terms`,
:func:`band_edges`, :func:`m_transform`, :func:`m_inverse`, :func:`eta_value`,
:func:`eta_inverse_value`, :func:`eta_inverse_rate_value`) that the controller and monitor
kernels call; the numpy functions (:func:`performance_function`, :func:`inverse_transform`...)
are ufuncs over the same scalars.  The bound's parameters have one home, the keys
``performance.phi0``, ``performance.phi_inf``, ``performance.delta``, ``performance.lower``,
``performance.upper`` (:func:`performance_params`), read by the PPB controller and the monitor
alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_vector
from ..kernels import LayoutTemplate, Param, inline_kernel

__all__ = [
    "PERFORMANCE_PREFIX",
    "PerformanceFunction",
    "performance_params",
    "PERFORMANCE_PARAMS",
    "phi_terms",
    "phi_terms_of",
    "decay_factors",
    "band_edges",
    "m_transform",
    "m_inverse",
    "eta_value",
    "eta_inverse_value",
    "eta_inverse_rate_value",
    "performance_function",
    "transform",
    "inverse_transform",
    "eta",
    "eta_inverse",
    "eta_inverse_rate",
]


@dataclass(frozen=True)
class PerformanceFunction:
    """Per-axis performance function and bound scale factors.

    Parameters
    ----------
    phi0 : array_like, shape (3,)
        Initial bound φᵢ₀ [rad], > φᵢ∞.
    phi_inf : array_like, shape (3,)
        Steady bound φᵢ∞ [rad], > 0.
    delta : array_like, shape (3,)
        Decay rate δᵢ [1/s], ≥ 0.
    lower, upper : array_like, shape (3,)
        Scale factors ϕ̲ᵢ, ϕ̄ᵢ in (0, 1]: the bound is −ϕ̲φ < e < ϕ̄φ.
    """

    phi0: ArrayLike = 2.9
    phi_inf: ArrayLike = 0.1
    delta: ArrayLike = 0.2
    lower: ArrayLike = 1.0
    upper: ArrayLike = 1.0

    def __post_init__(self):
        phi0 = as_vector(self.phi0, 3, "phi0", positive=True)
        phi_inf = as_vector(self.phi_inf, 3, "phi_inf", positive=True)
        if np.any(phi0 < phi_inf):
            raise ValueError(
                f"phi0 must be >= phi_inf on every axis (a shrinking bound); "
                f"got phi0 = {phi0}, phi_inf = {phi_inf}"
            )
        delta = as_vector(self.delta, 3, "delta", nonnegative=True)
        for label, val in (("lower", self.lower), ("upper", self.upper)):
            arr = as_vector(val, 3, label, positive=True)
            if np.any(arr > 1):
                raise ValueError(f"{label} scale factors must lie in (0, 1]; got {arr}")
            object.__setattr__(self, label, arr)
        object.__setattr__(self, "phi0", phi0)
        object.__setattr__(self, "phi_inf", phi_inf)
        object.__setattr__(self, "delta", delta)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(φ, φ̇, φ̈) at time ``t``."""
        return performance_function(t, self.phi0, self.phi_inf, self.delta)

    def band(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper edges (−ϕ̲φ, ϕ̄φ) at times ``t``, shape (3, len(t))."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        phi = performance_function(
            t[None, :], self.phi0[:, None], self.phi_inf[:, None], self.delta[:, None]
        )[0]
        return _band_lo(phi, self.lower[:, None]), _band_hi(phi, self.upper[:, None])

    def check_initial_error(self, e0: ArrayLike) -> None:
        """Raise ValueError if the initial error is not strictly inside the bound at t = 0.

        Parameters
        ----------
        e0 : array_like, shape (3,)
            Initial tracking error e₁(0) = y(0) − y_d(0) [rad].
        """
        e0 = as_vector(e0, 3, "initial tracking error")
        lo, hi = _band_lo(self.phi0, self.lower), _band_hi(self.phi0, self.upper)
        outside = (e0 <= lo) | (e0 >= hi)
        if np.any(outside):
            i = int(np.argmax(outside))
            raise ValueError(
                f"the initial tracking error on axis {i} is {e0[i]:.6g} rad, outside the "
                f"prescribed bound ({lo[i]:.6g}, {hi[i]:.6g}) at t = 0; the transformation "
                f"M^-1 is undefined there. Increase phi0 above {abs(e0[i]):.6g} / scale factor "
                "or start closer to the reference"
            )

    def params(self, prefix: str = "performance") -> dict:
        """Parameter dict, keys ``prefix + '.' + name`` (``performance.phi0``...).

        Parameters
        ----------
        prefix : str, optional
            Key prefix; the blocks read ``'performance'``.
        """
        return {
            f"{prefix}.phi0": self.phi0,
            f"{prefix}.phi_inf": self.phi_inf,
            f"{prefix}.delta": self.delta,
            f"{prefix}.lower": self.lower,
            f"{prefix}.upper": self.upper,
        }


#: Prefix of the bound's parameter keys, shared by the PPB controller and the monitor.
PERFORMANCE_PREFIX = "performance"


def _check_positive(value, key):
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(f"{key} must be finite and > 0 on every axis; got {value!r}")
    return arr


def _check_nonnegative(value, key):
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"{key} must be finite and >= 0 on every axis; got {value!r}")
    return arr


def _check_scale(value, key):
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0) or np.any(arr > 1):
        raise ValueError(f"{key} scale factors must lie in (0, 1]; got {value!r}")
    return arr


def _check_shrinking(values):
    p = PERFORMANCE_PREFIX
    phi0, phi_inf = values["phi0"], values["phi_inf"]
    if np.any(phi0 < phi_inf):
        raise ValueError(
            f"{p}.phi0 must be >= {p}.phi_inf on every axis (a shrinking bound); "
            f"got phi0 = {phi0}, phi_inf = {phi_inf}"
        )
    return 0.0


#: The bound's entries of a block's parameter layout (keys relative to ``performance``); the
#: monitor's and the PPB controller's kernels read the offsets below, generated from it.
PERFORMANCE_PARAMS = LayoutTemplate(
    [
        Param("phi0", (3,), check=_check_positive),
        Param("phi_inf", (3,), check=_check_positive),
        Param("delta", (3,), check=_check_nonnegative),
        Param("lower", (3,), check=_check_scale),
        Param("upper", (3,), check=_check_scale),
        Param("shrinking", (), derive=_check_shrinking),
    ]
)


def performance_params() -> list[Param]:
    """The bound's entries of a block's parameter layout (16 floats, in this order).

    ``performance.phi0``, ``.phi_inf``, ``.delta``, ``.lower``, ``.upper`` (3 each), then a
    derived entry that checks φ₀ ≥ φ∞ at packing time (:data:`PERFORMANCE_PARAMS`).
    """
    return list(PERFORMANCE_PARAMS.build(PERFORMANCE_PREFIX).params)


#: Offsets of the bound's entries inside a block's layout, relative to its first entry.
PERF_PHI0, PERF_PHI_INF, PERF_DELTA, PERF_LOWER, PERF_UPPER = (
    PERFORMANCE_PARAMS.offset(k) for k in ("phi0", "phi_inf", "delta", "lower", "upper")
)
PERF_SIZE = PERFORMANCE_PARAMS.build(PERFORMANCE_PREFIX).size


# --- the formulas, each written once (compiled scalars) ----------------------------------


@inline_kernel
def phi_terms(t, phi0, phi_inf, delta):
    """(φ, φ̇, φ̈) at ``t`` of φ = (φ₀ − φ∞) e^{−δt} + φ∞ (scalars).

    Parameters
    ----------
    t : float
        Time [s].
    phi0, phi_inf, delta : float
        Initial bound, steady bound, decay rate.
    """
    return phi_terms_of(math.exp(-delta * t), phi0, phi_inf, delta)


@inline_kernel
def phi_terms_of(decay_factor, phi0, phi_inf, delta):
    """(φ, φ̇, φ̈) given e^{−δt} (scalars): :func:`phi_terms` with the exponential supplied.

    Parameters
    ----------
    decay_factor : float
        e^{−δt}.
    phi0, phi_inf, delta : float
        Initial bound, steady bound, decay rate.
    """
    decay = (phi0 - phi_inf) * decay_factor
    return decay + phi_inf, -delta * decay, delta * delta * decay


@inline_kernel
def decay_factors(t, delta0, delta1, delta2):
    """e^{−δᵢt} on the three axes, the exponential computed once when the rates are equal.

    Parameters
    ----------
    t : float
        Time [s].
    delta0, delta1, delta2 : float
        Decay rates of the three axes.
    """
    f0 = math.exp(-delta0 * t)
    if delta1 == delta0:
        f1 = f0
    else:
        f1 = math.exp(-delta1 * t)
    if delta2 == delta0:
        f2 = f0
    elif delta2 == delta1:
        f2 = f1
    else:
        f2 = math.exp(-delta2 * t)
    return f0, f1, f2


@inline_kernel
def band_edges(phi, lower, upper):
    """The band (−ϕ̲φ, ϕ̄φ) on the tracking error (scalars).

    Parameters
    ----------
    phi : float
        Performance function φ(t).
    lower, upper : float
        Scale factors ϕ̲, ϕ̄.
    """
    return -lower * phi, upper * phi


@inline_kernel
def m_transform(gamma, lower, upper):
    """M(γ), mapping ℝ onto (−ϕ̲, ϕ̄); M(0) = 0 (scalars).

    Parameters
    ----------
    gamma : float
        Transformed error.
    lower, upper : float
        Scale factors.
    """
    g = gamma + 0.5 * math.log(lower / upper)
    # Divided through by e^{abs(g)} so that a large γ cannot overflow.
    e2 = math.exp(-2.0 * abs(g))
    if g >= 0:
        return (upper - lower * e2) / (1.0 + e2)
    return (upper * e2 - lower) / (e2 + 1.0)


@inline_kernel
def m_inverse(beta, lower, upper):
    """γ = M⁻¹(β) = ½ ln(ϕ̄β + ϕ̄ϕ̲) − ½ ln(ϕ̄ϕ̲ − ϕ̲β), for −ϕ̲ < β < ϕ̄ (NaN outside).

    Parameters
    ----------
    beta : float
        Normalized error e/φ.
    lower, upper : float
        Scale factors.
    """
    a = upper * beta + upper * lower
    b = upper * lower - lower * beta
    if a <= 0.0 or b <= 0.0:
        return math.nan
    return 0.5 * math.log(a) - 0.5 * math.log(b)


@inline_kernel
def eta_value(beta, phi, lower, upper):
    """η = (ϕ̲ + ϕ̄) / (2φ(β + ϕ̲)(ϕ̄ − β)) (scalars).

    Parameters
    ----------
    beta : float
        Normalized error.
    phi : float
        φ(t).
    lower, upper : float
        Scale factors.
    """
    return (lower + upper) / (2.0 * phi * (beta + lower) * (upper - beta))


@inline_kernel
def eta_inverse_value(e, phi, lower, upper):
    """h = η⁻¹ = 2(e + ϕ̲φ)(ϕ̄φ − e) / ((ϕ̲ + ϕ̄)φ), finite at and beyond the bound.

    Parameters
    ----------
    e : float
        Tracking error.
    phi : float
        φ(t).
    lower, upper : float
        Scale factors.
    """
    return 2.0 * (e + lower * phi) * (upper * phi - e) / ((lower + upper) * phi)


@inline_kernel
def eta_inverse_rate_value(e, e_dot, phi, phi_dot, lower, upper, h):
    """ḣ, the time derivative of η⁻¹ (:doc:`/model`), given h = η⁻¹ at the same point.

    Parameters
    ----------
    e, e_dot : float
        Tracking error and its rate.
    phi, phi_dot : float
        φ and φ̇.
    lower, upper : float
        Scale factors.
    h : float
        :func:`eta_inverse_value` at the same point.
    """
    return (
        2.0
        / (lower + upper)
        * (
            ((upper - lower) * phi - 2.0 * e) * e_dot
            + (2.0 * lower * upper * phi + (upper - lower) * e) * phi_dot
        )
        / phi
        - h * phi_dot / phi
    )


# --- numpy forms: ufuncs over the scalars above --------------------------------------------

# Compiled on first use (one float64 loop each, the numpy forms below pass floats), never at
# import: ``import ftcblocks.performance`` compiles nothing; cache=True keeps the machine code
# for the next process.


@numba.vectorize(cache=True)
def _phi(t, phi0, phi_inf, delta):
    return phi_terms(t, phi0, phi_inf, delta)[0]


@numba.vectorize(cache=True)
def _phi_dot(t, phi0, phi_inf, delta):
    return phi_terms(t, phi0, phi_inf, delta)[1]


@numba.vectorize(cache=True)
def _phi_ddot(t, phi0, phi_inf, delta):
    return phi_terms(t, phi0, phi_inf, delta)[2]


@numba.vectorize(cache=True)
def _band_lo(phi, lower):
    return band_edges(phi, lower, 1.0)[0]


@numba.vectorize(cache=True)
def _band_hi(phi, upper):
    return band_edges(phi, 1.0, upper)[1]


@numba.vectorize(cache=True)
def _transform(gamma, lower, upper):
    return m_transform(gamma, lower, upper)


@numba.vectorize(cache=True)
def _inverse_transform(beta, lower, upper):
    return m_inverse(beta, lower, upper)


@numba.vectorize(cache=True)
def _eta(beta, phi, lower, upper):
    return eta_value(beta, phi, lower, upper)


@numba.vectorize(cache=True)
def _eta_inverse(e, phi, lower, upper):
    return eta_inverse_value(e, phi, lower, upper)


@numba.vectorize(cache=True)
def _eta_inverse_rate(e, e_dot, phi, phi_dot, lower, upper, h):
    return eta_inverse_rate_value(e, e_dot, phi, phi_dot, lower, upper, h)


def _floats(*args):
    """The arguments as float arrays: each ufunc above is compiled for float64 only."""
    return tuple(np.asarray(a, dtype=float) for a in args)


def _col(param, like):
    # A per-axis (3,) parameter against a (3, B) signal: make it a column.
    param = np.asarray(param, dtype=float)
    if np.ndim(like) == 2 and param.ndim == 1:
        return param[:, None]
    return param


def performance_function(t, phi0, phi_inf, delta):
    """φ(t), φ̇(t), φ̈(t) of φ = (φ₀ − φ∞) e^{−δt} + φ∞ (numpy form of :func:`phi_terms`).

    Parameters
    ----------
    t : float or ndarray
        Time [s].
    phi0, phi_inf, delta : ndarray
        Parameters (broadcast against ``t``).
    """
    args = _floats(t, phi0, phi_inf, delta)
    return _phi(*args), _phi_dot(*args), _phi_ddot(*args)


def transform(gamma, lower, upper):
    """M(γ), mapping ℝ onto (−ϕ̲, ϕ̄) (numpy form of :func:`m_transform`).

    Parameters
    ----------
    gamma : ndarray
        Transformed error.
    lower, upper : ndarray
        Scale factors ϕ̲, ϕ̄.
    """
    return _transform(*_floats(gamma, _col(lower, gamma), _col(upper, gamma)))


def inverse_transform(beta, lower, upper):
    """γ = M⁻¹(β), defined for −ϕ̲ < β < ϕ̄ (numpy form of :func:`m_inverse`).

    Parameters
    ----------
    beta : ndarray
        Normalized error e/φ.
    lower, upper : ndarray
        Scale factors ϕ̲, ϕ̄.
    """
    return _inverse_transform(*_floats(beta, _col(lower, beta), _col(upper, beta)))


def eta(beta, phi, lower, upper):
    """η, so that γ̇ = η(ė − e φ̇/φ) (numpy form of :func:`eta_value`).

    Parameters
    ----------
    beta : ndarray
        Normalized error e/φ.
    phi : ndarray
        Performance function φ(t).
    lower, upper : ndarray
        Scale factors ϕ̲, ϕ̄.
    """
    return _eta(*_floats(beta, phi, _col(lower, beta), _col(upper, beta)))


def eta_inverse(e, phi, lower, upper):
    """h = η⁻¹ (numpy form of :func:`eta_inverse_value`).

    Parameters
    ----------
    e : ndarray
        Tracking error.
    phi : ndarray
        Performance function φ(t).
    lower, upper : ndarray
        Scale factors ϕ̲, ϕ̄.
    """
    return _eta_inverse(*_floats(e, phi, _col(lower, e), _col(upper, e)))


def eta_inverse_rate(e, e_dot, phi, phi_dot, lower, upper, *, h=None):
    """ḣ, the time derivative of :func:`eta_inverse` (numpy form of
    :func:`eta_inverse_rate_value`).

    Parameters
    ----------
    e, e_dot : ndarray
        Tracking error and its rate.
    phi, phi_dot : ndarray
        Performance function and its rate.
    lower, upper : ndarray
        Scale factors ϕ̲, ϕ̄.
    h : ndarray, optional
        :func:`eta_inverse` at the same point, if the caller has it already.
    """
    lower, upper = _col(lower, e), _col(upper, e)
    if h is None:
        h = eta_inverse(e, phi, lower, upper)
    return _eta_inverse_rate(*_floats(e, e_dot, phi, phi_dot, lower, upper, h))
