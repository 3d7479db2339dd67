"""Actuator blocks to insert between the controller and the plant: lag, rate limit,
saturation and transport delay.

Each is a kernel block (:mod:`ftcblocks.kernels`) on an n-element signal (``signal[i]`` in,
``output[i]`` out); :meth:`~ftcblocks.loop.Loop.insert` renames both to fit where it goes.
The sampled forms are exact for inputs held over each step (the loop is sampled-data):

- lag: τ ẏ = u − y per channel, discretised exactly, y⁺ = a y + (1 − a) u, a = e^{−h/τ};
- rate limit: y_k = y_{k−1} + clip(u_k − y_{k−1}, −r h, r h) (sampled only: it is a
  difference equation by nature);
- saturation: y = clip(u, lo, hi) (static, either timebase);
- transport delay: y_k = u_{k−N} per channel, a shift register (sampled); a Padé
  approximant of e^{−sT} (continuous).

Every block starts from zero (zero history, zero lagged output); give the loop's ``x0`` for
anything else.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from ..kernels import BUILD, OK, Kernel, LayoutTemplate, Param, kernel, kernel_system
from ..signals import signal_names
from ..validation import (
    EntryCheck,
    as_integer,
    as_vector,
    static_timebase,
    step_count,
    timebase_dt,
)
from .observers import pade_realization

__all__ = [
    "actuator_lag",
    "rate_limiter",
    "saturation",
    "transport_delay",
    "delay_steps",
    "static_timebase",
]


# static_timebase moved to ftcblocks.validation (imported above, still importable from here).


def _names(signal: str, output: str | None, name: str, n: int):
    out = output or f"{signal}_{name}"
    return signal_names(signal, n), signal_names(out, n)


# ---------------------------------------------------------------- first-order lag


@kernel
def _lag_output(t, x, u, p, y, info):
    y[:] = x
    return OK


#: The lag's parameter layout: h, then τ per channel; the kernels read the offsets.
LAG_PARAMS = LayoutTemplate(
    [Param("h", (), constant=BUILD), Param("tau", ("n",), check=EntryCheck(positive=True))]
)
_LAG_H, _LAG_TAU = LAG_PARAMS.offset("h"), LAG_PARAMS.offset("tau")


@kernel
def _lag_update(t, x, u, p, xn, info):
    n = x.size
    for i in range(n):
        a = math.exp(-p[_LAG_H] / p[_LAG_TAU + i])
        xn[i] = a * x[i] + (1.0 - a) * u[i]
    return OK


@kernel
def _lag_derivative(t, x, u, p, dx, info):
    for i in range(x.size):
        dx[i] = (u[i] - x[i]) / p[_LAG_TAU + i]
    return OK


def actuator_lag(
    tau: ArrayLike,
    n: int = 4,
    *,
    timebase: str = "sampled",
    h: float | None = 1e-3,
    signal: str = "u",
    output: str | None = None,
    name: str = "lag",
) -> ct.NonlinearIOSystem:
    """First-order lag per channel, τᵢ ẏᵢ = uᵢ − yᵢ.

    Parameters
    ----------
    tau : float or array_like, shape (n,)
        Time constants [s], > 0 (parameter ``name + '.tau'``).
    n : int, optional
        Number of channels (thrusters).
    timebase : {'sampled', 'continuous'}
        Sampled: the exact discretisation for inputs held over each step.
    h : float, optional
        Sample time [s] (sampled).
    signal, output : str, optional
        Base names of the input and output (default output ``signal + '_' + name``).
    name : str, optional
        Block name.

    Returns
    -------
    NonlinearIOSystem
        States: the lagged outputs (no direct feedthrough).
    """
    n = as_integer(n, "n")
    tau = as_vector(tau, n, "tau", positive=True)
    dt = timebase_dt(timebase, h)
    sampled = timebase == "sampled"
    layout = LAG_PARAMS.build(name, sizes={"n": n},
                              constants={"h": float(dt) if sampled else 0.0})  # fmt: skip
    kern = Kernel(
        name, n, n, n, layout, _lag_output,
        update=_lag_update if sampled else None,
        derivative=None if sampled else _lag_derivative,
        feedthrough=np.zeros((n, n), bool),
    )  # fmt: skip
    ins, outs = _names(signal, output, name, n)
    return kernel_system(kern, inputs=ins, outputs=outs, states=signal_names(f"{name}_y", n),
                         params={f"{name}.tau": tau}, dt=dt)  # fmt: skip


# ---------------------------------------------------------------- rate limit


#: The rate limiter's parameter layout: h, then the rate per channel.
RATE_PARAMS = LayoutTemplate(
    [Param("h", (), constant=BUILD), Param("rate", ("n",), check=EntryCheck(positive=True))]
)
_RATE_H, _RATE_R = RATE_PARAMS.offset("h"), RATE_PARAMS.offset("rate")


@kernel
def _rate_step(x, u, p, i):
    step = p[_RATE_R + i] * p[_RATE_H]
    return x[i] + min(max(u[i] - x[i], -step), step)


@kernel
def _rate_output(t, x, u, p, y, info):
    for i in range(x.size):
        y[i] = _rate_step(x, u, p, i)
    return OK


@kernel
def _rate_update(t, x, u, p, xn, info):
    for i in range(x.size):
        xn[i] = _rate_step(x, u, p, i)
    return OK


def rate_limiter(
    rate: ArrayLike,
    n: int = 4,
    *,
    h: float = 1e-3,
    signal: str = "u",
    output: str | None = None,
    name: str = "rate_limit",
) -> ct.NonlinearIOSystem:
    """Slew-rate limit per channel (sampled): the output moves at most r·h per step.

    Parameters
    ----------
    rate : float or array_like, shape (n,)
        Largest rate of change [units/s], > 0 (parameter ``name + '.rate'``).
    n : int, optional
        Number of channels.
    h : float, optional
        Sample time [s].
    signal, output : str, optional
        Base names of the input and output.
    name : str, optional
        Block name.

    Returns
    -------
    NonlinearIOSystem
        States: the previous outputs (start at 0); direct feedthrough.
    """
    n = as_integer(n, "n")
    rate = as_vector(rate, n, "rate", positive=True)
    dt = timebase_dt("sampled", h)
    layout = RATE_PARAMS.build(name, sizes={"n": n}, constants={"h": dt})
    kern = Kernel(name, n, n, n, layout, _rate_output, update=_rate_update,
                  feedthrough=np.eye(n, dtype=bool))  # fmt: skip
    ins, outs = _names(signal, output, name, n)
    return kernel_system(kern, inputs=ins, outputs=outs, states=signal_names(f"{name}_y", n),
                         params={f"{name}.rate": rate}, dt=dt)  # fmt: skip


# ---------------------------------------------------------------- saturation


#: The saturation's parameter layout: the lower then the upper limits (n each).
SATURATION_PARAMS = LayoutTemplate([Param("lower", ("n",)), Param("upper", ("n",))])
_SAT_LO, _SAT_HI = (SATURATION_PARAMS.linear_offset(k, "n") for k in ("lower", "upper"))


@kernel
def _saturation_output(t, x, u, p, y, info):
    n = u.size
    lo, hi = _SAT_LO[0] + _SAT_LO[1] * n, _SAT_HI[0] + _SAT_HI[1] * n
    for i in range(n):
        y[i] = min(max(u[i], p[lo + i]), p[hi + i])
    return OK


def saturation(
    lower: ArrayLike,
    upper: ArrayLike,
    n: int = 4,
    *,
    signal: str = "u",
    output: str | None = None,
    name: str = "saturation",
) -> ct.NonlinearIOSystem:
    """Clip each channel to [lower, upper] (static: it adopts the loop's timebase).

    Parameters
    ----------
    lower, upper : float or array_like, shape (n,)
        Limits, lower < upper (parameters ``name + '.lower'``, ``'.upper'``).
    n : int, optional
        Number of channels.
    signal, output : str, optional
        Base names of the input and output.
    name : str, optional
        Block name.
    """
    n = as_integer(n, "n")
    lo, hi = as_vector(lower, n, "lower"), as_vector(upper, n, "upper")
    if np.any(lo >= hi):
        raise ValueError(f"saturation needs lower < upper on every channel; got {lo} and {hi}")
    layout = SATURATION_PARAMS.build(name, sizes={"n": n})
    kern = Kernel(name, 0, n, n, layout, _saturation_output, feedthrough=np.eye(n, dtype=bool))
    ins, outs = _names(signal, output, name, n)
    # dt=None: static, it adopts the loop's timebase
    return kernel_system(kern, inputs=ins, outputs=outs,
                         params={f"{name}.lower": lo, f"{name}.upper": hi})  # fmt: skip


# ---------------------------------------------------------------- transport delay

#: The sampled delay's parameter layout: the register length L, then the steps Nᵢ (n).
#: The state holds, per channel i, x[i L + j] = u_i at step k − 1 − j.
SHIFT_PARAMS = LayoutTemplate(
    [Param("length", (), constant=BUILD), Param("steps", ("n",), constant=BUILD)]
)
_SHIFT_L, _SHIFT_N = SHIFT_PARAMS.offset("length"), SHIFT_PARAMS.offset("steps")


@kernel
def _shift_output(t, x, u, p, y, info):
    n = u.size
    L = int(p[_SHIFT_L])
    for i in range(n):
        N = int(p[_SHIFT_N + i])
        y[i] = u[i] if N == 0 else x[i * L + N - 1]
    return OK


@kernel
def _shift_update(t, x, u, p, xn, info):
    n = u.size
    L = int(p[_SHIFT_L])
    for i in range(n):
        for j in range(L - 1, 0, -1):
            xn[i * L + j] = x[i * L + j - 1]
        xn[i * L] = u[i]
    return OK


#: The continuous delay's parameter layout: one realization per channel, each A (q×q),
#: B (q), C (q), D flattened (the kernels read a channel's block from ``_PADE``).
PADE_PARAMS = LayoutTemplate([Param("pade", ("size",), constant=BUILD)])
_PADE = PADE_PARAMS.offset("pade")


@kernel
def _pade_output(t, x, u, p, y, info):
    n = u.size
    q = x.size // n
    size = q * q + 2 * q + 1
    for i in range(n):
        base = _PADE + i * size
        acc = p[base + q * q + 2 * q] * u[i]
        for j in range(q):
            acc += p[base + q * q + q + j] * x[i * q + j]
        y[i] = acc
    return OK


@kernel
def _pade_derivative(t, x, u, p, dx, info):
    n = u.size
    q = x.size // n
    size = q * q + 2 * q + 1
    for i in range(n):
        base = _PADE + i * size
        for r in range(q):
            acc = p[base + q * q + r] * u[i]
            for c in range(q):
                acc += p[base + r * q + c] * x[i * q + c]
            dx[i * q + r] = acc
    return OK


def delay_steps(delay: ArrayLike, h: float, n: int) -> np.ndarray:
    """Delays [s] as whole numbers of samples, or raise ValueError.

    Parameters
    ----------
    delay : float or array_like, shape (n,)
        Delays [s], ≥ 0, whole multiples of ``h``.
    h : float
        Sample time [s].
    n : int
        Number of channels.
    """
    delay = as_vector(delay, n, "delay", nonnegative=True)
    return np.array(
        [step_count(d, h, f"delay[{i}]", minimum=0) for i, d in enumerate(delay)], dtype=int
    )


def transport_delay(
    delay: ArrayLike | None = None,
    n: int = 4,
    *,
    steps: ArrayLike | None = None,
    timebase: str = "sampled",
    h: float | None = 1e-3,
    pade_order: int = 5,
    signal: str = "u",
    output: str | None = None,
    name: str = "delay",
) -> ct.NonlinearIOSystem:
    """A transport delay per channel: exact shift register (sampled) or Padé (continuous).

    Parameters
    ----------
    delay : float or array_like, shape (n,), optional
        Delays [s], ≥ 0 (0 passes the channel through).  Sampled: whole multiples of ``h``.
    n : int, optional
        Number of channels.
    steps : int or array_like of int, shape (n,), optional
        Sampled delays in samples, instead of ``delay``.
    timebase : {'sampled', 'continuous'}
        Sampled: y_k = u_{k−N} exactly.  Continuous: the diagonal Padé approximant of order
        ``pade_order`` of e^{−sT}.
    h : float, optional
        Sample time [s] (sampled).
    pade_order : int, optional
        Padé order (continuous).
    signal, output : str, optional
        Base names of the input and output.
    name : str, optional
        Block name.

    Returns
    -------
    NonlinearIOSystem
        Zero initial history.  The delays are build-time constants (they size the state).
    """
    n = as_integer(n, "n")
    dt = timebase_dt(timebase, h)
    ins, outs = _names(signal, output, name, n)
    if (delay is None) == (steps is None):
        raise ValueError("give exactly one of delay= (seconds) or steps= (samples)")
    if timebase == "sampled":
        if steps is None:
            N = delay_steps(delay, dt, n)
        else:
            N = np.broadcast_to(np.asarray(steps), (n,))
            if not all(isinstance(s, int | np.integer) and s >= 0 for s in N.tolist()):
                raise ValueError(f"steps must be integers >= 0 per channel; got {steps!r}")
            N = N.astype(int)
        L = max(int(N.max()), 1)
        constants = {"steps": N.astype(float), "length": float(L)}
        layout = SHIFT_PARAMS.build(name, sizes={"n": n}, constants=constants)
        kern = Kernel(name, n * L, n, n, layout, _shift_output, update=_shift_update,
                      feedthrough=np.diag(N == 0))  # fmt: skip
        states = [f"{name}_{i}[{j}]" for i in range(n) for j in range(L)]
        return kernel_system(kern, inputs=ins, outputs=outs, states=states, dt=dt)
    if steps is not None:
        raise ValueError("steps= is for the sampled timebase; give delay= in seconds")
    delays = as_vector(delay, n, "delay", nonnegative=True)
    q = as_integer(pade_order, "pade_order")
    blocks = []
    for T in delays:
        if T > 0:
            A, B, C, D = pade_realization(float(T), q)
        else:
            A, B, C, D = np.zeros((q, q)), np.zeros(q), np.zeros(q), 1.0
        blocks.append(np.concatenate([A.ravel(), B, C, [D]]))
    layout = PADE_PARAMS.build(name, sizes={"size": n * (q * q + 2 * q + 1)},
                               constants={"pade": np.concatenate(blocks)})  # fmt: skip
    kern = Kernel(name, n * q, n, n, layout, _pade_output, derivative=_pade_derivative,
                  feedthrough=np.eye(n, dtype=bool))  # fmt: skip
    states = [f"{name}_{i}[{j}]" for i in range(n) for j in range(q)]
    return kernel_system(kern, inputs=ins, outputs=outs, states=states, dt=0)
