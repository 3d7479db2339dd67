"""Simulating assembled loops: one front for the engines, with stop-and-report on failure.

Engines (all give the same answers; the tests hold them to 1e-9 sampled, to the solver
tolerance continuous):

- ``'compiled'`` (default): the whole diagram as one numba-compiled step
  (:mod:`ftcblocks.compiled`); falls back to ``'fast'`` for a block without a kernel;
- ``'fast'``: the flattened diagram, block functions on a batch axis (:mod:`ftcblocks.fastsim`);
- ``'control'``: :func:`control.input_output_response`, the reference.
"""

from __future__ import annotations

import control as ct
import numpy as np
import pandas as pd

from . import compiled, fastsim
from .errors import SimulationError
from .fastsim import BatchResult
from .runrules import (
    check_initial_state,
    check_on_violation,
    first_nonfinite,
    time_grid,
    times_before_failure,
)

__all__ = [
    "simulate",
    "simulate_batch",
    "time_grid",
    "trajectory_frame",
    "ENGINES",
    "BATCH_ENGINES",
]

#: Engines of :func:`simulate`, the default first.
ENGINES = ("compiled", "fast", "control")
#: Engines of :func:`simulate_batch`, the default first.
BATCH_ENGINES = ("compiled", "fast")


def simulate(
    loop: ct.InterconnectedSystem,
    t_final: float | None = None,
    *,
    x0: np.ndarray | None = None,
    engine: str = "compiled",
    output_step: float | None = None,
    method: str = "RK45",
    rtol: float = 1e-6,
    atol: float = 1e-8,
    max_step: float | None = None,
    on_violation: str = "raise",
    params: dict | None = None,
    inputs: np.ndarray | None = None,
) -> ct.TimeResponseData:
    """Simulate an assembled loop from its initial state.

    Parameters
    ----------
    loop : InterconnectedSystem
        A loop from :func:`~ftcblocks.paper.paper_loop` or :func:`~ftcblocks.loop.closed_loop`.
    t_final : float, optional
        Horizon [s] (the scenario's if omitted).
    x0 : ndarray, optional
        Initial state (``loop.ftc.x0`` if omitted).
    engine : {'compiled', 'fast', 'control'}
        ``'compiled'`` (default): the diagram compiled with numba (:mod:`ftcblocks.compiled`;
        a block without a kernel makes it fall back to ``'fast'``, with a warning);
        ``'fast'``: the flattened simulator of :mod:`ftcblocks.fastsim`; ``'control'``:
        :func:`control.input_output_response`.  Same answers, in decreasing speed.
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
    inputs : ndarray, shape (loop.ninputs, nt), optional
        The inputs of a loop built with ``exogenous=...`` (rows in ``loop.input_labels``
        order) at the times ``time_grid(t_final, step)``, step = h sampled or
        ``output_step`` continuous: held over each step (sampled) or linearly interpolated
        (continuous), as :func:`control.input_output_response` reads them
        (:mod:`ftcblocks.exogenous`).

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
    sampled = loop.dt not in (0, None)
    step = loop.dt if sampled else (output_step or 1e-3)
    U = 0
    if inputs is not None or loop.ninputs:
        from .exogenous import check_inputs, drive

        if inputs is None:
            raise ValueError(
                f"this loop has {loop.ninputs} inputs ({', '.join(loop.input_labels[:3])}, ...): "
                "give inputs= (one row per input, one column per time of the grid)"
            )
        if not loop.ninputs:
            raise ValueError(
                "this loop has no exogenous inputs: build it with exogenous=('reference', "
                "'disturbance') (or one of them) to drive it with inputs="
            )
        T = time_grid(t_final, step)
        _, U = check_inputs(list(loop.input_labels), T, inputs)
        if engine in ("compiled", "fast"):
            resp = simulate(
                drive(loop, T, U),
                t_final,
                x0=x0,
                engine=engine,
                output_step=output_step,
                method=method,
                rtol=rtol,
                atol=atol,
                max_step=max_step,
                on_violation=on_violation,
                params=params,
            )
            return _as_response_of(loop, resp, U)
    if engine in ("compiled", "fast"):
        run_one = compiled.simulate_compiled if engine == "compiled" else fastsim.simulate_fast
        return run_one(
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

    T = time_grid(t_final, step)

    def run(times):
        kwargs = {}
        if not sampled:
            solver = dict(rtol=rtol, atol=atol)
            if max_step is not None:
                solver["max_step"] = max_step
            kwargs = dict(solve_ivp_method=method, solve_ivp_kwargs=solver)
        u = U if np.ndim(U) == 0 else U[:, : times.size]
        resp = ct.input_output_response(loop, times, u, x0, params=params, **kwargs)
        first_nonfinite(resp.time, resp.outputs, resp.output_labels)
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


def _as_response_of(loop, resp: ct.TimeResponseData, U: np.ndarray) -> ct.TimeResponseData:
    """The driven loop's response with the outputs and inputs of ``loop`` (the exogenous one)."""
    labels = list(resp.output_labels)
    rows = [labels.index(lab) for lab in loop.output_labels]
    nt = np.asarray(resp.time).size
    out = ct.TimeResponseData(
        resp.time,
        np.asarray(resp.outputs)[rows],
        resp.states,
        U[:, :nt],
        output_labels=list(loop.output_labels),
        state_labels=list(resp.state_labels) if resp.state_labels else None,
        input_labels=list(loop.input_labels),
        sysname=loop.name,
    )
    out.violation = getattr(resp, "violation", None)
    return out


def simulate_batch(
    loop: ct.InterconnectedSystem,
    t_final: float | None = None,
    *,
    engine: str = "compiled",
    **options,
) -> BatchResult:
    """Simulate B runs of one diagram at once (parameter sets, initial states, faults).

    Parameters
    ----------
    loop : InterconnectedSystem
        The diagram.
    t_final : float, optional
        Horizon [s] (the scenario's if omitted).
    engine : {'compiled', 'fast'}
        :func:`ftcblocks.compiled.simulate_batch` (default; every parameter batches,
        matrices included) or :func:`ftcblocks.fastsim.simulate_batch`.
    **options
        The engine's keyword arguments (``params_batch``, ``x0_batch``, ``n_runs``,
        ``params``, ``output_step``, ``decimate``, ``signals``, ``keep_states``,
        ``method``, ``rtol``, ``atol``, ``max_step``, ``progress``).

    Returns
    -------
    BatchResult
        Outputs (nt, ny, B), per-run errors and status.
    """
    if engine not in BATCH_ENGINES:
        raise ValueError(f"engine must be one of {BATCH_ENGINES} for a batch; got {engine!r}")
    run = compiled.simulate_batch if engine == "compiled" else fastsim.simulate_batch
    return run(loop, t_final, **options)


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
