"""Learning observers of the lumped disturbance (spec §4): the ILO and the TLO.

Improved learning observer (ILO), per axis:

    χ̂̇₂(t) = f(χ) + J u + Q χ̃₂(t) + d̂(t)
    d̂(t)   = l₁ d̂(t − Tᵢ) + l₂ χ̃₂(t) + l₃ χ̃₂(t − Tᵢ),        χ̃₂ = χ₂ − χ̂₂.

The traditional learning observer (TLO) is the same with l₃ = 0.  The observer uses the
*commanded* thrust u and the nominal J: the faults live in d_l, which d̂ estimates.  History
for t < 0 is zero and χ̂₂(0) = χ₂(0) [G].

Two timebases (design.md §4):

- ``'sampled'`` (faithful): a discrete block of step h with Tᵢ = N h; the delays are exact
  shift registers of length N, the observer state advances by forward Euler.
- ``'continuous'``: the delays e^{−sTᵢ} replaced by diagonal Padé approximants of order n,
  as states inside the block.  The Padé approximant is biproper, so d̂ appears on both sides
  of the learning law; it is solved in closed form here (a separate Padé block would make
  an algebraic loop).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache

import control as ct
import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg import matrix_balance

from ._batch import column
from ._validation import as_positive_scalar, as_vector, step_count
from .plant import PlantModel, attitude_f
from .signals import signal_names

__all__ = [
    "LearningObserverGains",
    "DEFAULT_PADE_ORDER",
    "pade_realization",
    "learning_law",
    "observer_rate",
    "learning_observer",
    "observer_initial_state",
]

#: Padé order of the continuous observer's delays, from ``analysis/pade_order_study.py``
#: (paper ILO and disturbance, 3 s, RK45 rtol 1e-8): the relative RMS difference of d̂ from
#: the exact-delay sampled observer at h = 2.5e-4 falls 7.0e-3, 3.3e-3, 4.5e-3, 3.0e-3,
#: 1.4e-3, 1.5e-3, 9.8e-4, 9.0e-4 for orders 1, 2, 3, 4, 5, 6, 8, 10.  Order 5 is within
#: 1.6x of order 10; even orders make the loop stiff (D = +1 gives the algebraic factor
#: 1/(1 − l₁) = 8.3 instead of 1/(1 + l₁)), costing 5-20x the solver time.
DEFAULT_PADE_ORDER = 5


@dataclass(frozen=True)
class LearningObserverGains:
    """Gains of a learning observer.

    Parameters
    ----------
    q : array_like, shape (3,)
        Diagonal of Q (> 0) [1/s].
    l1 : array_like, shape (3,)
        Learning gain on d̂(t − Tᵢ); :math:`|l_1| < 1` is necessary for stability.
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
        object.__setattr__(self, "l1", as_vector(self.l1, 3, "l1"))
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
        """DC gain of d_l → d̂ per axis: 1 / (1 + q(1 − l₁)/(l₂ + l₃))."""
        return 1.0 / (1.0 + self.q * (1.0 - self.l1) / (self.l2 + self.l3))

    def params(self, prefix: str) -> dict:
        """Parameter dict for the observer block, keys ``prefix + '.' + name``."""
        return {
            f"{prefix}.q": self.q,
            f"{prefix}.l1": self.l1,
            f"{prefix}.l2": self.l2,
            f"{prefix}.l3": self.l3,
        }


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


def learning_law(dhat_delayed, xtilde, xtilde_delayed, l1, l2, l3):
    """The learning law d̂ = l₁ d̂(t−Tᵢ) + l₂ χ̃₂(t) + l₃ χ̃₂(t−Tᵢ).

    Parameters
    ----------
    dhat_delayed : ndarray
        d̂(t − Tᵢ), shape (3,) or (3, B).
    xtilde, xtilde_delayed : ndarray
        χ̃₂(t) and χ̃₂(t − Tᵢ).
    l1, l2, l3 : ndarray
        Gains, shape (3,) or (3, B).
    """
    return (
        column(l1, xtilde) * dhat_delayed
        + column(l2, xtilde) * xtilde
        + column(l3, xtilde) * xtilde_delayed
    )


