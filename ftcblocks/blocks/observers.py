"""Learning observers of the lumped disturbance: the ILO and the TLO (:doc:`/model`).

Improved learning observer (ILO), per axis:

    χ̂̇₂(t) = f(χ) + J u + Q χ̃₂(t) + d̂(t)
    d̂(t)   = l₁ d̂(t − Tᵢ) + l₂ χ̃₂(t) + l₃ χ̃₂(t − Tᵢ),        χ̃₂ = χ₂ − χ̂₂.

The traditional learning observer (TLO) is the same with l₃ = 0.  The observer uses the
*commanded* thrust u and the nominal J: the faults live in d_l, which d̂ estimates.  History
for t < 0 is zero and χ̂₂(0) = χ₂(0) [G].

Two timebases:

- ``'sampled'`` (faithful): a discrete block of step h with Tᵢ = N h; the delays are exact
  shift registers of length N, the observer state advances by forward Euler.
- ``'continuous'``: the delays e^{−sTᵢ} replaced by diagonal Padé approximants of order n,
  as states inside the block.  The Padé approximant is biproper, so d̂ appears on both sides
  of the learning law; it is solved in closed form here (a separate Padé block would make
  an algebraic loop):  d̂ = [l₁ C p_d + l₂ χ̃₂ + l₃ (C p_x + D χ̃₂)] / (1 − l₁ D).

``model='rigid-body'`` gives both observers for the control-affine form χ̈₁ = F + G (J u_a + d)
of :mod:`ftcblocks.blocks.affine_model`: χ̂̇₂ = F + G (J u + d̂) + Q χ̃₂ with the learning law on
ε = G⁻¹ χ̃₂ (so d̂ estimates the body-frame d_l with the paper's steady gain); with F = f and
G = I they are the paper's observers bit for bit.  ``saturated_input=True`` uses J sat(u) at
the limit ``fault.thrust_limit``.

Each timebase has its builder (:func:`sampled_learning_observer`,
:func:`continuous_learning_observer`; :func:`learning_observer` dispatches), and its math is
written once as compiled kernels.  Parameters: the gains ``observer.q``, ``.l1``, ``.l2``,
``.l3`` (the block's name as prefix) and the nominal model ``model.k``, ``model.omega0``,
``model.sigma``, ``model.J``, each falling back to the true plant's ``plant.*`` key.  The
delay's length (sampled: N = Tᵢ/h; continuous: the Padé matrices A, B, C, D) is a build-time
constant of the block.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache, partial

import control as ct
import numba
import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg import matrix_balance

from .._validation import as_positive_scalar, as_vector, step_count
from ..kernels import (
    BUILD,
    OK,
    Kernel,
    LayoutTemplate,
    Param,
    SignalState,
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
from .controllers import THRUST_LIMIT_KEY, check_thrust_limit
from .plant import MODEL_ENTRIES, PlantModel, attitude_f_terms, model_defaults
from .rigid_body import RigidBodyModel

__all__ = [
    "LearningObserverGains",
    "learning_steady_gain",
    "DEFAULT_PADE_ORDER",
    "pade_realization",
    "learning_law",
    "learning_law_value",
    "observer_rate",
    "learning_observer",
    "sampled_learning_observer",
    "continuous_learning_observer",
    "observer_initial_state",
]

#: Padé order of the continuous observer's delays, from ``analysis/pade_order_study.py``
#: (paper ILO and disturbance, 3 s, RK45 rtol 1e-8): the relative RMS difference of d̂ from
#: the exact-delay sampled observer at h = 2.5e-4 falls 7.0e-3, 3.3e-3, 4.5e-3, 3.0e-3,
#: 1.4e-3, 1.5e-3, 9.8e-4, 9.0e-4 for orders 1, 2, 3, 4, 5, 6, 8, 10.  Order 5 is within
#: 1.6x of order 10; even orders make the loop stiff (D = +1 gives the algebraic factor
#: 1/(1 − l₁) = 8.3 instead of 1/(1 + l₁)), costing 5-20x the solver time.
DEFAULT_PADE_ORDER = 5


def _check_l1(value, key):
    l1 = as_vector(value, 3, key)
    if np.any(np.abs(l1) >= 1):
        raise ValueError(
            f"{key} must satisfy abs(l1) < 1 on every axis: the learning law's neutral chain "
            f"d(t) = l1 d(t - T_i) + ... is unstable otherwise (in both timebases); got {l1}"
        )
    return l1


@dataclass(frozen=True)
class LearningObserverGains:
    """Gains of a learning observer.

    Parameters
    ----------
    q : array_like, shape (3,)
        Diagonal of Q (> 0) [1/s].
    l1 : array_like, shape (3,)
        Learning gain on d̂(t − Tᵢ); :math:`|l_1| < 1` is necessary for stability (the
        neutral chain d̂(t) = l₁ d̂(t − Tᵢ) + … is unstable otherwise): larger values raise.
    l2 : array_like, shape (3,)
        Gain on χ̃₂(t) [1/s].
    l3 : array_like, shape (3,)
        Gain on χ̃₂(t − Tᵢ) [1/s] (0 for the TLO).
    delay : float
        Learning interval Tᵢ [s] (> 0).
    """

    q: ArrayLike = 16.0
    l1: ArrayLike = 0.88
    l2: ArrayLike = 9.0
    l3: ArrayLike = 13.0
    delay: float = 0.02

    def __post_init__(self):
        object.__setattr__(self, "q", as_vector(self.q, 3, "q (diagonal of Q)", positive=True))
        object.__setattr__(self, "l1", _check_l1(self.l1, "l1"))
        object.__setattr__(self, "l2", as_vector(self.l2, 3, "l2"))
        object.__setattr__(self, "l3", as_vector(self.l3, 3, "l3"))
        object.__setattr__(self, "delay", as_positive_scalar(self.delay, "delay T_i"))

    @classmethod
    def paper_ilo(cls) -> LearningObserverGains:
        """The paper's ILO gains: Q = 16 I, l₁ = 0.88, l₂ = 9, l₃ = 13, Tᵢ = 0.02 s."""
        return cls()

    @classmethod
    def paper_tlo(cls) -> LearningObserverGains:
        """The paper's TLO: the ILO gains with l₃ = 0."""
        return cls().traditional()

    def traditional(self) -> LearningObserverGains:
        """The same gains with l₃ = 0 (the traditional learning observer)."""
        return replace(self, l3=np.zeros(3))

    @property
    def steady_gain(self) -> np.ndarray:
        """DC gain of d_l → d̂ per axis (:func:`learning_steady_gain`)."""
        return learning_steady_gain(self.q, self.l1, self.l2, self.l3)

    def params(self, prefix: str) -> dict:
        """Parameter dict for the observer block, keys ``prefix + '.' + name``.

        Parameters
        ----------
        prefix : str
            The block's name.
        """
        return {
            f"{prefix}.q": self.q,
            f"{prefix}.l1": self.l1,
            f"{prefix}.l2": self.l2,
            f"{prefix}.l3": self.l3,
        }


