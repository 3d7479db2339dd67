"""Loops driven from outside: the user's reference and disturbance as loop inputs.

A loop built with ``exogenous=("reference", "disturbance")`` (:func:`~ftcblocks.loop.closed_loop`,
:func:`~ftcblocks.paper.paper_loop`) leaves those source blocks out: the signals they
produced (``yd``, ``yd_dot``, ``yd_ddot``; ``d``) become the loop's inputs, so
:func:`control.input_output_response` takes the user's signals ``U`` on a time grid ``T``.
The library's engines take them through :func:`drive`: the samples become a table-source
block (with a kernel, so the compiled engine runs it) in place of the exogenous inputs, read
exactly as python-control reads ``U``:

- sampled model: the value at step k is ``U[:, k]`` (a zero-order hold over the step);
- continuous model: linear interpolation between the samples (and linear extrapolation
  past the ends), as :func:`control.input_output_response` does.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from .kernels import OK, Kernel, Param, ParamLayout, kernel, kernel_system
from .loop import EXOGENOUS_ROLES, closed_loop

__all__ = ["EXOGENOUS_ROLES", "input_table_source", "drive", "check_inputs"]


#: Role of the table block :func:`drive` puts in the loop.
_TABLE_ROLE = "exogenous_inputs"
#: Header of the table kernel's parameter vector: t0, step, number of samples, hold flag.
_HEADER = 4


@kernel
def table_output(t, x, u, p, y, info):
    """Table-source kernel: y = the samples at t (held, or linearly interpolated).

    ``p`` = [t0, step, n, hold, values]; the values are row-major (outputs × capacity),
    the first n columns used.
    """
    t0, step, n, hold = p[0], p[1], int(p[2]), p[3]
    cap = (p.shape[0] - 4) // y.shape[0]
    s = (t - t0) / step
    if hold > 0.5:
        k = int(math.floor(s + 0.5))
        k = min(max(k, 0), n - 1)
        for i in range(y.shape[0]):
            y[i] = p[4 + i * cap + k]
    else:
        k = min(max(int(math.floor(s)), 0), n - 2)
        f = s - k
        for i in range(y.shape[0]):
            a = p[4 + i * cap + k]
            y[i] = a + f * (p[4 + i * cap + k + 1] - a)
    return OK


def _capacity(n: int) -> int:
    # Sample counts rounded up to a power of two: the compiled diagram's parameter layout
    # (and so its generated source) depends on the table's size, and a handful of sizes
    # keeps it from being compiled again for every horizon.
    return 1 << max(int(n - 1).bit_length(), 1)


def check_inputs(labels, T: ArrayLike, U: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """(T, U) as float arrays, validated against the loop's input labels.

    Parameters
    ----------
    labels : sequence of str
        The loop's input labels.
    T : array_like, shape (nt,)
        Times [s], uniformly spaced, increasing.
    U : array_like, shape (len(labels), nt)
        The inputs at those times.
    """
    T = np.asarray(T, dtype=float)
    U = np.asarray(U, dtype=float)
    n = len(labels)
    if T.ndim != 1 or T.size < 2:
        raise ValueError(f"T must be a 1-D time grid of at least 2 samples; got shape {T.shape}")
    if U.ndim == 1 and n == 1:
        U = U[None]
    if U.shape != (n, T.size):
        raise ValueError(
            f"inputs must have shape ({n}, {T.size}): one row per loop input "
            f"({', '.join(labels[:4])}{', ...' if n > 4 else ''}) and one column per time; "
            f"got {U.shape}"
        )
    if not np.all(np.isfinite(U)):
        bad = int(np.argwhere(~np.isfinite(U))[0][0])
        raise ValueError(f"inputs must be finite; input {labels[bad]!r} is not")
    step = np.diff(T)
    if not np.all(step > 0) or np.max(np.abs(step - step[0])) > 1e-9 * max(1.0, abs(T[-1])):
        raise ValueError("T must be uniformly spaced and increasing (the simulation's grid)")
    return T, U


def input_table_source(
    labels, T: ArrayLike, U: ArrayLike, *, dt: float = 0, name: str = _TABLE_ROLE
) -> ct.NonlinearIOSystem:
    """A source block that outputs the samples ``U`` under the names ``labels``.

    Parameters
    ----------
    labels : sequence of str
        Output names (the loop's input labels).
    T : array_like, shape (nt,)
        Uniform time grid [s].
    U : array_like, shape (len(labels), nt)
        Samples.
    dt : float, optional
        0: continuous (linear interpolation); h: sampled (the sample at each step).
    name : str, optional
        Block name.
    """
    labels = list(labels)
    T, U = check_inputs(labels, T, U)
    cap = _capacity(T.size)
    values = np.zeros((len(labels), cap))
    values[:, : T.size] = U
    header = [T[0], (T[-1] - T[0]) / (T.size - 1), T.size, 1.0 if dt else 0.0]
    table = np.concatenate([header, values.ravel()])
    layout = ParamLayout([Param(f"{name}.table", table.shape, constant=table)])
    kern = Kernel(name, 0, 0, len(labels), layout, table_output)
    return kernel_system(kern, inputs=[], outputs=labels, dt=dt or None)


def drive(loop, T: ArrayLike, U: ArrayLike):
    """The loop with its exogenous inputs fed from samples: a closed loop for any engine.

    Parameters
    ----------
    loop : Loop
        A loop built with ``exogenous=...``.
    T : array_like, shape (nt,)
        The simulation's time grid [s] (uniform).
    U : array_like, shape (loop.ninputs, nt)
        The inputs, rows in ``loop.input_labels`` order.

    Returns
    -------
    Loop
        The same blocks plus a table source under the role ``'exogenous_inputs'``; same
        state vector as ``loop`` (the table has no state).
    """

    info = loop.info
    if not info.exogenous:
        raise ValueError(
            "this loop has no exogenous inputs: build it with exogenous=('reference', "
            "'disturbance') (or a subset) to drive it with inputs="
        )
    table = input_table_source(loop.input_labels, T, U, dt=loop.dt)
    given = {r: b for r, b in info.given.items() if r not in info.exogenous}
    driven = closed_loop(
        insertions=info.insertions,
        performance=info.performance,
        enforces_bound=info.enforces_bound,
        name=info.name,
        scenario=info.scenario,
        labels=info.labels,
        **given,
        **{_TABLE_ROLE: table},
    )
    if info.x0 is not None:
        driven.info.x0 = np.asarray(info.x0, float)
    return driven
