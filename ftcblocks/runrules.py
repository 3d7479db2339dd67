"""The rules every simulation engine follows, written once.

The engines (:mod:`ftcblocks.engines.api`'s python-control path,
:mod:`ftcblocks.engines.compiled`, :mod:`ftcblocks.engines.interpreted`) and the studies
import these; this module imports none of them.

- :func:`time_grid`: the sample times of a run;
- :func:`check_on_violation`, :func:`check_initial_state`: argument checks;
- :func:`kept_sample_count` / :func:`times_before_failure`: which samples a run stopped by a
  bound loss or a divergence keeps (the truncation rule);
- :func:`first_nonfinite`, :func:`nonfinite_output_error`: a non-finite output stops a run,
  reported the same way by every engine.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import SimulationDivergedError, SimulationError

__all__ = [
    "ON_VIOLATION",
    "time_grid",
    "check_on_violation",
    "check_initial_state",
    "kept_sample_count",
    "times_before_failure",
    "first_nonfinite",
    "nonfinite_output_error",
]

#: What a simulation does when a run leaves the bound or diverges.
ON_VIOLATION = ("raise", "truncate")


def time_grid(t_final: float, step: float) -> np.ndarray:
    """Times 0, step, 2·step, …, t_final (t_final must be a whole number of steps).

    Parameters
    ----------
    t_final : float
        Horizon [s].
    step : float
        Sample time [s].
    """
    for name, value in (("t_final", t_final), ("step", step)):
        if isinstance(value, bool) or not (
            isinstance(value, (int, float, np.number)) and math.isfinite(value) and value > 0
        ):
            raise ValueError(f"{name} must be a finite number > 0 [s]; got {value!r}")
    n = int(round(t_final / step))
    if n < 1 or abs(n * step - t_final) > 1e-9 * max(1.0, t_final):
        raise ValueError(
            f"t_final = {t_final!r} s must be a whole multiple of the step "
            f"{step!r} s (got {t_final / step:.6g} steps)"
        )
    return np.arange(n + 1) * step


def check_on_violation(on_violation: str) -> None:
    """Raise ValueError unless ``on_violation`` is ``'raise'`` or ``'truncate'``.

    Parameters
    ----------
    on_violation : str
        The value to check.
    """
    if on_violation not in ON_VIOLATION:
        raise ValueError(f"on_violation must be 'raise' or 'truncate'; got {on_violation!r}")


def check_initial_state(loop, x0) -> np.ndarray:
    """``x0`` as a float vector of the loop's state length, else a ValueError.

    Parameters
    ----------
    loop : InputOutputSystem
        The diagram (its ``nstates`` is used).
    x0 : array_like
        Initial state.
    """
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (loop.nstates,):
        raise ValueError(f"x0 must have shape ({loop.nstates},); got {x0.shape}")
    return x0


def kept_sample_count(times: np.ndarray, failure_time: float, sampled: bool) -> int:
    """How many leading samples a run stopped at ``failure_time`` keeps.

    Those strictly before the failure; a sampled run also drops the last of them, so that
    every kept sample was produced by updates that ran before the failing one.

    Parameters
    ----------
    times : ndarray
        The run's sample times [s], increasing.
    failure_time : float
        When the failure was detected [s].
    sampled : bool
        Whether the loop is the sampled-data model.
    """
    times = np.asarray(times)
    kept = int(np.count_nonzero(times < failure_time - (0 if sampled else 1e-9)))
    if sampled and kept > 1:
        kept -= 1
    return kept


def times_before_failure(times: np.ndarray, err: SimulationError, sampled: bool) -> np.ndarray:
    """The sample times a truncated run keeps (:func:`kept_sample_count` of them).

    Parameters
    ----------
    times : ndarray
        The run's sample times [s].
    err : SimulationError
        The failure, with its ``time``; raised again if fewer than two samples are kept
        (there is no response to return).
    sampled : bool
        Whether the loop is the sampled-data model.
    """
    kept = kept_sample_count(times, err.time, sampled)
    if kept < 2:
        raise err
    return np.asarray(times)[:kept]


def nonfinite_output_error(
    t: float, label: str, index: int, run: int | None = None
) -> SimulationDivergedError:
    """The error of a run whose output ``label`` became non-finite at ``t``.

    Parameters
    ----------
    t : float
        Time [s].
    label : str
        Output label.
    index : int
        Its index among the outputs.
    run : int, optional
        Run index in a batch.
    """
    return SimulationDivergedError(
        f"output {label} became non-finite at t = {t:.6g} s", time=t, axis=index, run=run
    )


def first_nonfinite(time: np.ndarray, outputs: np.ndarray, labels) -> None:
    """Raise :func:`nonfinite_output_error` at the first non-finite output sample, if any.

    Parameters
    ----------
    time : ndarray, shape (nt,)
        Sample times [s].
    outputs : ndarray, shape (ny, nt)
        Outputs (python-control's layout).
    labels : sequence of str
        Output labels.
    """
    bad = ~np.isfinite(np.atleast_2d(outputs))
    if np.any(bad):
        k = int(np.argmax(bad.any(axis=0)))
        i = int(np.argmax(bad[:, k]))
        raise nonfinite_output_error(float(time[k]), labels[i], i)
