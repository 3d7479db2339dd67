"""Prescribed performance bound (spec §5).

Performance function φᵢ(t) = (φᵢ₀ − φᵢ∞) e^{−δᵢ t} + φᵢ∞, and the bound
−ϕ̲ᵢ φᵢ(t) < e₁ᵢ(t) < ϕ̄ᵢ φᵢ(t) on the tracking error e₁ = y − y_d.  The error is mapped
to an unconstrained γ through β = e/φ, γ = M⁻¹(β), with

    M(γ)  = [ϕ̄ e^{γ+ε} − ϕ̲ e^{−(γ+ε)}] / [e^{γ+ε} + e^{−(γ+ε)}],   ε = ½ ln(ϕ̲/ϕ̄),
    M⁻¹(β) = ½ ln(ϕ̄β + ϕ̄ϕ̲) − ½ ln(ϕ̄ϕ̲ − ϕ̲β),
    γ̇ = η (ė − e φ̇/φ),  η = (ϕ̲ + ϕ̄) / (2 φ (β + ϕ̲)(ϕ̄ − β)) > 0.

With ϕ̲ = ϕ̄ = 1: M = tanh, γ = artanh(e/φ), η⁻¹ = φ − e²/φ.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ._batch import column
from ._validation import as_vector

__all__ = [
    "PerformanceFunction",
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
        return -self.lower[:, None] * phi, self.upper[:, None] * phi

    def check_initial_error(self, e0: ArrayLike) -> None:
        """Raise ValueError if the initial error is not strictly inside the bound at t = 0.

        Parameters
        ----------
        e0 : array_like, shape (3,)
            Initial tracking error e₁(0) = y(0) − y_d(0) [rad].
        """
        e0 = as_vector(e0, 3, "initial tracking error")
        lo, hi = -self.lower * self.phi0, self.upper * self.phi0
        outside = (e0 <= lo) | (e0 >= hi)
        if np.any(outside):
            i = int(np.argmax(outside))
            raise ValueError(
                f"the initial tracking error on axis {i} is {e0[i]:.6g} rad, outside the "
                f"prescribed bound ({lo[i]:.6g}, {hi[i]:.6g}) at t = 0; the transformation "
                f"M^-1 is undefined there. Increase phi0 above {abs(e0[i]):.6g} / scale factor "
                "or start closer to the reference"
            )

    def params(self, prefix: str) -> dict:
        """Parameter dict for a block, keys ``prefix + '.' + name``."""
        return {
            f"{prefix}.phi0": self.phi0,
            f"{prefix}.phi_inf": self.phi_inf,
            f"{prefix}.delta": self.delta,
            f"{prefix}.lower": self.lower,
            f"{prefix}.upper": self.upper,
        }


def performance_function(t, phi0, phi_inf, delta):
    """φ(t), φ̇(t), φ̈(t) of φ = (φ₀ − φ∞) e^{−δt} + φ∞.

    Parameters
    ----------
    t : float or ndarray
        Time [s].
    phi0, phi_inf, delta : ndarray
        Parameters (broadcast against ``t``).
    """
    decay = (phi0 - phi_inf) * np.exp(-delta * t)
    return decay + phi_inf, -delta * decay, delta * delta * decay


def _epsilon(lower, upper):
    return 0.5 * np.log(lower / upper)


def transform(gamma, lower, upper):
    """M(γ), mapping ℝ onto (−ϕ̲, ϕ̄); M(0) = 0.

    Parameters
    ----------
    gamma : ndarray
        Transformed error.
    lower, upper : ndarray
        Scale factors ϕ̲, ϕ̄.
    """
    lower, upper = column(lower, gamma), column(upper, gamma)
    g = gamma + _epsilon(lower, upper)
    # Divided through by e^{|g|} so that large |γ| cannot overflow.
    e2 = np.exp(-2.0 * np.abs(g))
    pos = (upper - lower * e2) / (1.0 + e2)
    neg = (upper * e2 - lower) / (e2 + 1.0)
    return np.where(g >= 0, pos, neg)


def inverse_transform(beta, lower, upper):
    """γ = M⁻¹(β) = ½ ln(ϕ̄β + ϕ̄ϕ̲) − ½ ln(ϕ̄ϕ̲ − ϕ̲β), defined for −ϕ̲ < β < ϕ̄.

    Parameters
    ----------
    beta : ndarray
        Normalized error e/φ.
    lower, upper : ndarray
        Scale factors ϕ̲, ϕ̄.
    """
    lower, upper = column(lower, beta), column(upper, beta)
    return 0.5 * np.log(upper * beta + upper * lower) - 0.5 * np.log(upper * lower - lower * beta)


def eta(beta, phi, lower, upper):
    """η = (ϕ̲ + ϕ̄) / (2φ(β + ϕ̲)(ϕ̄ − β)), so that γ̇ = η(ė − e φ̇/φ).

    Parameters
    ----------
    beta : ndarray
        Normalized error e/φ.
    phi : ndarray
        Performance function φ(t).
    lower, upper : ndarray
        Scale factors ϕ̲, ϕ̄.
    """
    lower, upper = column(lower, beta), column(upper, beta)
    return (lower + upper) / (2.0 * phi * (beta + lower) * (upper - beta))


def eta_inverse(e, phi, lower, upper):
    """h = η⁻¹ = 2(e + ϕ̲φ)(ϕ̄φ − e) / ((ϕ̲ + ϕ̄)φ), finite at and beyond the bound.

    Parameters
    ----------
    e : ndarray
        Tracking error.
    phi : ndarray
        Performance function φ(t).
    lower, upper : ndarray
        Scale factors ϕ̲, ϕ̄.
    """
    lower, upper = column(lower, e), column(upper, e)
    return 2.0 * (e + lower * phi) * (upper * phi - e) / ((lower + upper) * phi)


def eta_inverse_rate(e, e_dot, phi, phi_dot, lower, upper, *, h=None):
    """ḣ, the time derivative of :func:`eta_inverse` (spec §5).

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
    lower, upper = column(lower, e), column(upper, e)
    if h is None:
        h = eta_inverse(e, phi, lower, upper)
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
