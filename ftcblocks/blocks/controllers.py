"""Backstepping fault-tolerant controllers (:doc:`/model`): with and without the prescribed bound.

PPB law, with e₁ = y − y_d, β = e₁/φ, z₁ = γ = M⁻¹(β), η from :mod:`ftcblocks.blocks.performance`:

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

``model='rigid-body'`` gives the same laws derived for the control-affine form
χ̈₁ = F + G (J u_a + d) of :mod:`ftcblocks.blocks.affine_model`: u = J⁺ G⁻¹ [−η z₁ − F − G d̂ + α̇₁ −
Λ₂ z₂ − ν ρ(z₂)], d̂ the body-frame lumped disturbance; with F = f and G = I it is the paper's
law bit for bit.  ``saturation='auxiliary'`` adds the auxiliary system of Chen, Ge & Ren
(Automatica 47(3), 2011) driven by the saturation excess Δτ = G J (sat(u) − u) at the limit
``fault.thrust_limit``, and replaces Λ₂ z₂ by Λ₂ (z₂ − ξ).  The derivation is in the docs
(Exact-model control).

Outside the bound γ is undefined: the PPB kernel returns ``BOUND_LOST`` with the axis, the
error and the edge it crossed; the block raises :class:`~ftcblocks.errors.BoundViolationError`
from it and the engines record it per run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from .. import names
from .._validation import as_positive_scalar, as_vector, diagonal_gain, timebase_dt
from ..kernels import (
    BOUND_LOST,
    BUILD,
    OK,
    Kernel,
    LayoutTemplate,
    Param,
    _stack_scratch,
    inline_kernel,
    kernel,
    kernel_system,
)
from ..signals import signal_names
from .affine_model import (
    AFFINE_SIZE,
    MODELS,
    affine_model_defaults,
    affine_model_entries,
    affine_terms,
    model_j_offset,
)
from .performance import (
    PerformanceFunction,
    band_edges,
    decay_factors,
    eta_inverse_rate_value,
    eta_inverse_value,
    m_inverse,
    performance_params,
    phi_terms_of,
)
from .plant import (
    MODEL_ENTRIES,
    MODEL_PSEUDO_INVERSE,
    PlantModel,
    attitude_f_terms,
    model_defaults,
)
from .rigid_body import RigidBodyModel

__all__ = [
    "ControllerGains",
    "ROBUST_TERMS",
    "ppb_controller",
    "backstepping_controller",
    "CONTROLLER_INPUTS",
    "SaturationCompensator",
    "SATURATION_MODES",
    "THRUST_LIMIT_KEY",
    "check_thrust_limit",
]

ROBUST_TERMS = names.ROBUST_TERMS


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

#: Key of the per-thruster thrust limit the saturation-aware controller reads (the
#: actuator chain's own key; +inf, no limit, when the diagram does not set it).
THRUST_LIMIT_KEY = "fault.thrust_limit"


def _check_diagonal_gain(value, key):
    return diagonal_gain(value, 3, key)


def _check_positive_scalar(value, key):
    if np.size(value) != 1:
        raise ValueError(f"{key} must be a scalar > 0; got {value!r}")
    return as_positive_scalar(np.asarray(value, dtype=float).reshape(-1)[0], key)


def _check_positive_vector(value, key):
    return as_vector(value, 3, key, positive=True)


# The layouts: the gains λ₁ (3), λ₂ (3), ν, ε and the robust term's code (0 sgn, 1 tanh),
# [the bound (PPB)], then the nominal model k, ω₀, σ, J (3 × m) and J⁺ (m × 3).
_GAINS = (
    Param("lambda1", (3,), check=_check_diagonal_gain),
    Param("lambda2", (3,), check=_check_diagonal_gain),
    Param("nu", (), check=_check_positive_scalar),
    Param("epsilon", (), check=_check_positive_scalar),
    Param("robust", (), constant=BUILD),
)
_MODEL = (*MODEL_ENTRIES, MODEL_PSEUDO_INVERSE)
#: Layout templates of the paper's controllers, with and without the prescribed bound.
PPB_PARAMS = LayoutTemplate((*_GAINS, *performance_params(), *_MODEL))
BACKSTEPPING_PARAMS = LayoutTemplate((*_GAINS, *_MODEL))

_L1, _L2, _NU, _EPS, _ROBUST = (
    BACKSTEPPING_PARAMS.offset(k) for k in ("lambda1", "lambda2", "nu", "epsilon", "robust")
)
_PHI0, _PHI_INF, _DELTA, _LOWER, _UPPER = (
    PPB_PARAMS.offset(f"performance.{k}") for k in ("phi0", "phi_inf", "delta", "lower", "upper")
)
# The nominal model's start, its k, ω₀, σ from that start, and J⁺ at a + b m.
_MODEL_PPB, _MODEL_BS = PPB_PARAMS.offset("model.k"), BACKSTEPPING_PARAMS.offset("model.k")
_M_K, _M_W, _M_SIGMA = (BACKSTEPPING_PARAMS.offset(k) - _MODEL_BS
                        for k in ("model.k", "model.omega0", "model.sigma"))  # fmt: skip
_PINV_PPB = PPB_PARAMS.linear_offset("model.J_pinv", "m")
_PINV_BS = BACKSTEPPING_PARAMS.linear_offset("model.J_pinv", "m")


@inline_kernel
def _law_value(z2, zc, p, i, f, dhat, z1, eta_, alpha1_dot):
    """−η z₁ − f − d̂ + α̇₁ − Λ₂ z_c − ν ρ(z₂) on axis i, ρ = sgn or tanh(·/ε).

    z_c is z₂ itself in the paper's law and the compensated z₂ − ξ in the saturation-aware
    one; ``f`` and ``dhat`` are the axis's drift and disturbance term (F_i and (G d̂)_i in
    the control-affine form).
    """
    if p[_ROBUST] != 0.0:
        rho = math.tanh(z2 / p[_EPS])
    else:
        rho = 1.0 if z2 > 0 else (-1.0 if z2 < 0 else 0.0)
    return -eta_ * z1 - f - dhat + alpha1_dot - p[_L2 + i] * zc - p[_NU] * rho


@inline_kernel
def _axis_acceleration(u, p, i, f, z1, eta_, alpha1, alpha1_dot):
    """−η z₁ − f − d̂ + α̇₁ − Λ₂ z₂ − ν ρ(z₂) on axis i, z₂ = χ₂ − α₁, ρ = sgn or tanh(·/ε)."""
    z2 = u[3 + i] - alpha1
    return _law_value(z2, z2, p, i, f, u[6 + i], z1, eta_, alpha1_dot)


@inline_kernel
def _nominal_drift(u, p, model):
    """f(χ) of the nominal model whose entries start at p[model], χ = u[0:6]."""
    return attitude_f_terms(
        u[0], u[1], u[2], u[3], u[4], u[5],
        p[model + _M_K], p[model + _M_K + 1], p[model + _M_K + 2], p[model + _M_W],
        p[model + _M_SIGMA],
    )  # fmt: skip


@inline_kernel
def _thrust(a0, a1, a2, p, pinv, y):
    """y = J⁺ (a0, a1, a2), J⁺ (m × 3, C order) at p[pinv]."""
    m = y.size
    for j in range(m):
        acc = 0.0
        acc += p[pinv + 3 * j] * a0
        acc += p[pinv + 3 * j + 1] * a1
        acc += p[pinv + 3 * j + 2] * a2
        y[j] = acc


@inline_kernel
def _ppb_axis(decay_factor, u, p, i, f, info):
    """(status, the axis's acceleration term) of the PPB law; BOUND_LOST outside the band."""
    code, z1, eta_, alpha1, alpha1_dot = _ppb_terms(decay_factor, u, p, i, info)
    if code != OK:
        return code, 0.0
    return OK, _axis_acceleration(u, p, i, f, z1, eta_, alpha1, alpha1_dot)


@inline_kernel
def _ppb_terms(decay_factor, u, p, i, info):
    """(status, z₁, η, α₁, α̇₁) of the PPB law on axis i; BOUND_LOST outside the band."""
    e = u[i] - u[9 + i]
    lower, upper = p[_LOWER + i], p[_UPPER + i]
    phi, phi_dot, phi_ddot = phi_terms_of(
        decay_factor, p[_PHI0 + i], p[_PHI_INF + i], p[_DELTA + i],
    )  # fmt: skip
    lo, hi = band_edges(phi, lower, upper)
    if not (e > lo and e < hi):
        info[0] = i
        info[1] = e
        info[2] = hi if (e >= hi or not math.isfinite(e)) else lo
        return BOUND_LOST, 0.0, 0.0, 0.0, 0.0
    e_dot = u[3 + i] - u[12 + i]
    yd_dot, yd_ddot = u[12 + i], u[15 + i]
    lam1 = p[_L1 + i]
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
    return OK, z1, eta_, alpha1, alpha1_dot


@kernel
def ppb_output(t, x, u, p, y, info):
    """PPB controller kernel: the thrust command, or BOUND_LOST outside the bound.

    γ is undefined outside the band: an axis outside it stops the kernel before any
    output is written (axes in order, so ``info`` names the first one outside).
    """
    # The axes in a loop: the law's helpers are inlined once, not once per axis (a third
    # of the code for numba to type and LLVM to optimise); per-axis values on the stack.
    w = _stack_scratch(9)
    w[3], w[4], w[5] = _nominal_drift(u, p, _MODEL_PPB)
    delta = _DELTA
    w[0], w[1], w[2] = decay_factors(t, p[delta], p[delta + 1], p[delta + 2])
    for i in range(3):
        code, a = _ppb_axis(w[i], u, p, i, w[3 + i], info)
        if code != OK:
            return code
        w[6 + i] = a
    _thrust(w[6], w[7], w[8], p, _PINV_PPB[0] + _PINV_PPB[1] * y.size, y)
    return OK


@inline_kernel
def _backstepping_terms(u, p, i):
    """(z₁, η, α₁, α̇₁) of the law without PPB on axis i: z₁ = e₁, η = 1."""
    e = u[i] - u[9 + i]
    e_dot = u[3 + i] - u[12 + i]
    lam1 = p[_L1 + i]
    alpha1 = -lam1 * e + u[12 + i]
    alpha1_dot = -lam1 * e_dot + u[15 + i]
    return e, 1.0, alpha1, alpha1_dot


@inline_kernel
def _backstepping_axis(u, p, i, f):
    z1, eta_, alpha1, alpha1_dot = _backstepping_terms(u, p, i)
    return _axis_acceleration(u, p, i, f, z1, eta_, alpha1, alpha1_dot)


@kernel
def backstepping_output(t, x, u, p, y, info):
    """No-PPB controller kernel: z₁ = e₁, η = 1."""
    w = _stack_scratch(6)  # the axes in a loop, as in ppb_output
    w[0], w[1], w[2] = _nominal_drift(u, p, _MODEL_BS)
    for i in range(3):
        w[3 + i] = _backstepping_axis(u, p, i, w[i])
    _thrust(w[3], w[4], w[5], p, _PINV_BS[0] + _PINV_BS[1] * y.size, y)
    return OK


# The control-affine law (exact-model and saturation-aware controllers).  Layout: the gains
# (and the bound, PPB), then the auxiliary entries (compensator on/off, K_ξ (3), ξ₀, the
# step h, m), the thrust limit (m), then the nominal model entry of ftcblocks.blocks.affine_model
# (with J and J⁺; its size depends on its kind, so it comes last).
_AUX = (
    Param("compensate", (), constant=BUILD),
    Param("k_xi", (3,), check=_check_positive_vector),
    Param("xi0", (), check=_check_positive_scalar),
    Param("h", (), constant=BUILD),
    Param("n_thrusters", (), constant=BUILD),
)


def _affine_template(ppb: bool, model: str, comp: bool) -> LayoutTemplate:
    """The layout template of a control-affine controller."""
    aux = _AUX if comp else (_AUX[0], Param("k_xi", (3,), constant=BUILD),
                             Param("xi0", (), constant=BUILD), *_AUX[3:])  # fmt: skip
    limit = (Param(THRUST_LIMIT_KEY, ("m",)) if comp
             else Param("thrust_limit", ("m",), constant=BUILD))  # fmt: skip
    bound = tuple(performance_params()) if ppb else ()
    return LayoutTemplate((*_GAINS, *bound, *aux, limit, *affine_model_entries(model)))


_AFFINE_PPB, _AFFINE_BS = (_affine_template(ppb, "paper", False) for ppb in (True, False))
# Start of the auxiliary entries, then every offset the kernels read relative to it (the
# model entry at aux + a + b m).
_AUX_PPB, _AUX_BS = (t.offset("compensate") for t in (_AFFINE_PPB, _AFFINE_BS))
_AUX_KXI, _AUX_XI0, _AUX_H, _AUX_M, _AUX_LIMIT = (
    _AFFINE_BS.offset(k) - _AUX_BS for k in ("k_xi", "xi0", "h", "n_thrusters", "thrust_limit")
)
_AUX_MODEL, _AUX_MODEL_M = _AFFINE_BS.linear_offset("model_kind", "m")
_AUX_MODEL -= _AUX_BS


def _check_affine_offsets(template: LayoutTemplate, ppb: bool) -> None:
    # The kernels' constants come from the paper-model templates; a variant (the rigid-body
    # model entry, the compensator's own keys) must place what they read alike: every entry
    # up to the model entry's start, position by position.
    ref = _AFFINE_PPB if ppb else _AFFINE_BS
    k = next(i for i, e in enumerate(ref.params) if e.key == "model_kind")
    if template.params[k].key != "model_kind" or any(
        template.affine(a.key) != ref.affine(b.key)
        for a, b in zip(template.params[: k + 1], ref.params[: k + 1], strict=True)
    ):
        raise AssertionError("a controller layout places its entries apart from its kernels'")


@inline_kernel
def _affine_command(t, x, u, p, y, info, ppb, aux, terms, z2):
    """y = J⁺ E(χ₁) a with a_i = −η z₁ − F_i − (G d̂)_i + α̇₁ − Λ₂ (z₂ − ξ)_i − ν ρ(z₂,i).

    (G J)⁺ = J⁺ G⁻¹ = J⁺ E for a rank-3 J and an invertible G.  ξ = x (the compensator's
    state) when the compensator is on, else 0; z₂ is written to ``z2`` and (F, G, E) to
    ``terms``.
    """
    m = y.size
    model = aux + _AUX_MODEL + _AUX_MODEL_M * m
    affine_terms(u[0], u[1], u[2], u[3], u[4], u[5], p, model, terms)
    comp = p[aux] != 0.0
    e0, e1, e2 = 0.0, 0.0, 0.0
    if ppb:
        delta = _DELTA
        e0, e1, e2 = decay_factors(t, p[delta], p[delta + 1], p[delta + 2])
    a0, a1, a2 = 0.0, 0.0, 0.0
    for i in range(3):
        if ppb:
            dec = e0 if i == 0 else (e1 if i == 1 else e2)
            code, z1, eta_, alpha1, alpha1_dot = _ppb_terms(dec, u, p, i, info)
            if code != OK:
                return code
        else:
            z1, eta_, alpha1, alpha1_dot = _backstepping_terms(u, p, i)
        z2i = u[3 + i] - alpha1
        z2[i] = z2i
        gd = 0.0
        for k in range(3):
            gd += terms[3 + 3 * i + k] * u[6 + k]
        xi = x[i] if comp else 0.0
        ai = _law_value(z2i, z2i - xi, p, i, terms[i], gd, z1, eta_, alpha1_dot)
        if i == 0:
            a0 = ai
        elif i == 1:
            a1 = ai
        else:
            a2 = ai
    b0 = terms[12] * a0 + terms[13] * a1 + terms[14] * a2
    b1 = terms[15] * a0 + terms[16] * a1 + terms[17] * a2
    b2 = terms[18] * a0 + terms[19] * a1 + terms[20] * a2
    pinv = model_j_offset(p, model) + 3 * m
    for j in range(m):
        acc = 0.0
        acc += p[pinv + 3 * j] * b0
        acc += p[pinv + 3 * j + 1] * b1
        acc += p[pinv + 3 * j + 2] * b2
        y[j] = acc
    return OK


@inline_kernel
def _compensator_rate(x, p, aux, y, z2, terms, rate):
    """ξ̇ of the auxiliary system driven by Δτ = G J (sat(u) − u) (Chen, Ge & Ren 2011).

    ξ̇ = −K_ξ ξ − (|z₂ᵀΔτ| + ½ΔτᵀΔτ) ξ/‖ξ‖² + Δτ for ‖ξ‖ ≥ ξ₀; inside the ball the
    singular term is left out (ξ̇ = −K_ξ ξ + Δτ), so that ξ leaves its zero start.
    """
    m = y.size
    model = aux + _AUX_MODEL + _AUX_MODEL_M * m
    jo = model_j_offset(p, model)
    lim = aux + _AUX_LIMIT
    jd0, jd1, jd2 = 0.0, 0.0, 0.0
    for j in range(m):
        L = p[lim + j]
        excess = min(max(y[j], -L), L) - y[j]
        jd0 += p[jo + j] * excess
        jd1 += p[jo + m + j] * excess
        jd2 += p[jo + 2 * m + j] * excess
    t0 = terms[3] * jd0 + terms[4] * jd1 + terms[5] * jd2
    t1 = terms[6] * jd0 + terms[7] * jd1 + terms[8] * jd2
    t2 = terms[9] * jd0 + terms[10] * jd1 + terms[11] * jd2
    drive = abs(z2[0] * t0 + z2[1] * t1 + z2[2] * t2) + 0.5 * (t0 * t0 + t1 * t1 + t2 * t2)
    n2 = x[0] * x[0] + x[1] * x[1] + x[2] * x[2]
    xi0 = p[aux + _AUX_XI0]
    shrink = drive / n2 if n2 >= xi0 * xi0 else 0.0
    kx = aux + _AUX_KXI
    rate[0] = -p[kx] * x[0] - shrink * x[0] + t0
    rate[1] = -p[kx + 1] * x[1] - shrink * x[1] + t1
    rate[2] = -p[kx + 2] * x[2] - shrink * x[2] + t2
    return shrink


@inline_kernel
def _compensator_step(t, x, u, p, out, info, ppb, aux, sampled):
    m = int(p[aux + _AUX_M])
    y, terms, z2 = np.empty(m), np.empty(AFFINE_SIZE), np.empty(3)
    code = _affine_command(t, x, u, p, y, info, ppb, aux, terms, z2)
    if code != OK:
        return code
    shrink = _compensator_rate(x, p, aux, y, z2, terms, out)
    if sampled:
        # Semi-implicit Euler: the decay terms −(K_ξ + s/‖ξ‖²) ξ taken at the new sample.
        # s/‖ξ‖² reaches 1e5 1/s near the ball, where explicit Euler at h = 1 ms would
        # overshoot by orders of magnitude; this step is stable for any h and has the same
        # fixed points (ξ = 0 stays 0 exactly while Δτ = 0).
        h = p[aux + _AUX_H]
        kx = aux + _AUX_KXI
        for i in range(3):
            decay = p[kx + i] + shrink
            out[i] = (x[i] + h * (out[i] + decay * x[i])) / (1.0 + h * decay)
    return OK


@kernel
def affine_ppb_output(t, x, u, p, y, info):
    """PPB law in the control-affine form (exact model, optional compensator state ξ)."""
    terms, z2 = np.empty(AFFINE_SIZE), np.empty(3)
    return _affine_command(t, x, u, p, y, info, True, _AUX_PPB, terms, z2)


@kernel
def affine_backstepping_output(t, x, u, p, y, info):
    """The law without PPB in the control-affine form."""
    terms, z2 = np.empty(AFFINE_SIZE), np.empty(3)
    return _affine_command(t, x, u, p, y, info, False, _AUX_BS, terms, z2)


@kernel
def affine_ppb_update(t, x, u, p, xn, info):
    """Sampled compensator of the PPB law: ξ⁺ = (ξ + h Δτ)/(1 + h(K_ξ + s/‖ξ‖²)).

    s = |z₂ᵀΔτ| + ½ΔτᵀΔτ (0 inside the ball ‖ξ‖ < ξ₀): semi-implicit Euler.
    """
    return _compensator_step(t, x, u, p, xn, info, True, _AUX_PPB, True)


@kernel
def affine_ppb_derivative(t, x, u, p, dx, info):
    """Continuous compensator of the PPB law: ξ̇."""
    return _compensator_step(t, x, u, p, dx, info, True, _AUX_PPB, False)


@kernel
def affine_backstepping_update(t, x, u, p, xn, info):
    """Sampled compensator of the law without PPB."""
    return _compensator_step(t, x, u, p, xn, info, False, _AUX_BS, True)


@kernel
def affine_backstepping_derivative(t, x, u, p, dx, info):
    """Continuous compensator of the law without PPB."""
    return _compensator_step(t, x, u, p, dx, info, False, _AUX_BS, False)


@dataclass(frozen=True)
class SaturationCompensator:
    """Gains of the saturation-aware auxiliary system (Chen, Ge & Ren, Automatica 2011).

    Parameters
    ----------
    k_xi : array_like, shape (3,)
        K_ξ, the decay of ξ (> 0) [1/s].  K_ξ > (1 + Λ₂)/2 per axis makes the
        Lyapunov argument of the docs (Exact-model control) go through.
    xi0 : float
        Radius ξ₀ > 0 of the ball in which the singular term of ξ̇ is left out [rad/s].
    """

    k_xi: ArrayLike = 6.0
    xi0: float = 0.01

    def __post_init__(self):
        object.__setattr__(self, "k_xi", as_vector(self.k_xi, 3, "k_xi", positive=True))
        object.__setattr__(self, "xi0", as_positive_scalar(self.xi0, "xi0"))

    def params(self, prefix: str) -> dict:
        """Parameter dict, keys ``prefix + '.k_xi'``, ``'.xi0'``.

        Parameters
        ----------
        prefix : str
            The controller block's name.
        """
        return {f"{prefix}.k_xi": self.k_xi, f"{prefix}.xi0": self.xi0}


#: Saturation handling of the controllers: the paper's law, or the auxiliary compensator;
#: defined once, in :data:`ftcblocks.names.SATURATION_MODES`.
SATURATION_MODES = names.SATURATION_MODES


def check_thrust_limit(value, key, m=None):
    """A per-thruster magnitude limit: every entry > 0 (``inf``: unlimited).

    Parameters
    ----------
    value : array_like
        Scalar (all thrusters) or one value per thruster.
    key : str
        Name used in messages.
    m : int, optional
        Number of thrusters expected.
    """
    arr = np.asarray(value, dtype=float)
    if arr.ndim > 1 or (m is not None and arr.ndim == 1 and arr.size != m):
        raise ValueError(f"{key} must be a scalar or one limit per thruster; got {value!r}")
    if np.any(np.isnan(arr)) or np.any(arr <= 0):
        raise ValueError(f"{key} must be > 0 per thruster (inf for no limit); got {value!r}")
    return arr


def _affine_controller_block(ppb, gains, performance, plant, *, model, rigid_body, saturation,
                             compensator, timebase, h, name):  # fmt: skip
    if saturation not in SATURATION_MODES:
        raise ValueError(f"saturation must be one of {SATURATION_MODES}; got {saturation!r}")
    gains = ControllerGains() if gains is None else gains
    plant = PlantModel() if plant is None else plant
    m = plant.n_thrusters
    comp = saturation == "auxiliary"
    compensator = SaturationCompensator() if compensator is None else compensator
    dt = timebase_dt(timebase, h)
    params = gains.params(name)
    if ppb:
        params.update(performance.params())
    constants = {"robust": float(ROBUST_TERMS.index(gains.robust)),
                 "compensate": 1.0 if comp else 0.0, "h": float(dt) if dt else 0.0,
                 "n_thrusters": float(m)}  # fmt: skip
    defaults = affine_model_defaults(model, plant=plant, rigid_body=rigid_body)
    checks = {}
    unlimited = np.full(m, np.inf)
    if comp:
        params.update(compensator.params(name))
        defaults[THRUST_LIMIT_KEY] = unlimited
        checks[THRUST_LIMIT_KEY] = partial(check_thrust_limit, m=m)
    else:
        constants.update(k_xi=np.zeros(3), xi0=1.0, thrust_limit=unlimited)
    template = _affine_template(ppb, model, comp)
    _check_affine_offsets(template, ppb)
    layout = template.build(name, sizes={"m": m}, constants=constants, checks=checks,
                            defaults=defaults)  # fmt: skip
    output = affine_ppb_output if ppb else affine_backstepping_output
    state_fn = {(True, True): affine_ppb_update, (True, False): affine_ppb_derivative,
                (False, True): affine_backstepping_update,
                (False, False): affine_backstepping_derivative}[(ppb, bool(dt))]  # fmt: skip
    kw = {}
    if comp:
        kw = {"update": state_fn} if dt else {"derivative": state_fn}
    kern = Kernel(name, 3 if comp else 0, len(CONTROLLER_INPUTS), m, layout, output, **kw)
    return kernel_system(
        kern,
        inputs=CONTROLLER_INPUTS,
        outputs=signal_names("u", m),
        states=signal_names("xi", 3) if comp else None,
        params=params,
        dt=dt,
    )


def _controller_block(output, gains, performance, plant, *, timebase, h, name):
    gains = ControllerGains() if gains is None else gains
    plant = PlantModel() if plant is None else plant
    m = plant.n_thrusters
    params = gains.params(name)
    template = BACKSTEPPING_PARAMS
    if performance is not None:
        template = PPB_PARAMS
        params.update(performance.params())
    layout = template.build(name, sizes={"m": m},
                            constants={"robust": float(ROBUST_TERMS.index(gains.robust))},
                            defaults=model_defaults(plant))  # fmt: skip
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
    model: str = "paper",
    rigid_body: RigidBodyModel | None = None,
    saturation: str = "none",
    compensator: SaturationCompensator | None = None,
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
    model : {'paper', 'rigid-body'}
        Nominal model of the law: the paper's f with J u_a as the Euler-angle acceleration
        (the paper's law), or the exact rigid body in control-affine form χ̈₁ = F + G (J u_a
        + d) (:mod:`ftcblocks.blocks.affine_model`): u = J⁺ G⁻¹ [−η z₁ − F − G d̂ + α̇₁ − Λ₂ z₂ −
        ν sgn z₂], d̂ the body-frame lumped disturbance.  Keys ``model.inertia`` (3 × 3),
        ``model.omega0``, ``model.J``, falling back to ``plant.*``.
    rigid_body : RigidBodyModel, optional
        Defaults of the ``'rigid-body'`` model when neither ``model.*`` nor ``plant.*`` is
        given (the rigid body of ``plant`` if omitted).
    saturation : {'none', 'auxiliary'}
        ``'none'``: the law as above.  ``'auxiliary'``: the saturation-aware law, Λ₂ z₂
        replaced by Λ₂ (z₂ − ξ), ξ the state of the auxiliary system of Chen, Ge & Ren
        (Automatica 47(3), 2011) driven by Δτ = G J (sat(u) − u) with the per-thruster
        limit read under ``fault.thrust_limit`` (+inf, no limit, if the diagram has none);
        the block then has the states ``xi[0..2]`` (zero at t = 0).
    compensator : SaturationCompensator, optional
        K_ξ and ξ₀ of the auxiliary system (keys ``name + '.k_xi'``, ``'.xi0'``).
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
    if _legacy(model, saturation):
        return _controller_block(
            ppb_output, gains, performance, plant, timebase=timebase, h=h, name=name
        )
    return _affine_controller_block(
        True, gains, performance, plant, model=model, rigid_body=rigid_body,
        saturation=saturation, compensator=compensator, timebase=timebase, h=h, name=name,
    )  # fmt: skip


def backstepping_controller(
    gains: ControllerGains | None = None,
    *,
    plant: PlantModel | None = None,
    model: str = "paper",
    rigid_body: RigidBodyModel | None = None,
    saturation: str = "none",
    compensator: SaturationCompensator | None = None,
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
    model : {'paper', 'rigid-body'}
        Nominal model (see :func:`ppb_controller`).
    rigid_body : RigidBodyModel, optional
        Defaults of the ``'rigid-body'`` model.
    saturation : {'none', 'auxiliary'}
        The paper's law or the saturation-aware one (see :func:`ppb_controller`).
    compensator : SaturationCompensator, optional
        Gains of the auxiliary system.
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
    if _legacy(model, saturation):
        return _controller_block(
            backstepping_output, gains, None, plant, timebase=timebase, h=h, name=name
        )
    return _affine_controller_block(
        False, gains, None, plant, model=model, rigid_body=rigid_body,
        saturation=saturation, compensator=compensator, timebase=timebase, h=h, name=name,
    )  # fmt: skip


def _legacy(model: str, saturation: str) -> bool:
    """Whether the paper's own kernels serve (paper model, no compensator)."""
    if model not in MODELS:
        raise ValueError(f"model must be one of {MODELS}; got {model!r}")
    if saturation not in SATURATION_MODES:
        raise ValueError(f"saturation must be one of {SATURATION_MODES}; got {saturation!r}")
    return model == "paper" and saturation == "none"
