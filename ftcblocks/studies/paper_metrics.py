"""Metrics of the paper reproduction, fixed before any run was looked at.

Every criterion here (thresholds, windows) was chosen from the paper's setting alone, not
from our numbers, and is stated in :data:`STUDY_DEFINITIONS` next to every table built from
it.  The functions take one run's trajectory frame (from
:func:`~ftcblocks.simulate.trajectory_frame`) and return plain dicts of per-axis arrays.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..blocks.observers import learning_steady_gain
from ..metrics import (
    DEFINITIONS,
    TRACKING_TOLERANCE,
    bound_margin,
    control_energy,
    convergence_time,
    estimation_bias,
    rmse,
    signal_block,
)

__all__ = [
    "OBSERVER_TOLERANCES",
    "STUDY_DEFINITIONS",
    "post_transient_window",
    "tracking_summary",
    "observer_summary",
    "theory_bias",
]

#: Observer convergence thresholds, as fractions of the axis's peak abs(d_l) over the run.
#: 0.20 is the primary one: it lies above both theoretical steady biases (8.0 % ILO,
#: 17.6 % TLO), so an observer in steady state meets it and the time measures the
#: transient, not the bias.  0.10 is reported as a sensitivity check.
OBSERVER_TOLERANCES = (0.20, 0.10)

STUDY_DEFINITIONS = {
    "rmse_whole": DEFINITIONS["rmse"] + "; window = the whole run [0, T]",
    "rmse_window": (
        DEFINITIONS["rmse"] + "; window = the second half of the run [T/2, T] "
        "(post-transient: after every convergence time the paper reports, "
        "<= 7.2 s, for T = 20 s)"
    ),
    "tracking_convergence": (
        DEFINITIONS["convergence_time"] + f"; x = e_1 per axis, tol = {TRACKING_TOLERANCE:g} rad"
    ),
    "observer_convergence": (
        DEFINITIONS["convergence_time"]
        + "; x = d_l - d_hat per axis, tol = rho * max_t |d_l(t)| on "
        "that axis, rho = 0.20 (primary) or 0.10"
    ),
    "observer_rmse": "root-mean-square of d_l - d_hat over the whole run [rad/s^2]",
    "observer_bias": (
        "1 - g, g = sum(d_hat * d_l) / sum(d_l^2) over [T/2, T] (least-squares "
        "gain of d_hat on d_l); theory for slowly varying d_l: "
        "1 - 1/(1 + q(1 - l1)/(l2 + l3))"
    ),
    "bound_held": DEFINITIONS["bound_held"],
    "min_margin": DEFINITIONS["min_margin"],
    "max_abs_u": DEFINITIONS["max_abs_u"],
    "control_energy": DEFINITIONS["control_energy"],
    "reduction": "100 * (1 - ours_A / ours_B) per axis, A the proposed and B the compared "
    "scheme [%]",
}


def post_transient_window(t_final: float) -> tuple[float, float]:
    """The post-transient RMSE window [T/2, T] of a run of horizon ``t_final`` [s].

    Parameters
    ----------
    t_final : float
        Horizon of the run [s], > 0.
    """
    if not t_final > 0:
        raise ValueError(f"t_final must be > 0 s; got {t_final!r}")
    return (0.5 * t_final, float(t_final))


def _nan3() -> np.ndarray:
    return np.full(3, np.nan)


def _covers(t: np.ndarray, window: tuple[float, float]) -> bool:
    # A truncated run that stopped before the window ends has no honest window value.
    return t[-1] >= window[1] - 1e-9


def tracking_summary(frame: pd.DataFrame, *, t_final: float, stopped: bool) -> dict:
    """Tracking metrics of one run (see :data:`STUDY_DEFINITIONS`).

    Parameters
    ----------
    frame : DataFrame
        Trajectory of the run.
    t_final : float
        Horizon the run was asked for [s] (defines the post-transient window).
    stopped : bool
        True if the run was truncated (bound lost or diverged): convergence times are then
        reported as not converged (inf) and window metrics past the stop as NaN.

    Returns
    -------
    dict
        ``rmse_whole``, ``rmse_window``, ``convergence`` (3,) arrays; ``bound_held`` bool,
        ``min_margin`` (3,), ``max_abs_u``, ``control_energy`` floats, ``t_end`` [s].
    """
    t = frame["time"].to_numpy()
    e = signal_block(frame, "e")
    u = signal_block(frame, "u")
    margin = bound_margin(e, signal_block(frame, "bound_lo"), signal_block(frame, "bound_hi"))
    window = post_transient_window(t_final)
    return {
        "rmse_whole": rmse(t, e) if not stopped else _nan3(),
        "rmse_window": rmse(t, e, window=window) if _covers(t, window) else _nan3(),
        "convergence": (
            np.full(3, np.inf) if stopped else convergence_time(t, e, TRACKING_TOLERANCE)
        ),
        "bound_held": bool(np.all(margin > 0)) and not stopped,
        "min_margin": margin,
        "max_abs_u": float(np.max(np.abs(u))),
        "control_energy": control_energy(t, u),
        "t_end": float(t[-1]),
    }


def observer_summary(frame: pd.DataFrame, *, t_final: float, stopped: bool) -> dict:
    """Estimation metrics of one run's observer (see :data:`STUDY_DEFINITIONS`).

    Parameters
    ----------
    frame : DataFrame
        Trajectory of the run (needs ``d_l`` and ``dhat``).
    t_final : float
        Horizon the run was asked for [s].
    stopped : bool
        True if the run was truncated.

    Returns
    -------
    dict
        ``convergence`` {rho: (3,) array}, ``rmse`` (3,), ``bias`` (3,) (fraction, not %).
    """
    t = frame["time"].to_numpy()
    d_l, dhat = signal_block(frame, "d_l"), signal_block(frame, "dhat")
    err = d_l - dhat
    peak = np.max(np.abs(d_l), axis=1)
    conv = {
        rho: (np.full(3, np.inf) if stopped else convergence_time(t, err, rho * peak))
        for rho in OBSERVER_TOLERANCES
    }
    window = post_transient_window(t_final)
    if _covers(t, window):
        bias = estimation_bias(t, d_l, dhat, window=window)
    else:
        bias = _nan3()
    return {"convergence": conv, "rmse": rmse(t, err) if not stopped else _nan3(), "bias": bias}


def theory_bias(q: float, l1: float, l2: float, l3: float) -> float:
    """Steady relative bias of a learning observer, 1 − 1/(1 + q(1 − l₁)/(l₂ + l₃)).

    Parameters
    ----------
    q : float
        Observer gain Q (per axis).
    l1, l2, l3 : float
        Learning gains.
    """
    if l2 + l3 == 0:
        raise ValueError("l2 + l3 must be nonzero (otherwise d_hat never learns)")
    return 1.0 - float(learning_steady_gain(q, l1, l2, l3))
