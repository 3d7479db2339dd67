"""Backstepping fault-tolerant controllers (spec §5): with and without the prescribed bound.

PPB law, with e₁ = y − y_d, β = e₁/φ, z₁ = γ = M⁻¹(β), η from :mod:`ftcblocks.performance`:

    α₁ = −Λ₁ η⁻¹ z₁ + ẏ_d + φ⁻¹ φ̇ e₁,        z₂ = χ₂ − α₁,
    u  = J⁺ [ −η z₁ − f(χ) − d̂ + α̇₁ − Λ₂ z₂ − ν sgn(z₂) ],

with α̇₁ computed analytically from χ and t (no χ̈ needed; spec §5).  The closed loop is
ż₁ = −Λ₁z₁ + ηz₂, ż₂ = −ηz₁ − Λ₂z₂ − ν sgn z₂ + d̃.

Without PPB (the paper's comparison): z₁ = e₁, η → I, α₁ = −Λ₁e₁ + ẏ_d,
α̇₁ = −Λ₁(χ₂ − ẏ_d) + ÿ_d.

The robust term is ``sgn(z₂)`` (default) or the boundary layer ``tanh(z₂/ε)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from ._batch import column
from ._validation import as_positive_scalar, diagonal_gain, timebase_dt
from .errors import BoundViolationError
from .performance import (
    PerformanceFunction,
    eta_inverse,
    eta_inverse_rate,
    inverse_transform,
    performance_function,
)
from .plant import PlantModel, attitude_f, thruster_pseudo_inverse
from .signals import signal_names

__all__ = [
    "ControllerGains",
    "robust_term",
    "ppb_virtual_control",
    "backstepping_virtual_control",
    "control_input",
    "check_inside_bound",
    "ppb_controller",
    "backstepping_controller",
    "CONTROLLER_INPUTS",
]

ROBUST_TERMS = ("sgn", "tanh")


@dataclass(frozen=True)
class ControllerGains:
    """Gains of the backstepping laws.

    Parameters
    ----------
    lambda1 : array_like
        Λ₁, diagonal (scalar, diagonal vector or diagonal matrix), > 0.
    lambda2 : array_like
        Λ₂, diagonal, > 0.
    nu : float
        Robust gain ν = ν₀ + ν₁ > 0.
    robust : {'sgn', 'tanh'}
        Robust term: true ``sgn(z₂)`` or the boundary layer ``tanh(z₂/ε)``.
    epsilon : float
        Boundary-layer width ε > 0 (used when ``robust='tanh'``).
    """

    lambda1: ArrayLike = 0.6
    lambda2: ArrayLike = 10.0
    nu: float = 0.5
    robust: str = "sgn"
    epsilon: float = 0.05

    def __post_init__(self):
        object.__setattr__(self, "lambda1", diagonal_gain(self.lambda1, 3, "lambda1"))
        object.__setattr__(self, "lambda2", diagonal_gain(self.lambda2, 3, "lambda2"))
        object.__setattr__(self, "nu", as_positive_scalar(self.nu, "nu"))
        if self.robust not in ROBUST_TERMS:
            raise ValueError(f"robust must be one of {ROBUST_TERMS}; got {self.robust!r}")
        object.__setattr__(self, "epsilon", as_positive_scalar(self.epsilon, "epsilon"))

    def params(self, prefix: str) -> dict:
        """Parameter dict for a controller block, keys ``prefix + '.' + name``."""
        return {
            f"{prefix}.lambda1": self.lambda1,
            f"{prefix}.lambda2": self.lambda2,
            f"{prefix}.nu": self.nu,
            f"{prefix}.epsilon": self.epsilon,
        }


def robust_term(z2, kind: str, epsilon: float):
    """``sgn(z₂)`` or ``tanh(z₂/ε)``.

    Parameters
    ----------
    z2 : ndarray
        Second backstepping error.
    kind : {'sgn', 'tanh'}
        Which term.
    epsilon : float
        Boundary-layer width (``'tanh'`` only).
    """
    if kind == "sgn":
        return np.sign(z2)
    return np.tanh(z2 / epsilon)


def check_inside_bound(t: float, e, phi, lower, upper) -> None:
    """Raise :class:`BoundViolationError` if any e is outside (−ϕ̲φ, ϕ̄φ).

    Parameters
    ----------
    t : float
        Time [s].
    e : ndarray
        Tracking error, shape (3,) or (3, B).
    phi : ndarray
        Performance function at ``t``.
    lower, upper : ndarray
        Scale factors.
    """
    lo, hi = -column(lower, e) * phi, column(upper, e) * phi
    inside = (e > lo) & (e < hi)
    if not inside.all():
        outside = ~inside
        idx = tuple(np.argwhere(outside)[0])
        axis = int(idx[0])
        run = int(idx[1]) if np.ndim(e) == 2 else None
        err = float(e[idx])
        lo_i = float(np.broadcast_to(lo, np.shape(e))[idx])
        hi_i = float(np.broadcast_to(hi, np.shape(e))[idx])
        edge = hi_i if err >= hi_i or not np.isfinite(err) else lo_i
        where = f" (run {run})" if run is not None else ""
        raise BoundViolationError(
            f"the tracking error left the prescribed bound at t = {t:.6g} s on axis {axis}"
            f"{where}: e = {err:.6g} rad, bound ({lo_i:.6g}, {hi_i:.6g}) rad, "
            f"beyond it by {abs(err) - abs(edge):.3g} rad",
            time=t,
            axis=axis,
            error=err,
            bound=edge,
            run=run,
        )


def ppb_virtual_control(
    t, e, e_dot, yd_dot, yd_ddot, lambda1, phi0, phi_inf, delta, lower, upper, *, check=False
):
    """PPB virtual control: returns (z₁, η, α₁, α̇₁).

    Parameters
    ----------
    t : float
        Time [s].
    e, e_dot : ndarray
        Tracking error e₁ = y − y_d and its rate ė₁ = χ₂ − ẏ_d.
    yd_dot, yd_ddot : ndarray
        Reference rate and acceleration.
    lambda1 : ndarray
        Diagonal of Λ₁.
    phi0, phi_inf, delta, lower, upper : ndarray
        Performance-function parameters (see :class:`PerformanceFunction`).
    check : bool, optional
        First raise :class:`BoundViolationError` if ``e`` is outside the bound (γ would be
        undefined); otherwise such entries come out NaN.
    """
    phi0, phi_inf, delta = (column(p, e) for p in (phi0, phi_inf, delta))
    lambda1 = column(lambda1, e)
    phi, phi_dot, phi_ddot = performance_function(t, phi0, phi_inf, delta)
    if check:
        check_inside_bound(t, e, phi, lower, upper)
    beta = e / phi
    z1 = inverse_transform(beta, lower, upper)
    h = eta_inverse(e, phi, lower, upper)
    eta_ = 1.0 / h  # = eta(beta, phi, lower, upper), one formula fewer per call
    h_dot = eta_inverse_rate(e, e_dot, phi, phi_dot, lower, upper, h=h)
    z1_dot = eta_ * (e_dot - phi_dot * e / phi)
    alpha1 = -lambda1 * h * z1 + yd_dot + phi_dot / phi * e
    alpha1_dot = (
        -lambda1 * (h_dot * z1 + h * z1_dot)
        + yd_ddot
        + (phi_ddot / phi - phi_dot**2 / phi**2) * e
        + phi_dot / phi * e_dot
    )
    return z1, eta_, alpha1, alpha1_dot


def backstepping_virtual_control(e, e_dot, yd_dot, yd_ddot, lambda1):
    """No-PPB virtual control: returns (z₁, η, α₁, α̇₁) with z₁ = e₁ and η = 1.

    Parameters
    ----------
    e, e_dot : ndarray
        Tracking error and its rate.
    yd_dot, yd_ddot : ndarray
        Reference rate and acceleration.
    lambda1 : ndarray
        Diagonal of Λ₁.
    """
    lambda1 = column(lambda1, e)
    return e, np.ones_like(e), -lambda1 * e + yd_dot, -lambda1 * e_dot + yd_ddot


def control_input(
    z1, eta_, alpha1, alpha1_dot, chi2, f, dhat, lambda2, nu, robust, epsilon, J_pinv
):
    """u = J⁺[−η z₁ − f − d̂ + α̇₁ − Λ₂ z₂ − ν ρ(z₂)], z₂ = χ₂ − α₁, ρ = sgn or tanh(·/ε).

    Parameters
    ----------
    z1, eta_, alpha1, alpha1_dot : ndarray
        From :func:`ppb_virtual_control` or :func:`backstepping_virtual_control`.
    chi2 : ndarray
        Measured rates.
    f : ndarray
        Model drift f(χ).
    dhat : ndarray
        Disturbance estimate.
    lambda2 : ndarray
        Diagonal of Λ₂.
    nu : float
        Robust gain.
    robust : {'sgn', 'tanh'}
        Robust term.
    epsilon : float
        Boundary-layer width.
    J_pinv : ndarray, shape (m, 3)
        Pseudo-inverse of the nominal thruster matrix.
    """
    z2 = chi2 - alpha1
    accel = (
        -eta_ * z1
        - f
        - dhat
        + alpha1_dot
        - column(lambda2, z2) * z2
        - nu * robust_term(z2, robust, epsilon)
    )
    return J_pinv @ accel


#: Inputs every controller block takes, in order.
CONTROLLER_INPUTS = (
    signal_names("chi1", 3)
    + signal_names("chi2", 3)
    + signal_names("dhat", 3)
    + signal_names("yd", 3)
    + signal_names("yd_dot", 3)
    + signal_names("yd_ddot", 3)
)


def _controller_block(virtual, gains, model, *, timebase, h, name, extra_params):
    gains = ControllerGains() if gains is None else gains
    model = PlantModel() if model is None else model
    m = model.n_thrusters
    J_pinv = thruster_pseudo_inverse(model.J)
    gain_keys = [f"{name}.{key}" for key in ("lambda1", "lambda2", "nu", "epsilon")]
    model_keys = [f"{name}.{key}" for key in ("k", "omega0", "sigma")]
    robust = gains.robust

    def out(t, x, u, params):
        chi1, chi2, dhat, yd, yd_dot, yd_ddot = (u[3 * i : 3 * i + 3] for i in range(6))
        lambda1, lambda2, nu, epsilon = (params[key] for key in gain_keys)
        k, omega0, sigma = (params[key] for key in model_keys)
        z1, eta_, alpha1, alpha1_dot = virtual(
            t, chi1 - yd, chi2 - yd_dot, yd_dot, yd_ddot, lambda1, params
        )
        f = attitude_f(chi1, chi2, k, omega0, sigma)
        return control_input(
            z1, eta_, alpha1, alpha1_dot, chi2, f, dhat, lambda2, nu, robust, epsilon, J_pinv
        )

    params = {**gains.params(name), **model.params(name), **extra_params}
    params.pop(f"{name}.J")  # J enters through J⁺, fixed at build time
    return ct.nlsys(
        None,
        out,
        inputs=CONTROLLER_INPUTS,
        outputs=signal_names("u", m),
        params=params,
        name=name,
        dt=timebase_dt(timebase, h),
    )


def ppb_controller(
    performance: PerformanceFunction | None = None,
    gains: ControllerGains | None = None,
    *,
    model: PlantModel | None = None,
    timebase: str = "sampled",
    h: float | None = 1e-3,
    on_violation: str = "raise",
    name: str = "controller",
) -> ct.NonlinearIOSystem:
    """The prescribed-performance backstepping fault-tolerant controller.

    Parameters
    ----------
    performance : PerformanceFunction, optional
        The prescribed bound (the paper's if omitted).
    gains : ControllerGains, optional
        Λ₁, Λ₂, ν and the robust term (the project's [G] defaults if omitted).
    model : PlantModel, optional
        Nominal model for f(χ) and J⁺.
    timebase : {'sampled', 'continuous'}
        Timebase of the block.
    h : float, optional
        Sample time [s] for ``'sampled'``.
    on_violation : {'raise', 'nan'}
        When the tracking error is outside the bound, γ is undefined: ``'raise'`` stops the
        run with :class:`~ftcblocks.errors.BoundViolationError` (time, axis, excess);
        ``'nan'`` returns NaN thrust (for batch engines that mark the run failed).
    name : str, optional
        Block name; parameter keys ``name + '.lambda1'``, ``'.lambda2'``, ``'.nu'``,
        ``'.epsilon'``, ``'.phi0'``, ``'.phi_inf'``, ``'.delta'``, ``'.lower'``,
        ``'.upper'``, ``'.k'``, ``'.omega0'``, ``'.sigma'``.

    Returns
    -------
    NonlinearIOSystem
        Static block, inputs :data:`CONTROLLER_INPUTS` (``chi1``, ``chi2``, ``dhat``, ``yd``,
        ``yd_dot``, ``yd_ddot``), outputs ``u[0..m-1]``.
    """
    performance = PerformanceFunction() if performance is None else performance
    if on_violation not in ("raise", "nan"):
        raise ValueError(f"on_violation must be 'raise' or 'nan'; got {on_violation!r}")
    perf_keys = [f"{name}.{key}" for key in ("phi0", "phi_inf", "delta", "lower", "upper")]

    def virtual(t, e, e_dot, yd_dot, yd_ddot, lambda1, params):
        phi0, phi_inf, delta, lower, upper = (params[key] for key in perf_keys)
        if on_violation == "raise":
            return ppb_virtual_control(
                t,
                e,
                e_dot,
                yd_dot,
                yd_ddot,
                lambda1,
                phi0,
                phi_inf,
                delta,
                lower,
                upper,
                check=True,
            )
        # Outside the bound γ is undefined: NaN thrust marks the run, without warnings.
        with np.errstate(invalid="ignore", divide="ignore"):
            return ppb_virtual_control(
                t, e, e_dot, yd_dot, yd_ddot, lambda1, phi0, phi_inf, delta, lower, upper
            )

    return _controller_block(
        virtual,
        gains,
        model,
        timebase=timebase,
        h=h,
        name=name,
        extra_params=performance.params(name),
    )


def backstepping_controller(
    gains: ControllerGains | None = None,
    *,
    model: PlantModel | None = None,
    timebase: str = "sampled",
    h: float | None = 1e-3,
    name: str = "controller",
) -> ct.NonlinearIOSystem:
    """The backstepping fault-tolerant controller without the prescribed bound.

    Parameters
    ----------
    gains : ControllerGains, optional
        Λ₁, Λ₂, ν and the robust term.
    model : PlantModel, optional
        Nominal model for f(χ) and J⁺.
    timebase : {'sampled', 'continuous'}
        Timebase of the block.
    h : float, optional
        Sample time [s] for ``'sampled'``.
    name : str, optional
        Block name.

    Returns
    -------
    NonlinearIOSystem
        Static block with the same signals as :func:`ppb_controller`.
    """

    def virtual(t, e, e_dot, yd_dot, yd_ddot, lambda1, params):
        return backstepping_virtual_control(e, e_dot, yd_dot, yd_ddot, lambda1)

    return _controller_block(
        virtual, gains, model, timebase=timebase, h=h, name=name, extra_params={}
    )
