"""Performance metrics of a run, each with its definition.

Every metric is a plain function of sampled signals with its thresholds and windows as
keyword arguments; :data:`DEFINITIONS` states each in words, and reports print them next
to the numbers.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

__all__ = [
    "rmse",
    "convergence_time",
    "bound_margin",
    "control_energy",
    "thrust_integral",
    "estimation_bias",
    "DEFINITIONS",
    "tracking_metrics",
    "signal_block",
]

#: Default threshold of the tracking convergence time [rad].
TRACKING_TOLERANCE = 0.01

DEFINITIONS = {
    "rmse": "root-mean-square of e_1 over the samples with t in [t_start, t_end] [rad]",
    "convergence_time": (
        "earliest time t_c such that |x(t)| <= tol for every sample "
        "t >= t_c (inf if the last sample is above tol) [s]"
    ),
    "bound_held": "True if -lower*phi(t) < e_1(t) < upper*phi(t) at every sample",
    "min_margin": (
        "smallest distance from e_1 to the nearer bound edge over the run, "
        "min_t min(e - lo, hi - e) [rad] (negative: bound crossed)"
    ),
    "max_abs_u": "largest |u_i(t)| over samples and thrusters [thrust units]",
    "control_energy": "integral of sum_i u_i(t)^2 dt by the trapezoidal rule",
    "thrust_integral": "integral of sum_i |u_i(t)| dt by the trapezoidal rule [thrust units s]",
    "estimation_bias": (
        "1 - g per axis, g = sum(d_hat * d_l) / sum(d_l^2) over the window (least-squares "
        "gain of the estimate d_hat on the true d_l)"
    ),
}


def rmse(t: ArrayLike, x: ArrayLike, *, window: tuple[float, float] | None = None) -> np.ndarray:
    """Root-mean-square of each row of ``x`` over the samples whose time is in ``window``.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times [s].
    x : array_like, shape (k, N)
        Signals.
    window : (float, float), optional
        Closed interval [t_start, t_end] of times to include (the whole run if None).
    """
    t, x = np.asarray(t), np.atleast_2d(x)
    mask = np.ones_like(t, dtype=bool) if window is None else (t >= window[0]) & (t <= window[1])
    if not mask.any():
        raise ValueError(f"the window {window} contains no sample (run spans [{t[0]}, {t[-1]}] s)")
    return np.sqrt(np.mean(x[:, mask] ** 2, axis=1))


def convergence_time(t: ArrayLike, x: ArrayLike, tol: float | ArrayLike) -> np.ndarray:
    """Earliest time after which abs(x) stays within ``tol`` (see :data:`DEFINITIONS`).

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times [s].
    x : array_like, shape (k, N)
        Signals (errors).
    tol : float or array_like, shape (k,)
        Threshold per row (> 0).
    """
    t, x = np.asarray(t), np.atleast_2d(x)
    tol = np.broadcast_to(np.asarray(tol, float), (x.shape[0],))
    if np.any(tol <= 0):
        raise ValueError(f"tol must be > 0; got {tol}")
    out = np.empty(x.shape[0])
    for i in range(x.shape[0]):
        above = np.nonzero(np.abs(x[i]) > tol[i])[0]
        if above.size == 0:
            out[i] = t[0]
        elif above[-1] == t.size - 1:
            out[i] = np.inf
        else:
            out[i] = t[above[-1] + 1]
    return out


def bound_margin(e: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> np.ndarray:
    """Smallest distance to the nearer bound edge per axis (negative if crossed).

    Parameters
    ----------
    e, lo, hi : array_like, shape (3, N)
        Error and the band edges.
    """
    e, lo, hi = np.atleast_2d(e), np.atleast_2d(lo), np.atleast_2d(hi)
    return np.min(np.minimum(e - lo, hi - e), axis=1)


def control_energy(t: ArrayLike, u: ArrayLike) -> float:
    """Integral of the summed squared thrust (see :data:`DEFINITIONS`).

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times [s].
    u : array_like, shape (m, N)
        Thrust.
    """
    return float(np.trapezoid(np.sum(np.atleast_2d(u) ** 2, axis=0), np.asarray(t)))


def thrust_integral(t: ArrayLike, u: ArrayLike) -> float:
    """Integral of the summed absolute thrust, a fuel proxy (see :data:`DEFINITIONS`).

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times [s].
    u : array_like, shape (m, N)
        Thrust.
    """
    return float(np.trapezoid(np.sum(np.abs(np.atleast_2d(u)), axis=0), np.asarray(t)))


def estimation_bias(
    t: ArrayLike, truth: ArrayLike, estimate: ArrayLike, *, window: tuple[float, float]
) -> np.ndarray:
    """Relative bias 1 − g of an estimate, g its least-squares gain on the truth per row.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times [s].
    truth, estimate : array_like, shape (k, N)
        True signal (d_l) and its estimate (d_hat).
    window : (float, float)
        Closed interval of times used.
    """
    t, truth, estimate = np.asarray(t), np.atleast_2d(truth), np.atleast_2d(estimate)
    mask = (t >= window[0]) & (t <= window[1])
    if not mask.any():
        raise ValueError(f"the window {window} contains no sample (run spans [{t[0]}, {t[-1]}] s)")
    num = np.sum(estimate[:, mask] * truth[:, mask], axis=1)
    return 1.0 - num / np.sum(truth[:, mask] ** 2, axis=1)


def signal_block(frame: pd.DataFrame, base: str) -> np.ndarray:
    """Rows of a vector signal ``base[0..]`` from a trajectory frame, shape (n, N).

    Parameters
    ----------
    frame : DataFrame
        From :func:`~ftcblocks.simulate.trajectory_frame`.
    base : str
        Signal base name (``'e'``, ``'u'``, ...).
    """
    cols = [c for c in frame.columns if c.startswith(base + "[")]
    if not cols:
        raise ValueError(f"no signal {base!r} in the frame; columns are {list(frame.columns)}")
    return frame[cols].to_numpy().T


def tracking_metrics(
    frame: pd.DataFrame,
    *,
    tol: float = TRACKING_TOLERANCE,
    window: tuple[float, float] | None = None,
) -> dict:
    """Per-axis tracking metrics of a run, each with its definition.

    Parameters
    ----------
    frame : DataFrame
        Trajectory from :func:`~ftcblocks.simulate.trajectory_frame`.
    tol : float, optional
        Threshold of the convergence time [rad].
    window : (float, float), optional
        RMSE window (whole run if None).

    Returns
    -------
    dict
        ``{metric: {"value": ..., "definition": ...}}``, JSON-serializable.

    Raises
    ------
    ValueError
        ``frame`` is not a DataFrame with a ``time`` column and at least one row (a
        response from :func:`~ftcblocks.simulate` is turned into one by
        :func:`~ftcblocks.simulate.trajectory_frame`), or lacks a signal.
    """
    if not isinstance(frame, pd.DataFrame):
        raise ValueError(
            f"tracking_metrics takes a trajectory DataFrame; got {type(frame).__name__} "
            "(pass trajectory_frame(resp) for a response from simulate)"
        )
    if "time" not in frame.columns or len(frame) == 0:
        raise ValueError(
            "tracking_metrics needs a 'time' column and at least one sample; got columns "
            f"{list(frame.columns)[:8]} and {len(frame)} row(s)"
        )
    t = frame["time"].to_numpy()
    e = signal_block(frame, "e")
    lo, hi = signal_block(frame, "bound_lo"), signal_block(frame, "bound_hi")
    u = signal_block(frame, "u")
    margin = bound_margin(e, lo, hi)
    win = window or (float(t[0]), float(t[-1]))

    def entry(value, definition):
        return {"value": value, "definition": definition}

    conv = convergence_time(t, e, tol)
    return {
        "rmse": entry(
            rmse(t, e, window=win).tolist(),
            DEFINITIONS["rmse"] + f"; window [{win[0]:g}, {win[1]:g}] s",
        ),
        "convergence_time": entry(
            [None if np.isinf(c) else float(c) for c in conv],
            DEFINITIONS["convergence_time"] + f"; x = e_1, tol = {tol:g} rad; null = not converged",
        ),
        "bound_held": entry(bool(np.all(margin > 0)), DEFINITIONS["bound_held"]),
        "min_margin": entry(margin.tolist(), DEFINITIONS["min_margin"]),
        "max_abs_u": entry(float(np.max(np.abs(u))), DEFINITIONS["max_abs_u"]),
        "control_energy": entry(control_energy(t, u), DEFINITIONS["control_energy"]),
        "t_final": entry(float(t[-1]), "last simulated time [s]"),
    }
