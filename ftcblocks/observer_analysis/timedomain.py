"""Time-domain simulation of the error dynamics (exact delay buffer) and decay-rate fit."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_integer
from .gains import positive

__all__ = [
    "ErrorSimulation",
    "simulate_error_dynamics",
    "fit_decay_rate",
]


@dataclasses.dataclass(frozen=True)
class ErrorSimulation:
    """Result of :func:`simulate_error_dynamics`.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Time grid [s].
    error : ndarray, shape (n,) or (n, B)
        :math:`\\tilde\\chi_2` at the grid points.
    dhat : ndarray
        :math:`\\hat d` at the grid points (right limits at the jumps at multiples of T).
    d : ndarray
        :math:`d_l` at the grid points.
    """

    t: np.ndarray
    error: np.ndarray
    dhat: np.ndarray
    d: np.ndarray

    @property
    def dtilde(self) -> np.ndarray:
        """Estimation error :math:`\\tilde d = d_l - \\hat d`."""
        return self.d - self.dhat


def simulate_error_dynamics(
    q: ArrayLike,
    l1: ArrayLike,
    l2: ArrayLike,
    l3: ArrayLike,
    T: float,
    *,
    t_final: float,
    N: int = 20,
    e0: ArrayLike = 1.0,
    d: float | Callable[[float], ArrayLike] = 0.0,
) -> ErrorSimulation:
    r"""Simulate the per-axis error dynamics with an exact delay buffer.

    Solves :math:`\dot e = -(q + l_2)e + g(t)`,
    :math:`g = d_l - l_1\hat d(t-T) - l_3 e(t-T)`,
    :math:`\hat d = l_1\hat d(t-T) + l_2 e + l_3 e(t-T)` on the grid :math:`h = T/N`.  On
    every step the delayed values come from the buffer of the step exactly :math:`N` steps
    earlier, stored with both end values (right limit at its start, left limit at its end),
    so the jumps of :math:`\hat d` at multiples of T are carried exactly; :math:`g` is taken
    linear on the step and the linear ODE is integrated exactly (first-order-hold exponential
    integrator, local error :math:`O(h^3)`).  Zero history for :math:`t < 0`.
    Gains may be arrays (a batch, trailing axis), sharing the delay T.

    Parameters
    ----------
    q, l1, l2, l3 : array_like
        Gains; scalars or 1-D arrays of a common length B (batch).
    T : float
        Delay [s], > 0.
    t_final : float
        End time [s], > 0.
    N : int, default 20
        Steps per delay (h = T/N).
    e0 : array_like, default 1.0
        Initial error :math:`\tilde\chi_2(0)`.
    d : float or callable, default 0.0
        Lumped disturbance :math:`d_l`: a constant or a function of t returning a scalar or
        a (B,) array.

    Returns
    -------
    ErrorSimulation
    """
    T = positive(T, "T (learning delay, s)")
    t_final = positive(t_final, "t_final")
    N = as_integer(N, "N (steps per delay)")
    q, l1, l2, l3, e = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (q, l1, l2, l3, e0))
    )
    if q.ndim > 1:
        raise ValueError(f"gains must be scalars or 1-D arrays; got shape {q.shape}")
    if np.any(~(q > 0)):
        raise ValueError("q must be > 0 in every entry")
    h = T / N
    n_steps = int(math.ceil(t_final / h - 1e-9))
    t = np.arange(n_steps + 1) * h
    dfun = d if callable(d) else (lambda _t, _c=float(d): _c)
    a = q + l2
    E = np.exp(-a * h)
    phi1 = np.where(a != 0, -np.expm1(-a * h) / np.where(a != 0, a, 1), h)
    phi2 = np.where(a != 0, (h - phi1) / (np.where(a != 0, a, 1) * h), h / 2)
    shape = (N,) + q.shape
    # Ring buffers for the last N steps: value at the step start (right limit) and end.
    dh_s, dh_e = np.zeros(shape), np.zeros(shape)
    e_s, e_e = np.zeros(shape), np.zeros(shape)
    e = e.astype(float).copy()
    out_e = np.empty((n_steps + 1,) + q.shape)
    out_dh = np.empty_like(out_e)
    out_d = np.empty_like(out_e)
    d_now = np.broadcast_to(np.asarray(dfun(0.0), dtype=float), q.shape)
    for n in range(n_steps):
        i = n % N
        d_next = np.broadcast_to(np.asarray(dfun(t[n + 1]), dtype=float), q.shape)
        g0 = d_now - l1 * dh_s[i] - l3 * e_s[i]
        g1 = d_next - l1 * dh_e[i] - l3 * e_e[i]
        e_new = E * e + phi1 * g0 + phi2 * (g1 - g0)
        dhs = l1 * dh_s[i] + l2 * e + l3 * e_s[i]
        dhe = l1 * dh_e[i] + l2 * e_new + l3 * e_e[i]
        out_e[n], out_dh[n], out_d[n] = e, dhs, d_now
        dh_s[i], dh_e[i], e_s[i], e_e[i] = dhs, dhe, e, e_new
        e, d_now = e_new, d_next
    i = n_steps % N
    out_e[-1] = e
    out_dh[-1] = l1 * dh_s[i] + l2 * e + l3 * e_s[i]
    out_d[-1] = d_now
    return ErrorSimulation(t=t, error=out_e, dhat=out_dh, d=out_d)


def fit_decay_rate(
    t: ArrayLike,
    y: ArrayLike,
    *,
    t_min: float = 0.0,
    t_max: float | None = None,
    floor: float = 1e-11,
) -> float:
    """Exponential rate of the envelope of a signal, by a log-linear least-squares fit.

    Two monotone upper envelopes are formed on the window: the backward running maximum
    :math:`\\max_{\\tau \\ge t}|y(\\tau)|` (tight for a decaying signal) and the forward
    running maximum :math:`\\max_{\\tau \\le t}|y(\\tau)|` (tight for a growing one).  Each
    is fitted as :math:`\\log` envelope :math:`\\approx a + \\sigma t`; the loose envelope
    is nearly flat, so the fit with the larger :math:`|\\sigma|` is returned.  Samples below
    ``floor`` times the largest value in the window are ignored (round-off).

    Parameters
    ----------
    t : array_like, shape (n,)
        Times [s].
    y : array_like, shape (n,)
        Signal.
    t_min : float, default 0
        Start of the fit window [s].
    t_max : float, optional
        End of the fit window [s]; default the end of the data.
    floor : float, default 1e-11
        Relative level below which samples are ignored.

    Returns
    -------
    float
        Fitted rate :math:`\\sigma` [1/s] (negative for decay, positive for growth).
    """
    t = np.asarray(t, dtype=float)
    y = np.abs(np.asarray(y, dtype=float))
    if t.shape != y.shape or t.ndim != 1:
        raise ValueError(f"t and y must be 1-D of equal length; got {t.shape} and {y.shape}")
    t_max = t[-1] if t_max is None else float(t_max)
    win = (t >= t_min) & (t <= t_max)
    tw, yw = t[win], y[win]
    if tw.size < 3 or not np.any(yw > 0):
        raise ValueError("fewer than 3 samples (or only zeros) in the fit window; widen it")
    slopes = []
    for env in (np.maximum.accumulate(yw[::-1])[::-1], np.maximum.accumulate(yw)):
        sel = env > floor * yw.max()
        if sel.sum() >= 3:
            slopes.append(np.polyfit(tw[sel], np.log(env[sel]), 1)[0])
    if not slopes:
        raise ValueError("fewer than 3 samples in the fit window above the floor; widen it")
    return float(max(slopes, key=abs))