def observer_rate(chi1, chi2, chi2hat, u, dhat, q, model_k, omega0, sigma, J):
    """χ̂̇₂ = f(χ) + J u + Q χ̃₂ + d̂ (the observer's state equation).

    Parameters
    ----------
    chi1, chi2 : ndarray
        Measured attitude and rates, shape (3,) or (3, B).
    chi2hat : ndarray
        Estimated rates.
    u : ndarray, shape (m,) or (m, B)
        Commanded thrust.
    dhat : ndarray
        Disturbance estimate.
    q : ndarray
        Diagonal of Q.
    model_k, omega0, sigma : ndarray or float
        Nominal model parameters of f (see :func:`~ftcblocks.plant.attitude_f`).
    J : ndarray, shape (3, m)
        Nominal thruster matrix.
    """
    xtilde = chi2 - chi2hat
    return (
        attitude_f(chi1, chi2, model_k, omega0, sigma) + J @ u + column(q, xtilde) * xtilde + dhat
    )


def learning_observer(
    gains: LearningObserverGains | None = None,
    *,
    model: PlantModel | None = None,
    timebase: str = "sampled",
    h: float | None = 1e-3,
    pade_order: int = DEFAULT_PADE_ORDER,
    name: str = "observer",
) -> ct.NonlinearIOSystem:
    """A learning observer block (ILO, or TLO when ``gains.l3`` is zero).

    Parameters
    ----------
    gains : LearningObserverGains, optional
        Observer gains (the paper's ILO if omitted; ``LearningObserverGains.paper_tlo()``
        for the TLO).
    model : PlantModel, optional
        The nominal model the observer uses for f(χ) and J (the paper's if omitted).
    timebase : {'sampled', 'continuous'}
        ``'sampled'``: exact shift-register delays at step ``h``; ``'continuous'``: Padé
        delays of order ``pade_order``.
    h : float, optional
        Sample time [s] for ``'sampled'``; Tᵢ must be a whole multiple of it.
    pade_order : int, optional
        Padé order for ``'continuous'``.
    name : str, optional
        Block name; parameter keys ``name + '.q'``, ``'.l1'``, ``'.l2'``, ``'.l3'`` and the
        model's ``'.k'``, ``'.omega0'``, ``'.sigma'``, ``'.J'``.

    Returns
    -------
    NonlinearIOSystem
        Inputs ``chi1[0..2]``, ``chi2[0..2]``, ``u[0..m-1]`` (commanded thrust); outputs
        ``dhat[0..2]``, ``chi2hat[0..2]``.  States: ``chi2hat`` (3) then the delay states
        (sampled: d̂ and χ̃₂ histories, newest first, 3N each; continuous: the Padé states of
        the d̂ and χ̃₂ delays, 3n each).  Use :func:`observer_initial_state` for x₀.
    """
    gains = LearningObserverGains() if gains is None else gains
    model = PlantModel() if model is None else model
    m = model.n_thrusters
    gain_keys = [f"{name}.{key}" for key in ("q", "l1", "l2", "l3")]
    model_keys = [f"{name}.{key}" for key in ("k", "omega0", "sigma", "J")]
    params = {**gains.params(name), **model.params(name)}
    inputs = signal_names("chi1", 3) + signal_names("chi2", 3) + signal_names("u", m)
    outputs = signal_names("dhat", 3) + signal_names("chi2hat", 3)

    def split(u):
        return u[0:3], u[3:6], u[6 : 6 + m]

    if timebase == "sampled":
        if h is None:
            raise ValueError("a sampled observer needs the sample time h > 0 [s]")
        h = as_positive_scalar(h, "h")
        N = step_count(gains.delay, h, "the learning interval T_i")

        def unpack(x):
            tail = x.shape[1:]
            return (
                x[0:3],
                x[3 : 3 + 3 * N].reshape((N, 3) + tail),
                x[3 + 3 * N : 3 + 6 * N].reshape((N, 3) + tail),
            )

        def estimate(x, u, params):
            chi1, chi2, _ = split(u)
            chi2hat, dhist, xhist = unpack(x)
            xtilde = chi2 - chi2hat
            _, l1, l2, l3 = (params[key] for key in gain_keys)
            return learning_law(dhist[N - 1], xtilde, xhist[N - 1], l1, l2, l3), xtilde

        def updfcn(t, x, u, params):
            chi1, chi2, ucmd = split(u)
            chi2hat, dhist, xhist = unpack(x)
            dhat, xtilde = estimate(x, u, params)
            q = params[gain_keys[0]]
            k, omega0, sigma, J = (params[key] for key in model_keys)
            chi2hat_next = chi2hat + h * observer_rate(
                chi1, chi2, chi2hat, ucmd, dhat, q, k, omega0, sigma, J
            )
            tail = x.shape[1:]
            # Shift registers: newest first, the oldest (t − Tᵢ) falls off the end.
            dnext = np.concatenate([dhat[None], dhist[:-1]]).reshape((3 * N,) + tail)
            xnext = np.concatenate([xtilde[None], xhist[:-1]]).reshape((3 * N,) + tail)
            return np.concatenate([chi2hat_next, dnext, xnext])

        def outfcn(t, x, u, params):
            dhat, _ = estimate(x, u, params)
            return np.concatenate([dhat, x[0:3]])

        states = (
            signal_names("chi2hat", 3)
            + [f"dhat_hist[{j},{i}]" for j in range(N) for i in range(3)]
            + [f"xtilde_hist[{j},{i}]" for j in range(N) for i in range(3)]
        )
        return ct.nlsys(
            updfcn,
            outfcn,
            inputs=inputs,
            outputs=outputs,
            states=states,
            params=params,
            name=name,
            dt=h,
        )

    if timebase == "continuous":
        A, B, C, D = pade_realization(gains.delay, pade_order)
        n = A.shape[0]

        def unpack(x):
            tail = x.shape[1:]
            return (
                x[0:3],
                x[3 : 3 + 3 * n].reshape((n, 3) + tail),
                x[3 + 3 * n : 3 + 6 * n].reshape((n, 3) + tail),
            )

        def contract(mat, states):
            # Padé states are (n, 3) for one run, (n, 3, B) for a batch; matmul on the small
            # 2-D case costs a fraction of tensordot's overhead.
            if states.ndim == 2:
                return mat @ states
            return np.tensordot(mat, states, axes=(mat.ndim - 1, 0))

        def estimate(x, u, params):
            _, chi2, _ = split(u)
            chi2hat, pd, px = unpack(x)
            xtilde = chi2 - chi2hat
            _, l1, l2, l3 = (params[key] for key in gain_keys)
            # The delayed signals are C p + D·(current input); for d̂ that input is d̂ itself,
            # so solve d̂ = l₁(C p_d + D d̂) + l₂ χ̃ + l₃(C p_x + D χ̃) for d̂.
            partial = learning_law(
                contract(C, pd), xtilde, contract(C, px) + D * xtilde, l1, l2, l3
            )
            return partial / (1.0 - column(l1, xtilde) * D), xtilde

        def updfcn(t, x, u, params):
            chi1, chi2, ucmd = split(u)
            chi2hat, pd, px = unpack(x)
            dhat, xtilde = estimate(x, u, params)
            q = params[gain_keys[0]]
            k, omega0, sigma, J = (params[key] for key in model_keys)
            tail = x.shape[1:]
            dchi2hat = observer_rate(chi1, chi2, chi2hat, ucmd, dhat, q, k, omega0, sigma, J)
            dpd = contract(A, pd) + np.multiply.outer(B, dhat)
            dpx = contract(A, px) + np.multiply.outer(B, xtilde)
            return np.concatenate(
                [dchi2hat, dpd.reshape((3 * n,) + tail), dpx.reshape((3 * n,) + tail)]
            )

        def outfcn(t, x, u, params):
            dhat, _ = estimate(x, u, params)
            return np.concatenate([dhat, x[0:3]])

        if np.any(np.abs(gains.l1 * D) >= 1):
            raise ValueError(
                "|l1| must be < 1: the learning law cannot be solved for d̂ "
                "(and the observer is unstable)"
            )
        states = (
            signal_names("chi2hat", 3)
            + [f"pade_dhat[{j},{i}]" for j in range(n) for i in range(3)]
            + [f"pade_xtilde[{j},{i}]" for j in range(n) for i in range(3)]
        )
        return ct.nlsys(
            updfcn, outfcn, inputs=inputs, outputs=outputs, states=states, params=params, name=name
        )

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
