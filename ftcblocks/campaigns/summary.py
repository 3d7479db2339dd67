"""One run's summary metrics (a run-table row) from a batched simulation.

Every metric is one of :mod:`ftcblocks.metrics`, evaluated on the recorded output grid
(the campaign's ``output_step``) over the samples before the run stopped, if it did.  A
loop that enforces its bound (PPB) is stopped by the engine at the first step outside
it; for a loop that does not, the loss is the first recorded sample outside the band.
"""

from __future__ import annotations

import numpy as np

from ..errors import BoundViolationError, SimulationError
from ..metrics import (
    DEFINITIONS,
    bound_margin,
    control_energy,
    convergence_time,
    estimation_bias,
    rmse,
    thrust_integral,
)
from ..outcomes import OUTCOME_DEFINITIONS, OUTCOMES, classify_outcome
from .spec import MetricOptions

__all__ = ["METRIC_SIGNALS", "run_metrics", "metric_columns", "metric_definitions"]

#: Signal bases the metrics need recorded.
METRIC_SIGNALS = ("e", "bound_lo", "bound_hi", "u", "dhat", "d_l")

_AXES = 3


def _win_name(w: tuple[float, float]) -> str:
    return f"rmse_{w[0]:g}_{w[1]:g}"


def _vec(name: str) -> list[str]:
    return [f"{name}[{i}]" for i in range(_AXES)]


def metric_columns(opts: MetricOptions, t_final: float) -> list[str]:
    """The run-table metric columns, in order (the same for every run, ok or not).

    Parameters
    ----------
    opts : MetricOptions
        Metric definitions.
    t_final : float
        Horizon [s].
    """
    cols = ["status", "outcome", "message", "t_end", "bound_held", "loss_time", "loss_axis"]
    cols += ["min_margin"]
    cols += _vec("min_margin")
    for w in opts.windows(t_final):
        cols += _vec(_win_name(w))
    cols += _vec("conv_time") + _vec("obs_conv_time") + _vec("obs_rmse") + _vec("obs_bias")
    cols += ["max_abs_u", "control_energy", "thrust_integral"]
    return cols


def metric_definitions(opts: MetricOptions, t_final: float) -> dict[str, str]:
    """Each metric column's definition (written to ``summary.json``).

    Parameters
    ----------
    opts : MetricOptions
        Metric definitions.
    t_final : float
        Horizon [s].
    """
    half = (0.5 * t_final, float(t_final))
    out = {
        "status": "ok (reached the horizon), bound_violation, diverged, or error (raised)",
        "outcome": "held, bound_lost, tumbling, diverged or error (ftcblocks.outcomes: "
        + "; ".join(f"{k}: {OUTCOME_DEFINITIONS[k]}" for k in OUTCOMES)
        + ")",
        "sigma_min": OUTCOME_DEFINITIONS["sigma_min"] + " (on the output grid)",
        "controllable": OUTCOME_DEFINITIONS["controllable"],
        "message": "why the run stopped (empty if it did not)",
        "t_end": "last recorded time before any stop [s]",
        "bound_held": DEFINITIONS["bound_held"] + ", over the whole horizon (False if stopped)",
        "loss_time": "time the error first left the bound [s] (NaN if it never did)",
        "loss_axis": "axis that left it first (-1 if none)",
        "min_margin": DEFINITIONS["min_margin"]
        + "; smallest over the three axes; a run stopped by a bound loss counts the excess "
        "beyond the edge at the loss (negative)",
        "min_margin[i]": DEFINITIONS["min_margin"] + "; per axis",
        "conv_time[i]": DEFINITIONS["convergence_time"]
        + f"; x = e_1, tol = {opts.tracking_tol:g} rad (inf if stopped)",
        "obs_conv_time[i]": DEFINITIONS["convergence_time"]
        + f"; x = d_l - d_hat, tol = {opts.observer_rho:g} * max_t abs(d_l) on that axis",
        "obs_rmse[i]": "root-mean-square of d_l - d_hat over the run (NaN if stopped)",
        "obs_bias[i]": DEFINITIONS["estimation_bias"]
        + f"; window [{half[0]:g}, {half[1]:g}] s (NaN if not reached)",
        "max_abs_u": DEFINITIONS["max_abs_u"],
        "control_energy": DEFINITIONS["control_energy"],
        "thrust_integral": DEFINITIONS["thrust_integral"],
        "metric grid": "metrics are evaluated on the recorded output grid (output_step)",
    }
    for w in opts.windows(t_final):
        out[_win_name(w) + "[i]"] = (
            DEFINITIONS["rmse"] + f"; window [{w[0]:g}, {w[1]:g}] s (NaN if not reached)"
        )
    return out