def learning_steady_gain(q, l1, l2, l3):
    """DC gain of d_l → d̂ of a learning observer: 1 / (1 + q(1 − l₁)/(l₂ + l₃)).

    Defined for any gains (the analysis also studies unstable sets, abs(l1) ≥ 1).

    Parameters
    ----------
    q, l1, l2, l3 : float or ndarray
        Gains (broadcast).
    """
    return 1.0 / (1.0 + q * (1.0 - l1) / (l2 + l3))


@lru_cache(maxsize=64)
def pade_realization(delay: float, order: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """State-space (A, B, C, D) of the diagonal Padé approximant of e^{−s·delay}.

    The companion form of ``control.pade`` is diagonally rescaled (``scipy.linalg.
    matrix_balance``): its entries span many decades at high order, the rescaled form does not.

    Parameters
    ----------
    delay : float
        Delay [s], > 0.
    order : int
        Padé order n ≥ 1 (numerator and denominator degree).

    Returns
    -------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n,)
    C : ndarray, shape (n,)
    D : float
        (−1)ⁿ for the diagonal approximant.
    """
    if int(order) != order or order < 1:
        raise ValueError(f"pade_order must be an integer >= 1; got {order!r}")
    delay = as_positive_scalar(delay, "delay")
    num, den = ct.pade(delay, int(order))
    sys = ct.ss(ct.tf(num, den))
    A, B, C, D = (np.asarray(mat, dtype=float) for mat in (sys.A, sys.B, sys.C, sys.D))
    # Diagonal scaling balances the companion form (its entries span many decades).
    _, T = matrix_balance(A, permute=False, separate=False)
    A, B, C = np.linalg.solve(T, A @ T), np.linalg.solve(T, B), C @ T
    return A, B.ravel(), C.ravel(), float(D[0, 0])


@inline_kernel
def learning_law_value(dhat_delayed, xtilde, xtilde_delayed, l1, l2, l3):
    """d̂ = l₁ d̂(t−Tᵢ) + l₂ χ̃₂(t) + l₃ χ̃₂(t−Tᵢ) on one axis (compiled scalar).

    Parameters
    ----------
    dhat_delayed : float
        d̂(t − Tᵢ).
    xtilde, xtilde_delayed : float
        χ̃₂(t) and χ̃₂(t − Tᵢ).
    l1, l2, l3 : float
        Gains.
    """
    return l1 * dhat_delayed + l2 * xtilde + l3 * xtilde_delayed


@inline_kernel
def _observer_rate_terms(chi, c1, c2, hat, h0, dh0, dh1, dh2, ucmd, u0, m, p, mo):
    """f(χ) + J u + Q χ̃₂ + d̂ per axis (scalars), the nominal model's entries at p[mo:].

    Arrays with offsets rather than slices (this runs at every sample): χ₁ = chi[c1:c1+3],
    χ₂ = chi[c2:c2+3], χ̂₂ = hat[h0:h0+3], u = ucmd[u0:u0+m]; d̂ = (dh0, dh1, dh2).
    """
    f1, f2, f3 = attitude_f_terms(
        chi[c1], chi[c1 + 1], chi[c1 + 2], chi[c2], chi[c2 + 1], chi[c2 + 2],
        p[mo + _M_K], p[mo + _M_K + 1], p[mo + _M_K + 2], p[mo + _M_W], p[mo + _M_SIGMA],
    )  # fmt: skip
    jo = mo + _M_J
    return (
        _observer_rate_axis(f1, chi, c2, hat, h0, dh0, ucmd, u0, m, p, jo, 0),
        _observer_rate_axis(f2, chi, c2, hat, h0, dh1, ucmd, u0, m, p, jo, 1),
        _observer_rate_axis(f3, chi, c2, hat, h0, dh2, ucmd, u0, m, p, jo, 2),
    )


@inline_kernel
def _observer_rate_axis(f, chi, c2, hat, h0, dhat, ucmd, u0, m, p, jo, i):
    ju = 0.0
    for j in range(m):
        ju += p[jo + i * m + j] * ucmd[u0 + j]
    xt = chi[c2 + i] - hat[h0 + i]
    return f + ju + p[_Q + i] * xt + dhat


# Compiled on first use (float64 only: learning_law passes floats), never at import.
@numba.vectorize(cache=True)
def _learning_law(dhat_delayed, xtilde, xtilde_delayed, l1, l2, l3):
    return learning_law_value(dhat_delayed, xtilde, xtilde_delayed, l1, l2, l3)


def _col(param, like):
    param = np.asarray(param, dtype=float)
    return param[:, None] if np.ndim(like) == 2 and param.ndim == 1 else param


def learning_law(dhat_delayed, xtilde, xtilde_delayed, l1, l2, l3):
    """The learning law d̂ = l₁ d̂(t−Tᵢ) + l₂ χ̃₂(t) + l₃ χ̃₂(t−Tᵢ) (numpy form).

    Parameters
    ----------
    dhat_delayed : ndarray
        d̂(t − Tᵢ), shape (3,) or (3, B).
    xtilde, xtilde_delayed : ndarray
        χ̃₂(t) and χ̃₂(t − Tᵢ).
    l1, l2, l3 : ndarray
        Gains, shape (3,) or (3, B).
    """
    args = (
        dhat_delayed,
        xtilde,
        xtilde_delayed,
        _col(l1, xtilde),
        _col(l2, xtilde),
        _col(l3, xtilde),
    )
    return _learning_law(*(np.asarray(a, dtype=float) for a in args))


def observer_rate(chi1, chi2, chi2hat, u, dhat, q, model_k, omega0, sigma, J):
    """χ̂̇₂ = f(χ) + J u + Q χ̃₂ + d̂ (the observer's state equation, one run).

    Parameters
    ----------
    chi1, chi2 : ndarray, shape (3,)
        Measured attitude and rates.
    chi2hat : ndarray, shape (3,)
        Estimated rates.
    u : ndarray, shape (m,)
        Commanded thrust.
    dhat : ndarray, shape (3,)
        Disturbance estimate.
    q : ndarray, shape (3,)
        Diagonal of Q.
    model_k, omega0, sigma : ndarray or float
        Nominal model parameters of f (see :func:`~ftcblocks.blocks.plant.attitude_f`).
    J : ndarray, shape (3, m)
        Nominal thruster matrix.
    """
    J = np.asarray(J, float)
    m = J.shape[1] if J.ndim == 2 else J.size // 3
    # The sampled observer's own packing (the learning gains and the constants are not read).
    layout = SAMPLED_OBSERVER_PARAMS.build("observer", sizes={"m": m},
                                           constants={"h": 1.0, "delay_steps": 1.0})  # fmt: skip
    p = np.zeros(layout.size)
    p[layout.offsets["observer.q"]] = np.broadcast_to(np.asarray(q, float), (3,))
    p[layout.offsets["model.k"]] = np.asarray(model_k, float).reshape(3)
    p[layout.offset("model.omega0")], p[layout.offset("model.sigma")] = float(omega0), float(sigma)
    p[layout.offsets["model.J"]] = J.reshape(-1)
    chi = np.concatenate([np.asarray(chi1, float).reshape(3), np.asarray(chi2, float).reshape(3)])
    ucmd = np.ascontiguousarray(u, dtype=float).reshape(-1)
    dhat = np.asarray(dhat, dtype=float).reshape(3)
    hat = np.ascontiguousarray(chi2hat, dtype=float).reshape(3)
    return np.array(_observer_rate_terms(chi, 0, 3, hat, 0, dhat[0], dhat[1], dhat[2], ucmd, 0,
                                         ucmd.size, p, _S_MODEL))  # fmt: skip


def _check_q(value, key):
    return as_vector(value, 3, key, positive=True)


def _check_finite(value, key):
    return as_vector(value, 3, key)


# The layouts.  Every observer's vector starts with the gains q, l₁, l₂, l₃ (3 each) and its
# timebase's build-time constants (sampled: h, N; continuous: the Padé order n, D, then A
# (n × n), B (n), C (n) in one entry sized s = n² + 2n); the control-affine forms then have
# the thrust limit (m); the nominal model entry comes last (its size depends on its kind).
_GAINS = (
    Param("q", (3,), check=_check_q),
    Param("l1", (3,), check=_check_l1),
    Param("l2", (3,), check=_check_finite),
    Param("l3", (3,), check=_check_finite),
)
_SAMPLED_ENTRIES = (Param("h", (), constant=BUILD), Param("delay_steps", (), constant=BUILD))
_PADE_ENTRIES = (
    Param("pade_order", (), constant=BUILD),
    Param("pade_D", (), constant=BUILD),
    Param("pade", ("s",), constant=BUILD),
)
_LIMIT = Param("thrust_limit", ("m",), constant=BUILD)
_SATURATED_LIMIT = Param(THRUST_LIMIT_KEY, ("m",))


def _observer_template(timebase: str, model: str | None, saturated: bool = False):
    """The layout template of an observer: ``model`` None for the paper's own kernels."""
    own = _SAMPLED_ENTRIES if timebase == "sampled" else _PADE_ENTRIES
    if model is None:
        return LayoutTemplate((*_GAINS, *own, *MODEL_ENTRIES))
    limit = _SATURATED_LIMIT if saturated else _LIMIT
    return LayoutTemplate((*_GAINS, *own, limit,
                           *affine_model_entries(model, pseudo_inverse=False)))  # fmt: skip


#: Layout templates of the paper's sampled and continuous observers.
SAMPLED_OBSERVER_PARAMS = _observer_template("sampled", None)
CONTINUOUS_OBSERVER_PARAMS = _observer_template("continuous", None)
_AFFINE_SAMPLED, _AFFINE_CONTINUOUS = (_observer_template(tb, "paper")
                                       for tb in ("sampled", "continuous"))  # fmt: skip

_Q, _L1, _L2, _L3 = (SAMPLED_OBSERVER_PARAMS.offset(k) for k in ("q", "l1", "l2", "l3"))
_H, _N = (SAMPLED_OBSERVER_PARAMS.offset(k) for k in ("h", "delay_steps"))
_PADE_N, _PADE_D, _PADE = (CONTINUOUS_OBSERVER_PARAMS.offset(k)
                           for k in ("pade_order", "pade_D", "pade"))  # fmt: skip
# The nominal model's start (sampled: a constant; continuous: a + b s) and its entries'
# offsets from that start.
_S_MODEL = SAMPLED_OBSERVER_PARAMS.offset("model.k")
_C_MODEL, _C_MODEL_S = CONTINUOUS_OBSERVER_PARAMS.linear_offset("model.k", "s")
_M_K, _M_W, _M_SIGMA, _M_J = (SAMPLED_OBSERVER_PARAMS.offset(k) - _S_MODEL
                              for k in ("model.k", "model.omega0", "model.sigma", "model.J"))
# Control-affine forms: the thrust limit and the model entry (sampled a + b m; continuous
# a + b s + c m).
_AS_LIMIT = _AFFINE_SAMPLED.offset("thrust_limit")
_AS_MODEL, _AS_MODEL_M = _AFFINE_SAMPLED.linear_offset("model_kind", "m")
_AC_LIMIT, _AC_LIMIT_S = _AFFINE_CONTINUOUS.linear_offset("thrust_limit", "s")
_AC_MODEL, _AC_MODEL_S, _AC_MODEL_M = _AFFINE_CONTINUOUS.linear_offset("model_kind", "s", "m")


def _model_start(template: LayoutTemplate) -> int:
    return next(i for i, p in enumerate(template.params) if p.key.startswith("model"))


def _check_offsets(template: LayoutTemplate, timebase: str, affine: bool) -> None:
    # The kernels' constants come from the representative templates above; a variant (the
    # rigid-body model entry, the saturated limit's key) must place what they read alike:
    # every entry up to the model entry's start.
    if affine:
        ref = _AFFINE_SAMPLED if timebase == "sampled" else _AFFINE_CONTINUOUS
    else:
        ref = SAMPLED_OBSERVER_PARAMS if timebase == "sampled" else CONTINUOUS_OBSERVER_PARAMS
    k = _model_start(template)
    if k != _model_start(ref) or any(
        template.affine(a.key) != ref.affine(b.key)
        for a, b in zip(template.params[: k + 1], ref.params[: k + 1], strict=True)
    ):
        raise AssertionError("an observer layout places its entries apart from its kernels'")


@inline_kernel
def _register_estimate(x, p, n_delay, e, i):
    """d̂ on axis i by the learning law on the innovation e (χ̃₂ or ε) of that axis.

    The delayed d̂ and innovation are the oldest entries of the two shift registers.
    """
    oldest_d = 3 + 3 * (n_delay - 1)
    oldest_x = oldest_d + 3 * n_delay
    return learning_law_value(x[oldest_d + i], e, x[oldest_x + i],
                              p[_L1 + i], p[_L2 + i], p[_L3 + i])  # fmt: skip


@inline_kernel
def _shift_registers(x, xn, n_delay, d0, d1, d2, e0, e1, e2):
    """The registers of d̂ and of the innovation, newest first: the oldest falls off."""
    dreg, xreg = 3, 3 + 3 * n_delay
    for k in range(3 * (n_delay - 1) - 1, -1, -1):
        xn[dreg + 3 + k] = x[dreg + k]
        xn[xreg + 3 + k] = x[xreg + k]
    xn[dreg], xn[dreg + 1], xn[dreg + 2] = d0, d1, d2
    xn[xreg], xn[xreg + 1], xn[xreg + 2] = e0, e1, e2


@inline_kernel
def _pade_estimate(x, p, innovation, dhat):
    """d̂ by the learning law through the Padé states of the two delays, in closed form.

    The delayed d̂ is C p_d + D d̂: the law is solved for d̂.  ``innovation`` is χ̃₂ or ε.
    """
    n = int(p[_PADE_N])
    D = p[_PADE_D]
    c0 = _PADE + n * n + n
    pd, px = 3, 3 + 3 * n
    for i in range(3):
        cpd, cpx = 0.0, 0.0
        for j in range(n):
            cpd += p[c0 + j] * x[pd + 3 * j + i]
            cpx += p[c0 + j] * x[px + 3 * j + i]
        l1 = p[_L1 + i]
        partial = learning_law_value(cpd, innovation[i], cpx + D * innovation[i], l1,
                                     p[_L2 + i], p[_L3 + i])  # fmt: skip
        dhat[i] = partial / (1.0 - l1 * D)


@inline_kernel
def _pade_rates(x, p, dhat, innovation, dx):
    """ṗ = A p + B (d̂, innovation) of the Padé states of the two delays."""
    n = int(p[_PADE_N])
    a0 = _PADE
    b0 = a0 + n * n
    pd, px = 3, 3 + 3 * n
    for j in range(n):
        for i in range(3):
            ad, ax = 0.0, 0.0
            for k in range(n):
                ad += p[a0 + j * n + k] * x[pd + 3 * k + i]
                ax += p[a0 + j * n + k] * x[px + 3 * k + i]
            dx[pd + 3 * j + i] = ad + p[b0 + j] * dhat[i]
            dx[px + 3 * j + i] = ax + p[b0 + j] * innovation[i]


@inline_kernel
def _pade_size(p):
    n = int(p[_PADE_N])
    return n * n + 2 * n


@inline_kernel
def _sampled_estimate(x, u, p, n_delay, i):
    """(d̂, χ̃₂) on axis i of the paper's observer."""
    xtilde = u[3 + i] - x[i]
    return _register_estimate(x, p, n_delay, xtilde, i), xtilde


@kernel
def sampled_observer_output(t, x, u, p, y, info):
    """Sampled observer kernel: y = (d̂, χ̂₂), the delayed values read from the registers."""
    n_delay = int(p[_N])
    for i in range(3):
        y[i] = _sampled_estimate(x, u, p, n_delay, i)[0]
        y[3 + i] = x[i]
    return OK


@kernel
def sampled_observer_update(t, x, u, p, xn, info):
    """Sampled observer kernel: forward Euler on χ̂₂, shift registers newest first."""
    m = u.size - 6
    h, n_delay = p[_H], int(p[_N])
    d0, xt0 = _sampled_estimate(x, u, p, n_delay, 0)
    d1, xt1 = _sampled_estimate(x, u, p, n_delay, 1)
    d2, xt2 = _sampled_estimate(x, u, p, n_delay, 2)
    r0, r1, r2 = _observer_rate_terms(u, 0, 3, x, 0, d0, d1, d2, u, 6, m, p, _S_MODEL)
    xn[0] = x[0] + h * r0
    xn[1] = x[1] + h * r1
    xn[2] = x[2] + h * r2
    _shift_registers(x, xn, n_delay, d0, d1, d2, xt0, xt1, xt2)
    return OK


@inline_kernel
def _continuous_estimate(x, u, p, dhat, xtilde):
    for i in range(3):
        xtilde[i] = u[3 + i] - x[i]
    _pade_estimate(x, p, xtilde, dhat)


@kernel
def continuous_observer_output(t, x, u, p, y, info):
    """Continuous observer kernel: y = (d̂, χ̂₂), d̂ in closed form through the Padé states."""
    dhat, xtilde = np.empty(3), np.empty(3)
    _continuous_estimate(x, u, p, dhat, xtilde)
    for i in range(3):
        y[i] = dhat[i]
        y[3 + i] = x[i]
    return OK


@kernel
def continuous_observer_derivative(t, x, u, p, dx, info):
    """Continuous observer kernel: χ̂̇₂ and the Padé states ṗ = A p + B (d̂, χ̃₂)."""
    m = u.size - 6
    dhat, xtilde = np.empty(3), np.empty(3)
    _continuous_estimate(x, u, p, dhat, xtilde)
    mo = _C_MODEL + _C_MODEL_S * _pade_size(p)
    dx[0], dx[1], dx[2] = _observer_rate_terms(u, 0, 3, x, 0, dhat[0], dhat[1], dhat[2], u, 6,
                                               m, p, mo)  # fmt: skip
    _pade_rates(x, p, dhat, xtilde, dx)
    return OK


# The observers in control-affine form (exact nominal model, saturation-aware input): the
# same learning law and delays on ε = E(χ₁) χ̃₂, the rates of the control-affine model.


@inline_kernel
def _affine_innovation(x, u, p, mo, terms, eps):
    """(F, G, E) at the measured χ into ``terms``; ε = E(χ₁) χ̃₂ into ``eps``.

    The learning law runs on ε, the rate error in body axes: with χ̃̇₂ = G d̃ − Q χ̃₂ and Q a
    multiple of I its steady value is Q⁻¹ d̃, so d̂ keeps the paper's steady gain.
    """
    affine_terms(u[0], u[1], u[2], u[3], u[4], u[5], p, mo, terms)
    xt0, xt1, xt2 = u[3] - x[0], u[4] - x[1], u[5] - x[2]
    eps[0] = terms[12] * xt0 + terms[13] * xt1 + terms[14] * xt2
    eps[1] = terms[15] * xt0 + terms[16] * xt1 + terms[17] * xt2
    eps[2] = terms[18] * xt0 + terms[19] * xt1 + terms[20] * xt2


@inline_kernel
def _affine_rates(x, u, p, mo, lim, terms, d0, d1, d2, out):
    """χ̂̇₂ = F + G J sat(u) + Q χ̃₂ + G d̂ into ``out`` (sat at the thrust limit p[lim:])."""
    m = u.size - 6
    jo = model_j_offset(p, mo)
    ju0, ju1, ju2 = 0.0, 0.0, 0.0
    for j in range(m):
        L = p[lim + j]
        uj = min(max(u[6 + j], -L), L)
        ju0 += p[jo + j] * uj
        ju1 += p[jo + m + j] * uj
        ju2 += p[jo + 2 * m + j] * uj
    for i in range(3):
        g0, g1, g2 = terms[3 + 3 * i], terms[4 + 3 * i], terms[5 + 3 * i]
        gju = 0.0
        gju += g0 * ju0
        gju += g1 * ju1
        gju += g2 * ju2
        gd = 0.0
        gd += g0 * d0
        gd += g1 * d1
        gd += g2 * d2
        out[i] = terms[i] + gju + p[_Q + i] * (u[3 + i] - x[i]) + gd


@inline_kernel
def _affine_sampled_dhat(x, p, n_delay, eps, dhat):
    for i in range(3):
        dhat[i] = _register_estimate(x, p, n_delay, eps[i], i)


@kernel
def affine_sampled_observer_output(t, x, u, p, y, info):
    """Sampled observer in control-affine form: y = (d̂, χ̂₂), registers of d̂ and ε."""
    m = u.size - 6
    n_delay = int(p[_N])
    terms, eps, dhat = np.empty(AFFINE_SIZE), np.empty(3), np.empty(3)
    _affine_innovation(x, u, p, _AS_MODEL + _AS_MODEL_M * m, terms, eps)
    _affine_sampled_dhat(x, p, n_delay, eps, dhat)
    for i in range(3):
        y[i] = dhat[i]
        y[3 + i] = x[i]
    return OK


@kernel
def affine_sampled_observer_update(t, x, u, p, xn, info):
    """Sampled observer in control-affine form: forward Euler on χ̂₂, shift registers."""
    m = u.size - 6
    mo = _AS_MODEL + _AS_MODEL_M * m
    h, n_delay = p[_H], int(p[_N])
    terms, eps, dhat, r = np.empty(AFFINE_SIZE), np.empty(3), np.empty(3), np.empty(3)
    _affine_innovation(x, u, p, mo, terms, eps)
    _affine_sampled_dhat(x, p, n_delay, eps, dhat)
    _affine_rates(x, u, p, mo, _AS_LIMIT, terms, dhat[0], dhat[1], dhat[2], r)
    for i in range(3):
        xn[i] = x[i] + h * r[i]
    _shift_registers(x, xn, n_delay, dhat[0], dhat[1], dhat[2], eps[0], eps[1], eps[2])
    return OK


@kernel
def affine_continuous_observer_output(t, x, u, p, y, info):
    """Continuous observer in control-affine form: y = (d̂, χ̂₂), Padé delays of d̂ and ε."""
    m = u.size - 6
    mo = _AC_MODEL + _AC_MODEL_S * _pade_size(p) + _AC_MODEL_M * m
    terms, eps, dhat = np.empty(AFFINE_SIZE), np.empty(3), np.empty(3)
    _affine_innovation(x, u, p, mo, terms, eps)
    _pade_estimate(x, p, eps, dhat)
    for i in range(3):
        y[i] = dhat[i]
        y[3 + i] = x[i]
    return OK


@kernel
def affine_continuous_observer_derivative(t, x, u, p, dx, info):
    """Continuous observer in control-affine form: χ̂̇₂ and ṗ = A p + B (d̂, ε)."""
    m = u.size - 6
    s = _pade_size(p)
    mo = _AC_MODEL + _AC_MODEL_S * s + _AC_MODEL_M * m
    terms, eps, dhat = np.empty(AFFINE_SIZE), np.empty(3), np.empty(3)
    _affine_innovation(x, u, p, mo, terms, eps)
    _pade_estimate(x, p, eps, dhat)
    _affine_rates(x, u, p, mo, _AC_LIMIT + _AC_LIMIT_S * s, terms, dhat[0], dhat[1], dhat[2],
                  dx)  # fmt: skip
    _pade_rates(x, p, dhat, eps, dx)
    return OK


def _initial_state(nstates: int) -> SignalState:
    # Every learning observer starts at χ̂₂(0) = χ₂(0) with a zero delay history.
    return SignalState((("chi2", 3),), nstates=nstates)


def _observer_setup(gains, plant, name, timebase, constants, model="paper", rigid_body=None,
                    saturated_input=False):  # fmt: skip
    """(gains, m, layout, params, inputs, outputs, affine) of an observer block."""
    if model not in MODELS:
        raise ValueError(f"model must be one of {MODELS}; got {model!r}")
    gains = LearningObserverGains() if gains is None else gains
    plant = PlantModel() if plant is None else plant
    m = plant.n_thrusters
    affine = model != "paper" or bool(saturated_input)
    sizes = {"m": m}
    if timebase == "continuous":
        sizes["s"] = constants["pade"].size
    template = _observer_template(timebase, model if affine else None, bool(saturated_input))
    _check_offsets(template, timebase, affine)
    checks, defaults = {}, {}
    if not affine:
        defaults.update(model_defaults(plant))
    else:
        defaults.update(affine_model_defaults(model, plant=plant, rigid_body=rigid_body))
        unlimited = np.full(m, np.inf)
        if saturated_input:
            defaults[THRUST_LIMIT_KEY] = unlimited
            checks[THRUST_LIMIT_KEY] = partial(check_thrust_limit, m=m)
        else:
            constants = {**constants, "thrust_limit": unlimited}
    layout = template.build(name, sizes=sizes, constants=constants, checks=checks,
                            defaults=defaults)  # fmt: skip
    params = gains.params(name)
    inputs = signal_names("chi1", 3) + signal_names("chi2", 3) + signal_names("u", m)
    outputs = signal_names("dhat", 3) + signal_names("chi2hat", 3)
    return gains, m, layout, params, inputs, outputs, affine


def sampled_learning_observer(
    gains: LearningObserverGains | None = None,
    *,
    plant: PlantModel | None = None,
    model: str = "paper",
    rigid_body: RigidBodyModel | None = None,
    saturated_input: bool = False,
    h: float = 1e-3,
    name: str = "observer",
) -> ct.NonlinearIOSystem:
    """The learning observer in the sampled timebase: exact shift-register delays.

    Parameters
    ----------
    gains : LearningObserverGains, optional
        Observer gains (the paper's ILO if omitted).
    plant : PlantModel, optional
        The plant the nominal model is taken from when the block is used alone (neither
        ``model.*`` nor ``plant.*`` given; the paper's if omitted).
    model : {'paper', 'rigid-body'}
        Nominal model: the paper's χ̂̇₂ = f + J u + Q χ̃₂ + d̂, or the control-affine form
        χ̂̇₂ = F + G (J u + d̂) + Q χ̃₂ (:mod:`ftcblocks.blocks.affine_model`) with the learning law
        on ε = G⁻¹ χ̃₂, so that d̂ estimates the body-frame lumped disturbance
        d_l = J (u_a − u) + d.
    rigid_body : RigidBodyModel, optional
        Defaults of the ``'rigid-body'`` model.
    saturated_input : bool, optional
        Use J sat(u) with the per-thruster limit ``fault.thrust_limit`` (+inf if the
        diagram has none) in the state equation, so that the known saturation excess stays
        out of d̂ (the saturation-aware loop).
    h : float, optional
        Sample time [s]; Tᵢ must be a whole multiple of it (N = Tᵢ/h).
    name : str, optional
        Block name; the gains' keys are ``name + '.q'``, ``'.l1'``, ``'.l2'``, ``'.l3'``.

    Returns
    -------
    KernelBlock
        Inputs ``chi1[0..2]``, ``chi2[0..2]``, ``u[0..m-1]`` (commanded thrust); outputs
        ``dhat[0..2]``, ``chi2hat[0..2]``; states ``chi2hat`` (3), then the d̂ and χ̃₂
        histories, newest first, 3N each.
    """
    if h is None:
        raise ValueError("a sampled observer needs the sample time h > 0 [s]")
    h = as_positive_scalar(h, "h")
    gains = LearningObserverGains() if gains is None else gains
    N = step_count(gains.delay, h, "the learning interval T_i")
    gains, m, layout, params, inputs, outputs, affine = _observer_setup(
        gains, plant, name, "sampled", {"h": h, "delay_steps": float(N)}, model, rigid_body,
        saturated_input,
    )  # fmt: skip
    kern = Kernel(
        name, 3 + 6 * N, 6 + m, 6, layout,
        affine_sampled_observer_output if affine else sampled_observer_output,
        update=affine_sampled_observer_update if affine else sampled_observer_update,
        feedthrough=np.repeat([[False] * 3 + [True] * 3 + [False] * m, [False] * (6 + m)], 3, 0),
        initial_state=_initial_state(3 + 6 * N),
    )  # fmt: skip
    states = (
        signal_names("chi2hat", 3)
        + [f"dhat_hist[{j},{i}]" for j in range(N) for i in range(3)]
        + [f"xtilde_hist[{j},{i}]" for j in range(N) for i in range(3)]
    )
    return kernel_system(kern, inputs=inputs, outputs=outputs, states=states, params=params, dt=h)


def continuous_learning_observer(
    gains: LearningObserverGains | None = None,
    *,
    plant: PlantModel | None = None,
    model: str = "paper",
    rigid_body: RigidBodyModel | None = None,
    saturated_input: bool = False,
    pade_order: int = DEFAULT_PADE_ORDER,
    name: str = "observer",
) -> ct.NonlinearIOSystem:
    """The learning observer in continuous time: Padé delays, d̂ solved in closed form.

    Parameters
    ----------
    gains : LearningObserverGains, optional
        Observer gains (the paper's ILO if omitted).
    plant : PlantModel, optional
        The plant the nominal model is taken from when the block is used alone (neither
        ``model.*`` nor ``plant.*`` given; the paper's if omitted).
    model : {'paper', 'rigid-body'}
        Nominal model: the paper's χ̂̇₂ = f + J u + Q χ̃₂ + d̂, or the control-affine form
        χ̂̇₂ = F + G (J u + d̂) + Q χ̃₂ (:mod:`ftcblocks.blocks.affine_model`) with the learning law
        on ε = G⁻¹ χ̃₂, so that d̂ estimates the body-frame lumped disturbance
        d_l = J (u_a − u) + d.
    rigid_body : RigidBodyModel, optional
        Defaults of the ``'rigid-body'`` model.
    saturated_input : bool, optional
        Use J sat(u) with the per-thruster limit ``fault.thrust_limit`` (+inf if the
        diagram has none) in the state equation, so that the known saturation excess stays
        out of d̂ (the saturation-aware loop).
    pade_order : int, optional
        Padé order n of each delay.
    name : str, optional
        Block name; the gains' keys are ``name + '.q'``, ``'.l1'``, ``'.l2'``, ``'.l3'``.

    Returns
    -------
    KernelBlock
        The signals of :func:`sampled_learning_observer`; states ``chi2hat`` (3), then the
        Padé states of the d̂ and χ̃₂ delays, 3n each.
    """
    gains = LearningObserverGains() if gains is None else gains
    A, B, C, D = pade_realization(gains.delay, pade_order)
    n = A.shape[0]
    pade = np.concatenate([A.ravel(), B, C])  # one entry: A (n × n), B (n), C (n)
    gains, m, layout, params, inputs, outputs, affine = _observer_setup(
        gains, plant, name, "continuous",
        {"pade_order": float(n), "pade_D": D, "pade": pade}, model, rigid_body, saturated_input,
    )  # fmt: skip
    kern = Kernel(
        name, 3 + 6 * n, 6 + m, 6, layout,
        affine_continuous_observer_output if affine else continuous_observer_output,
        derivative=affine_continuous_observer_derivative if affine
        else continuous_observer_derivative,
        feedthrough=np.repeat([[False] * 3 + [True] * 3 + [False] * m, [False] * (6 + m)], 3, 0),
        initial_state=_initial_state(3 + 6 * n),
    )  # fmt: skip
    states = (
        signal_names("chi2hat", 3)
        + [f"pade_dhat[{j},{i}]" for j in range(n) for i in range(3)]
        + [f"pade_xtilde[{j},{i}]" for j in range(n) for i in range(3)]
    )
    return kernel_system(kern, inputs=inputs, outputs=outputs, states=states, params=params, dt=0)


def learning_observer(
    gains: LearningObserverGains | None = None,
    *,
    plant: PlantModel | None = None,
    model: str = "paper",
    rigid_body: RigidBodyModel | None = None,
    saturated_input: bool = False,
    timebase: str = "sampled",
    h: float | None = 1e-3,
    pade_order: int = DEFAULT_PADE_ORDER,
    name: str = "observer",
) -> ct.NonlinearIOSystem:
    """A learning observer block (ILO, or TLO when ``gains.l3`` is zero) in either timebase.

    Dispatches to :func:`sampled_learning_observer` or :func:`continuous_learning_observer`.

    Parameters
    ----------
    gains : LearningObserverGains, optional
        Observer gains (the paper's ILO if omitted; ``LearningObserverGains.paper_tlo()``
        for the TLO).
    plant : PlantModel, optional
        The plant the nominal model is taken from when the block is used alone (neither
        ``model.*`` nor ``plant.*`` given; the paper's if omitted).
    model : {'paper', 'rigid-body'}
        Nominal model: the paper's χ̂̇₂ = f + J u + Q χ̃₂ + d̂, or the control-affine form
        χ̂̇₂ = F + G (J u + d̂) + Q χ̃₂ (:mod:`ftcblocks.blocks.affine_model`) with the learning law
        on ε = G⁻¹ χ̃₂, so that d̂ estimates the body-frame lumped disturbance
        d_l = J (u_a − u) + d.
    rigid_body : RigidBodyModel, optional
        Defaults of the ``'rigid-body'`` model.
    saturated_input : bool, optional
        Use J sat(u) with the per-thruster limit ``fault.thrust_limit`` (+inf if the
        diagram has none) in the state equation, so that the known saturation excess stays
        out of d̂ (the saturation-aware loop).
    timebase : {'sampled', 'continuous'}
        ``'sampled'``: exact shift-register delays at step ``h``; ``'continuous'``: Padé
        delays of order ``pade_order``.
    h : float, optional
        Sample time [s] for ``'sampled'``; Tᵢ must be a whole multiple of it.
    pade_order : int, optional
        Padé order for ``'continuous'``.
    name : str, optional
        Block name.

    Returns
    -------
    KernelBlock
        See the two builders.  Use :func:`observer_initial_state` for x₀.
    """
    kw = dict(plant=plant, model=model, rigid_body=rigid_body, saturated_input=saturated_input,
              name=name)  # fmt: skip
    if timebase == "sampled":
        return sampled_learning_observer(gains, h=h, **kw)
    if timebase == "continuous":
        return continuous_learning_observer(gains, pade_order=pade_order, **kw)
    raise ValueError(f"timebase must be 'sampled' or 'continuous'; got {timebase!r}")


def observer_initial_state(observer: ct.NonlinearIOSystem, chi2_0: ArrayLike) -> np.ndarray:
    """Initial state of a learning observer: χ̂₂(0) = χ₂(0), zero delay history.

    Parameters
    ----------
    observer : NonlinearIOSystem
        A block made by :func:`learning_observer`.
    chi2_0 : array_like, shape (3,)
        Initial rates χ₂(0) [rad/s].
    """
    x0 = np.zeros(observer.nstates)
    x0[:3] = as_vector(chi2_0, 3, "chi2_0")
    return x0
