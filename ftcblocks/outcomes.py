"""What became of a run: its outcome class, and whether the fault left the plant controllable.

Outcome classes (:data:`OUTCOMES`), decided in this order, the first that applies:

- ``'error'``: the run raised before or while it was simulated (a campaign records it with
  its message; nothing was simulated to classify);
- ``'diverged'``: the engine stopped the run because a state became non-finite or passed the
  divergence limit (a :class:`~ftcblocks.errors.SimulationDivergedError`, the kernels'
  ``DIVERGED`` status, also the rigid-body plant's 3-2-1 singularity);
- ``'tumbling'``: the tracking error left [−π, π] on some axis at some recorded sample,
  ``max_t max_i abs(e_i(t)) > π`` (:data:`TUMBLE_ANGLE`): the attitude went more than half a
  turn from the reference, whatever the bound did.  A loop without the bound (no PPB) is
  never stopped by it, so a run that spins up to abs(e) = 384 rad reaches the horizon with the
  status ``'ok'``: its outcome says ``'tumbling'``;
- ``'bound_lost'``: the error left the prescribed band (−lower·φ(t), upper·φ(t)) on some
  axis at some time (a PPB loop is stopped there; for a loop without the bound, the first
  recorded sample outside it) and did not tumble;
- ``'held'``: none of these: the run reached the horizon with the error strictly inside
  the band at every recorded sample (``bound_held``).

The classes use the recorded samples (a campaign's ``output_step`` grid): a tumble shorter
than one output step is not seen (the error is continuous, so that needs rates of more
than π per step).

Controllability (:func:`controllability`): with Λ_eff(t) the effectiveness the thrusters
deliver (:func:`~ftcblocks.blocks.faults.delivered_effectiveness`: onset and build-up schedules,
intermittent windows, outage λ = 0, stuck thrusters 0 from their onset), the thrust reaches
the angular acceleration through J·Λ_eff(t).  Its smallest singular value over the horizon,

    σ_min = min_t σ₃(J · diag(Λ_eff(t))),

is 0 when the delivered thrust spans less than three axes at some time (e.g. λ₂ = λ₃ = 0
with the paper's J): no controller can hold every axis then.  ``controllable`` is
σ_min > :data:`CONTROLLABILITY_RTOL` · σ₁(J) (the healthy J's largest singular value):
a numerical-rank test.  A true outage gives σ₃ = 0 up to rounding (≈ 1e-16 σ₁), a thruster
that keeps any effectiveness above about 1e-6 counts as one, so ``controllable`` says
whether some controller with unlimited thrust can act on every axis, not whether this one
will (a small σ_min with a thrust limit may still be too little: read the ``sigma_min``
column).  It is a property of the fault schedule and J over [0, t_final], the same for every
controller variant run on the same draw.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike

from .blocks.faults import delivered_effectiveness
from .errors import BoundViolationError, SimulationError

__all__ = [
    "OUTCOMES",
    "TUMBLE_ANGLE",
    "CONTROLLABILITY_RTOL",
    "OUTCOME_DEFINITIONS",
    "classify_outcome",
    "batch_outcomes",
    "sigma_min_over",
    "controllability",
]

#: Outcome classes, from the best to the worst (see the module).
OUTCOMES = ("held", "bound_lost", "tumbling", "diverged", "error")

#: abs(e_i) beyond this on some axis is a tumble [rad].
TUMBLE_ANGLE = math.pi

#: ``controllable`` iff σ_min(J Λ_eff) > CONTROLLABILITY_RTOL · σ₁(J).
CONTROLLABILITY_RTOL = 1e-6

#: One line per class and column, for reports and ``summary.json``.
OUTCOME_DEFINITIONS = {
    "held": "reached the horizon with e strictly inside the prescribed band at every sample",
    "bound_lost": "left the prescribed band on some axis (stopped there with PPB), |e| <= pi",
    "tumbling": "|e_i(t)| > pi on some axis at some recorded sample (more than half a turn)",
    "diverged": "stopped by a non-finite or diverging state (SimulationDivergedError)",
    "error": "raised before or while simulating (nothing to classify; see message)",
    "sigma_min": "min over t in [0, t_final] of the smallest singular value of "
    "J diag(Lambda_eff(t)), Lambda_eff the delivered effectiveness (stuck = 0)",
    "controllable": f"sigma_min > {CONTROLLABILITY_RTOL:g} * sigma_1(J) (J Lambda_eff has "
    "rank 3 at every time: some controller with unlimited thrust can act on every axis)",
}


def classify_outcome(
    e: ArrayLike,
    lo: ArrayLike | None,
    hi: ArrayLike | None,
    err: BaseException | None,
) -> str:
    """The outcome class of one run (see the module for the definitions and their order).

    Parameters
    ----------
    e : array_like, shape (3, N)
        Tracking error at the recorded samples (NaN after a stop are ignored).
    lo, hi : array_like, shape (3, N), optional
        The band's edges at the same samples (None: the loop has no band; then only a
        :class:`~ftcblocks.errors.BoundViolationError` counts as a loss).
    err : exception or None
        What stopped the run: None (reached the horizon), a
        :class:`~ftcblocks.errors.SimulationError`, or any other exception (``'error'``).

    Returns
    -------
    str
        One of :data:`OUTCOMES`.
    """
    if err is not None and not isinstance(err, SimulationError):
        return "error"
    if err is not None and not isinstance(err, BoundViolationError):
        return "diverged"
    e = np.atleast_2d(np.asarray(e, dtype=float))
    with np.errstate(invalid="ignore"):
        if np.any(np.abs(e[np.isfinite(e)]) > TUMBLE_ANGLE):
            return "tumbling"
    if isinstance(err, BoundViolationError):
        return "bound_lost"
    if lo is not None and hi is not None:
        lo = np.atleast_2d(np.asarray(lo, dtype=float))
        hi = np.atleast_2d(np.asarray(hi, dtype=float))
        keep = np.isfinite(e).all(axis=0)
        inside = np.minimum(e[:, keep] - lo[:, keep], hi[:, keep] - e[:, keep]) > 0
        if not inside.all():
            return "bound_lost"
    return "held"


def _block(labels: list, outputs: np.ndarray, base: str) -> np.ndarray | None:
    idx = [i for i, lab in enumerate(labels) if lab.startswith(base + "[")]
    return outputs[:, idx, :] if idx else None


def batch_outcomes(labels: list, outputs: np.ndarray, errors: list) -> np.ndarray:
    """The outcome of every run of a batch.

    Parameters
    ----------
    labels : list of str
        Output labels (must include ``e[0..2]``; ``bound_lo``/``bound_hi`` when the loop has
        a band).
    outputs : ndarray, shape (nt, ny, B)
        Recorded outputs.
    errors : list
        Per run: None or the exception that stopped it.

    Returns
    -------
    ndarray of str, shape (B,)
    """
    e = _block(labels, outputs, "e")
    if e is None:
        raise ValueError(
            "the outcome needs the tracking error e recorded; simulate with signals "
            f"including 'e' (recorded: {list(labels)})"
        )
    lo, hi = _block(labels, outputs, "bound_lo"), _block(labels, outputs, "bound_hi")
    out = []
    for b, err in enumerate(errors):
        out.append(
            classify_outcome(
                e[:, :, b].T,
                None if lo is None else lo[:, :, b].T,
                None if hi is None else hi[:, :, b].T,
                err,
            )
        )
    return np.array(out, dtype=object)


def sigma_min_over(J: ArrayLike, lam: ArrayLike) -> float:
    """min over rows t of the smallest singular value of J·diag(lam[t]).

    Parameters
    ----------
    J : array_like, shape (3, m)
        Thruster matrix.
    lam : array_like, shape (nt, m)
        Delivered effectiveness at each time.
    """
    J = np.asarray(J, dtype=float)
    lam = np.atleast_2d(np.asarray(lam, dtype=float))
    if J.ndim != 2 or lam.shape[1] != J.shape[1]:
        raise ValueError(f"J is {J.shape} and lam {lam.shape}: lam needs one column per thruster")
    distinct = np.unique(lam, axis=0)  # the schedule is piecewise: few distinct rows
    sv = np.linalg.svd(J[None, :, :] * distinct[:, None, :], compute_uv=False)
    return float(sv[:, -1].min()) if J.shape[0] <= J.shape[1] else 0.0


def controllability(
    times: ArrayLike,
    values: Mapping,
    *,
    prefix: str = "fault",
    J_key: str = "plant.J",
    rtol: float = CONTROLLABILITY_RTOL,
) -> tuple[float, bool]:
    """σ_min of J·Λ_eff over ``times`` and whether it passes the rank test (see the module).

    Parameters
    ----------
    times : array_like, shape (nt,)
        Times at which the delivered effectiveness is evaluated [s] (e.g. the run's grid
        over [0, t_final]).
    values : mapping
        One run's parameter values (the fault block's keys and ``J_key``).
    prefix : str, optional
        The fault block's name.
    J_key : str, optional
        Key of the true thruster matrix.
    rtol : float, optional
        Relative threshold: ``controllable`` iff σ_min > rtol · σ₁(J).

    Returns
    -------
    (float, bool)
        ``sigma_min`` and ``controllable``.
    """
    if J_key not in values:
        raise ValueError(f"no {J_key!r} among the parameters: cannot form J Lambda_eff")
    if not rtol > 0:
        raise ValueError(f"rtol must be > 0; got {rtol!r}")
    J = np.asarray(values[J_key], dtype=float)
    lam = delivered_effectiveness(times, values, prefix=prefix)
    smin = sigma_min_over(J, lam)
    return smin, bool(smin > rtol * np.linalg.norm(J, 2))
