"""Backstepping fault-tolerant controllers (:doc:`/model`): with and without the prescribed bound.

PPB law, with e₁ = y − y_d, β = e₁/φ, z₁ = γ = M⁻¹(β), η from :mod:`ftcblocks.performance`:

    α₁ = −Λ₁ η⁻¹ z₁ + ẏ_d + φ⁻¹ φ̇ e₁,        z₂ = χ₂ − α₁,
    u  = J⁺ [ −η z₁ − f(χ) − d̂ + α̇₁ − Λ₂ z₂ − ν sgn(z₂) ],

with α̇₁ computed analytically from χ and t (no χ̈ needed):

    α̇₁ = −Λ₁(ḣ z₁ + h ż₁) + ÿ_d + (φ̈/φ − φ̇²/φ²) e₁ + (φ̇/φ) ė₁,   h = η⁻¹,
    ż₁ = η (ė₁ − e₁ φ̇/φ).

The closed loop is ż₁ = −Λ₁z₁ + ηz₂, ż₂ = −ηz₁ − Λ₂z₂ − ν sgn z₂ + d̃.

Without PPB (the paper's comparison): z₁ = e₁, η → I, α₁ = −Λ₁e₁ + ẏ_d,
α̇₁ = −Λ₁(χ₂ − ẏ_d) + ÿ_d.

The robust term is ``sgn(z₂)`` (default) or the boundary layer ``tanh(z₂/ε)``.

Parameters: the gains ``controller.lambda1``, ``.lambda2``, ``.nu``, ``.epsilon`` (the block's
name as prefix); the bound ``performance.*`` (shared with the monitor); the nominal model
``model.k``, ``model.omega0``, ``model.sigma``, ``model.J``, each falling back to the true
plant's ``plant.*`` key, so a deliberate model mismatch is ``params={"model.J": J_nominal}``.
J⁺ = Jᵀ(JJᵀ)⁻¹ is derived from the nominal J when the parameters are packed, so a batch over
J gives each run its own J⁺.

Outside the bound γ is undefined: the PPB kernel returns ``BOUND_LOST`` with the axis, the
error and the edge it crossed; the block raises :class:`~ftcblocks.errors.BoundViolationError`
from it and the engines record it per run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from ._validation import as_positive_scalar, diagonal_gain, timebase_dt
from .kernels import (
    BOUND_LOST,
    OK,
    Kernel,
    Param,
    ParamLayout,
    inline_kernel,
    kernel,
    kernel_system,
)
from .performance import (
    PERF_DELTA,
    PERF_LOWER,
    PERF_PHI0,
    PERF_PHI_INF,
    PERF_SIZE,
    PERF_UPPER,
    PerformanceFunction,
    band_edges,
    decay_factors,
    eta_inverse_rate_value,
    eta_inverse_value,
    m_inverse,
    performance_params,
    phi_terms_of,
)
from .plant import PlantModel, attitude_f_terms, model_params
from .signals import signal_names

__all__ = [
    "ControllerGains",
    "ROBUST_TERMS",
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
        """Parameter dict for a controller block, keys ``prefix + '.' + name``.

        Parameters
        ----------
        prefix : str
            The block's name.
        """
        return {
            f"{prefix}.lambda1": self.lambda1,
            f"{prefix}.lambda2": self.lambda2,
            f"{prefix}.nu": self.nu,
            f"{prefix}.epsilon": self.epsilon,
        }


#: Inputs every controller block takes, in order.
CONTROLLER_INPUTS = (
    signal_names("chi1", 3)
    + signal_names("chi2", 3)
    + signal_names("dhat", 3)
    + signal_names("yd", 3)
    + signal_names("yd_dot", 3)
    + signal_names("yd_ddot", 3)
)

# Parameter vector: λ₁ (3), λ₂ (3), ν, ε, robust (0 sgn, 1 tanh), [the bound (16), PPB only],
# then the nominal model k (3), ω₀, σ, J (3m), J⁺ (3m).
_P_L1, _P_L2, _P_NU, _P_EPS, _P_ROBUST, _P_PERF = 0, 3, 6, 7, 8, 9
_MODEL_PPB, _MODEL_BS = _P_PERF + PERF_SIZE, _P_PERF


@inline_kernel
def _axis_acceleration(u, p, i, f, z1, eta_, alpha1, alpha1_dot):
    """−η z₁ − f − d̂ + α̇₁ − Λ₂ z₂ − ν ρ(z₂) on axis i, z₂ = χ₂ − α₁, ρ = sgn or tanh(·/ε)."""
    z2 = u[3 + i] - alpha1
    if p[_P_ROBUST] != 0.0:
        rho = math.tanh(z2 / p[_P_EPS])
    else:
        rho = 1.0 if z2 > 0 else (-1.0 if z2 < 0 else 0.0)
    return -eta_ * z1 - f - u[6 + i] + alpha1_dot - p[_P_L2 + i] * z2 - p[_P_NU] * rho


@inline_kernel
def _nominal_drift(u, p, model):
    """f(χ) of the nominal model at p[model:], χ = u[0:6]."""
    return attitude_f_terms(
        u[0], u[1], u[2], u[3], u[4], u[5],
        p[model], p[model + 1], p[model + 2], p[model + 3], p[model + 4],
    )  # fmt: skip


@inline_kernel
def _thrust(a0, a1, a2, p, model, y):
    """y = J⁺ (a0, a1, a2), J⁺ (m × 3, C order) following the nominal J."""
    m = y.size
    pinv = model + 5 + 3 * m
    for j in range(m):
        acc = 0.0
        acc += p[pinv + 3 * j] * a0
        acc += p[pinv + 3 * j + 1] * a1
        acc += p[pinv + 3 * j + 2] * a2
        y[j] = acc


@inline_kernel
def _ppb_axis(decay_factor, u, p, i, f, info):
    """(status, the axis's acceleration term) of the PPB law; BOUND_LOST outside the band."""
    e = u[i] - u[9 + i]
    lower, upper = p[_P_PERF + PERF_LOWER + i], p[_P_PERF + PERF_UPPER + i]
    phi, phi_dot, phi_ddot = phi_terms_of(
        decay_factor, p[_P_PERF + PERF_PHI0 + i], p[_P_PERF + PERF_PHI_INF + i],
        p[_P_PERF + PERF_DELTA + i],
    )  # fmt: skip
    lo, hi = band_edges(phi, lower, upper)
    if not (e > lo and e < hi):
        info[0] = i
        info[1] = e
        info[2] = hi if (e >= hi or not math.isfinite(e)) else lo
        return BOUND_LOST, 0.0
    e_dot = u[3 + i] - u[12 + i]
    yd_dot, yd_ddot = u[12 + i], u[15 + i]
    lam1 = p[_P_L1 + i]
    z1 = m_inverse(e / phi, lower, upper)
    h = eta_inverse_value(e, phi, lower, upper)
    eta_ = 1.0 / h
    h_dot = eta_inverse_rate_value(e, e_dot, phi, phi_dot, lower, upper, h)
    z1_dot = eta_ * (e_dot - phi_dot * e / phi)
    alpha1 = -lam1 * h * z1 + yd_dot + phi_dot / phi * e
    alpha1_dot = (
        -lam1 * (h_dot * z1 + h * z1_dot)
        + yd_ddot
        + (phi_ddot / phi - phi_dot**2 / phi**2) * e
        + phi_dot / phi * e_dot
    )
    return OK, _axis_acceleration(u, p, i, f, z1, eta_, alpha1, alpha1_dot)


@kernel
def ppb_output(t, x, u, p, y, info):
    """PPB controller kernel: the thrust command, or BOUND_LOST outside the bound.

    γ is undefined outside the band: an axis outside it stops the kernel before any
    output is written (axes in order, so ``info`` names the first one outside).
    """
    f0, f1, f2 = _nominal_drift(u, p, _MODEL_PPB)
    delta = _P_PERF + PERF_DELTA
    e0, e1, e2 = decay_factors(t, p[delta], p[delta + 1], p[delta + 2])
    code, a0 = _ppb_axis(e0, u, p, 0, f0, info)
    if code != OK:
        return code
    code, a1 = _ppb_axis(e1, u, p, 1, f1, info)
    if code != OK:
        return code
    code, a2 = _ppb_axis(e2, u, p, 2, f2, info)
    if code != OK:
        return code
    _thrust(a0, a1, a2, p, _MODEL_PPB, y)
    return OK


@inline_kernel
def _backstepping_axis(u, p, i, f):
    e = u[i] - u[9 + i]
    e_dot = u[3 + i] - u[12 + i]
    lam1 = p[_P_L1 + i]
    alpha1 = -lam1 * e + u[12 + i]
    alpha1_dot = -lam1 * e_dot + u[15 + i]
    return _axis_acceleration(u, p, i, f, e, 1.0, alpha1, alpha1_dot)


@kernel
def backstepping_output(t, x, u, p, y, info):
    """No-PPB controller kernel: z₁ = e₁, η = 1."""
    f0, f1, f2 = _nominal_drift(u, p, _MODEL_BS)
    a0 = _backstepping_axis(u, p, 0, f0)
    a1 = _backstepping_axis(u, p, 1, f1)
    a2 = _backstepping_axis(u, p, 2, f2)
    _thrust(a0, a1, a2, p, _MODEL_BS, y)
    return OK


def _check_diagonal_gain(value, key):
    return diagonal_gain(value, 3, key)


def _check_positive_scalar(value, key):
    if np.size(value) != 1:
        raise ValueError(f"{key} must be a scalar > 0; got {value!r}")
    return as_positive_scalar(np.asarray(value, dtype=float).reshape(-1)[0], key)


def _controller_block(output, gains, performance, plant, *, timebase, h, name):
    gains = ControllerGains() if gains is None else gains
    plant = PlantModel() if plant is None else plant
    m = plant.n_thrusters
    entries = [
        Param(f"{name}.lambda1", (3,), check=_check_diagonal_gain),
        Param(f"{name}.lambda2", (3,), check=_check_diagonal_gain),
        Param(f"{name}.nu", (), check=_check_positive_scalar),
        Param(f"{name}.epsilon", (), check=_check_positive_scalar),
        Param("robust", (), constant=float(ROBUST_TERMS.index(gains.robust))),
    ]
    params = gains.params(name)
    if performance is not None:
        entries += performance_params()
        params.update(performance.params())
    entries += model_params(m, plant)
    layout = ParamLayout(entries)
    kern = Kernel(name, 0, len(CONTROLLER_INPUTS), m, layout, output)
    return kernel_system(
        kern,
        inputs=CONTROLLER_INPUTS,
        outputs=signal_names("u", m),
        params=params,
        dt=timebase_dt(timebase, h),
    )


def ppb_controller(
    performance: PerformanceFunction | None = None,
    gains: ControllerGains | None = None,
    *,
    plant: PlantModel | None = None,
    timebase: str = "sampled",
    h: float | None = 1e-3,
    name: str = "controller",
) -> ct.NonlinearIOSystem:
    """The prescribed-performance backstepping fault-tolerant controller.

    Parameters
    ----------
    performance : PerformanceFunction, optional
        The prescribed bound (the paper's if omitted): defaults of the ``performance.*`` keys.
    gains : ControllerGains, optional
        Λ₁, Λ₂, ν and the robust term (the project's [G] defaults if omitted).
    plant : PlantModel, optional
        The plant the nominal model is taken from when the block is used alone (neither
        ``model.*`` nor ``plant.*`` given; the paper's if omitted).  In a diagram the plant
        block's ``plant.*`` values are read; ``params={"model.J": ...}`` makes a deliberate
        mismatch.
    timebase : {'sampled', 'continuous'}
        Timebase of the block.
    h : float, optional
        Sample time [s] for ``'sampled'``.
    name : str, optional
        Block name; the gains' keys are ``name + '.lambda1'``, ``'.lambda2'``, ``'.nu'``,
        ``'.epsilon'``.

    Returns
    -------
    KernelBlock
        Static block, inputs :data:`CONTROLLER_INPUTS` (``chi1``, ``chi2``, ``dhat``, ``yd``,
        ``yd_dot``, ``yd_ddot``), outputs ``u[0..m-1]``.  Outside the bound it raises
        :class:`~ftcblocks.errors.BoundViolationError` (time, axis, error, edge).
    """
    performance = PerformanceFunction() if performance is None else performance
    return _controller_block(
        ppb_output, gains, performance, plant, timebase=timebase, h=h, name=name
    )


def backstepping_controller(
    gains: ControllerGains | None = None,
    *,
    plant: PlantModel | None = None,
    timebase: str = "sampled",
    h: float | None = 1e-3,
    name: str = "controller",
) -> ct.NonlinearIOSystem:
    """The backstepping fault-tolerant controller without the prescribed bound.

    Parameters
    ----------
    gains : ControllerGains, optional
        Λ₁, Λ₂, ν and the robust term.
    plant : PlantModel, optional
        The plant the nominal model is taken from when the block is used alone (see
        :func:`ppb_controller`).
    timebase : {'sampled', 'continuous'}
        Timebase of the block.
    h : float, optional
        Sample time [s] for ``'sampled'``.
    name : str, optional
        Block name.

    Returns
    -------
    KernelBlock
        Static block with the same signals as :func:`ppb_controller`.
    """
    return _controller_block(
        backstepping_output, gains, None, plant, timebase=timebase, h=h, name=name
    )
