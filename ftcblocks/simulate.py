"""Simulation of assembled loops with python-control, with stop-and-report on failure."""

from __future__ import annotations

import control as ct
import numpy as np
import pandas as pd

from .errors import SimulationDivergedError, SimulationError

__all__ = ["simulate", "time_grid", "trajectory_frame", "ENGINES"]

ENGINES = ("control", "fast")


def time_grid(t_final: float, step: float) -> np.ndarray:
    """Times 0, step, 2·step, …, t_final (t_final must be a whole number of steps).

    Parameters
    ----------
    t_final : float
        Horizon [s].
    step : float
        Sample time [s].
    """
    n = int(round(t_final / step))
    if n < 1 or abs(n * step - t_final) > 1e-9 * max(1.0, t_final):
        raise ValueError(
            f"t_final = {t_final!r} s must be a whole multiple of the step "
            f"{step!r} s (got {t_final / step:.6g} steps)"
        )
    return np.arange(n + 1) * step


def _first_nonfinite(resp: ct.TimeResponseData) -> None:
    bad = ~np.isfinite(resp.outputs)
    if np.any(bad):
        k = int(np.argmax(bad.any(axis=0)))
        i = int(np.argmax(bad[:, k]))
        raise SimulationDivergedError(
            f"output {resp.output_labels[i]} became non-finite at t = {resp.time[k]:.6g} s",
            time=resp.time[k],
            axis=i,
        )


def check_on_violation(on_violation: str) -> None:
    """Raise ValueError unless ``on_violation`` is ``'raise'`` or ``'truncate'``."""
    if on_violation not in ("raise", "truncate"):
        raise ValueError(f"on_violation must be 'raise' or 'truncate'; got {on_violation!r}")


def check_initial_state(loop: ct.InterconnectedSystem, x0) -> np.ndarray:
    """``x0`` as a float vector of the loop's state length, else a ValueError."""
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (loop.nstates,):
        raise ValueError(f"x0 must have shape ({loop.nstates},); got {x0.shape}")
    return x0


def times_before_failure(times: np.ndarray, err: SimulationError, sampled: bool) -> np.ndarray:
    """The sample times a truncated run keeps: those strictly before the failure.

    A sampled run also drops the last of them, so that every kept sample was produced by
    updates that ran before the failing one.  Both engines keep these same samples.

    Parameters
    ----------
    times : ndarray
        The run's sample times [s].
    err : SimulationError
        The failure, with its ``time``.
    sampled : bool
        Whether the loop is the sampled-data model.
    """
    kept = times[times < err.time - (0 if sampled else 1e-9)]
    if sampled and len(kept) > 1:
        kept = kept[:-1]
    if len(kept) < 2:
        raise err
    return kept


def simulate(
    loop: ct.InterconnectedSystem,
    t_final: float | None = None,
    *,
    x0: np.ndarray | None = None,
    engine: str = "control",
    output_step: float | None = None,
    method: str = "RK45",
    rtol: float = 1e-6,
    atol: float = 1e-8,
    max_step: float | None = None,
    on_violation: str = "raise",
    params: dict | None = None,
) -> ct.TimeResponseData:
    """Simulate an assembled loop from its initial state.

    Parameters
    ----------
    loop : InterconnectedSystem
        A loop from :func:`~ftcblocks.loop.paper_loop` or :func:`~ftcblocks.loop.closed_loop`.
    t_final : float, optional
        Horizon [s] (the scenario's if omitted).
    x0 : ndarray, optional
        Initial state (``loop.ftc.x0`` if omitted).
    engine : {'control', 'fast'}
        ``'control'``: :func:`control.input_output_response`; ``'fast'``: the flattened
        simulator of :mod:`ftcblocks.fastsim` (same answers, much faster).
    output_step : float, optional
        Continuous model: spacing of the returned samples [s] (default 1e-3).  Ignored for
        the sampled model, which returns every step.
    method : str, optional
        ``scipy.integrate.solve_ivp`` method for the continuous model.
    rtol, atol : float, optional
        Solver tolerances (continuous model).
    max_step : float, optional
        Largest solver step [s] (continuous model; default: no limit).
    on_violation : {'raise', 'truncate'}
        When the run leaves the prescribed bound (PPB controller) or diverges: ``'raise'``
        the :class:`~ftcblocks.errors.SimulationError`; ``'truncate'`` return the response
        up to the last good sample with the error attached as ``response.violation``.
    params : dict, optional
        Parameter overrides passed to python-control (keys ``'block.name'``).

    Returns
    -------
    TimeResponseData
        Outputs named as the loop's (``chi1[0]``, …); ``response.violation`` is None unless
        the run was truncated.  :func:`trajectory_frame` turns it into a DataFrame.
    """
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}; got {engine!r}")
    check_on_violation(on_violation)
    info = getattr(loop, "ftc", None)
    if t_final is None:
        if info is None or info.scenario is None:
            raise ValueError("t_final is required for a loop without a scenario")
        t_final = info.scenario.t_final
    if x0 is None:
        if info is None or info.x0 is None:
            raise ValueError("x0 is required for a loop without a default initial state")
        x0 = info.x0
    x0 = check_initial_state(loop, x0)
    if engine == "fast":
        from . import fastsim

        return fastsim.simulate_fast(
            loop,
            t_final,
            x0=x0,
            output_step=output_step,
            method=method,
            rtol=rtol,
            atol=atol,
            max_step=max_step,
            on_violation=on_violation,
            params=params,
        )

    sampled = loop.dt not in (0, None)
    step = loop.dt if sampled else (output_step or 1e-3)
    T = time_grid(t_final, step)

    def run(times):
        kwargs = {}
        if not sampled:
            solver = dict(rtol=rtol, atol=atol)
            if max_step is not None:
                solver["max_step"] = max_step
            kwargs = dict(solve_ivp_method=method, solve_ivp_kwargs=solver)
        resp = ct.input_output_response(loop, times, 0, x0, params=params, **kwargs)
        _first_nonfinite(resp)
        resp.violation = None
        return resp

    try:
        return run(T)
    except SimulationError as err:
        if on_violation == "raise":
            raise
        resp = run(times_before_failure(T, err, sampled))
        resp.violation = err
        return resp


def trajectory_frame(resp: ct.TimeResponseData) -> pd.DataFrame:
    """The response's outputs as a DataFrame: a ``time`` column and one column per output.

    Parameters
    ----------
    resp : TimeResponseData
        From :func:`simulate`.
    """
    data = {"time": np.asarray(resp.time)}
    outputs = np.atleast_2d(resp.outputs)
    for i, label in enumerate(resp.output_labels):
        data[label] = outputs[i]
    return pd.DataFrame(data)