def _status(err: SimulationError | None) -> str:
    if err is None:
        return "ok"
    return "bound_violation" if isinstance(err, BoundViolationError) else "diverged"


def _block(labels: list[str], out: np.ndarray, base: str) -> np.ndarray:
    idx = [i for i, lab in enumerate(labels) if lab.startswith(base + "[")]
    return out[:, idx].T


def run_metrics(
    time: np.ndarray,
    labels: list[str],
    outputs: np.ndarray,
    err: SimulationError | None,
    *,
    opts: MetricOptions,
    t_final: float,
) -> dict:
    """The metric columns of one run.

    Parameters
    ----------
    time : ndarray, shape (nt,)
        Recorded times [s].
    labels : list of str
        Output labels.
    outputs : ndarray, shape (nt, ny)
        The run's recorded outputs (NaN from its stop on).
    err : SimulationError or None
        What stopped the run.
    opts : MetricOptions
        Metric definitions.
    t_final : float
        Horizon asked for [s].
    """
    row = dict.fromkeys(metric_columns(opts, t_final), np.nan)
    row.update(status=_status(err), message="" if err is None else str(err), loss_axis=-1)
    e = _block(labels, outputs, "e")
    row["outcome"] = classify_outcome(
        e, _block(labels, outputs, "bound_lo"), _block(labels, outputs, "bound_hi"), err
    )
    keep = np.isfinite(e).all(axis=0)
    if err is not None:
        keep &= time < err.time
    t = time[keep]
    stopped = err is not None
    row["bound_held"] = False
    if isinstance(err, BoundViolationError):
        row["loss_time"], row["loss_axis"] = err.time, err.axis
    if t.size < 2:
        row["t_end"] = float(t[-1]) if t.size else np.nan
        return row
    row["t_end"] = float(t[-1])
    e = e[:, keep]
    lo = _block(labels, outputs, "bound_lo")[:, keep]
    hi = _block(labels, outputs, "bound_hi")[:, keep]
    u = _block(labels, outputs, "u")[:, keep]
    d_l = _block(labels, outputs, "d_l")[:, keep]
    dhat = _block(labels, outputs, "dhat")[:, keep]
    margin = bound_margin(e, lo, hi)
    if isinstance(err, BoundViolationError) and 0 <= err.axis < _AXES:
        # The kept samples end inside the band; the loss itself is the (negative) margin.
        margin[err.axis] = min(margin[err.axis], -abs(err.excess))
    row["min_margin"] = float(margin.min())
    row.update(zip(_vec("min_margin"), margin.tolist(), strict=True))
    inside = np.minimum(e - lo, hi - e) > 0
    if not inside.all() and np.isnan(row["loss_time"]):
        k = int(np.argmax(~inside.all(axis=0)))
        row["loss_time"], row["loss_axis"] = float(t[k]), int(np.argmax(~inside[:, k]))
    row["bound_held"] = bool(inside.all()) and not stopped
    covered = t[-1] >= t_final - 1e-9 and not stopped
    for w in opts.windows(t_final):
        if t[-1] >= w[1] - 1e-9:
            row.update(zip(_vec(_win_name(w)), rmse(t, e, window=w).tolist(), strict=True))
    conv = np.full(_AXES, np.inf) if stopped else convergence_time(t, e, opts.tracking_tol)
    row.update(zip(_vec("conv_time"), conv.tolist(), strict=True))
    peak = np.max(np.abs(d_l), axis=1)
    if stopped or np.any(peak == 0):
        oconv = np.full(_AXES, np.inf)
    else:
        oconv = convergence_time(t, d_l - dhat, opts.observer_rho * peak)
    row.update(zip(_vec("obs_conv_time"), oconv.tolist(), strict=True))
    if covered:
        row.update(zip(_vec("obs_rmse"), rmse(t, d_l - dhat).tolist(), strict=True))
        with np.errstate(invalid="ignore", divide="ignore"):
            bias = estimation_bias(t, d_l, dhat, window=(0.5 * t_final, float(t_final)))
        row.update(zip(_vec("obs_bias"), bias.tolist(), strict=True))
    row["max_abs_u"] = float(np.max(np.abs(u)))
    row["control_energy"] = control_energy(t, u)
    row["thrust_integral"] = thrust_integral(t, u)
    return row
