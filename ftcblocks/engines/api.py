"""Simulating assembled loops: one front for the engines, with stop-and-report on failure.

Engines (all give the same answers; the tests hold them to 1e-9 sampled, to the solver
tolerance continuous):

- ``'compiled'`` (default): the whole diagram as one numba-compiled step
  (:mod:`ftcblocks.engines.compiled`); a diagram with a user's Python block (no kernel)
  runs with the interpreter instead, after a warning;
- ``'interpreted'``: the blocks' own Python callbacks in the flattener's order, one run at
  a time (:mod:`ftcblocks.engines.interpreted`);
- ``'control'``: :func:`control.input_output_response`, the reference (one run).

``'fast'`` (the former batched numpy engine) is a deprecated name of ``'compiled'``.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import control as ct
import numpy as np
import pandas as pd

from .. import names
from ..errors import SimulationError
from ..overrides import check_parameter_keys
from ..runrules import (
    check_initial_state,
    check_on_violation,
    first_nonfinite,
    time_grid,
    times_before_failure,
)
from . import compiled, interpreted
from .core import BatchResult, record_plan, single_run

__all__ = [
    "simulate",
    "simulate_batch",
    "time_grid",
    "trajectory_frame",
    "ENGINES",
    "BATCH_ENGINES",
    "ENGINE_CAPABILITIES",
    "resolve_engine",
    "DEPRECATED_ENGINES",
]

#: What each engine can do, in one place: ``batch`` (runs :func:`simulate_batch`),
#: ``matrices`` (a batch may disperse matrix parameters such as ``plant.J``),
#: ``parallel`` (a batch's runs are spread over threads), ``python_blocks`` (runs a
#: diagram with a block that has no kernel: the compiled engine by handing it to the
#: interpreter).  The engines' names are defined once, in :mod:`ftcblocks.names`, where the
#: commands' ``--help`` reads them.
ENGINE_CAPABILITIES = names.ENGINE_CAPABILITIES
#: Engines of :func:`simulate`, the default first.
ENGINES = names.ENGINES
#: Engines of :func:`simulate_batch`, the default first.
BATCH_ENGINES = tuple(e for e, can in ENGINE_CAPABILITIES.items() if can["batch"])
#: Former engine names, accepted (with a DeprecationWarning) for one release: name → the
#: engine it runs now.
DEPRECATED_ENGINES = names.DEPRECATED_ENGINES
_BATCH = {"compiled": compiled.simulate_batch, "interpreted": interpreted.simulate_batch}


def resolve_engine(engine: str, *, batch: bool = False) -> str:
    """The engine a name runs (a deprecated name warns), or a ValueError listing the names.

    Parameters
    ----------
    engine : str
        ``'compiled'``, ``'interpreted'``, ``'control'`` (not for a batch), or the
        deprecated ``'fast'`` (runs ``'compiled'``, with a :class:`DeprecationWarning`).
    batch : bool, optional
        Whether the engine is asked to run a batch.
    """
    if engine in DEPRECATED_ENGINES:
        new = DEPRECATED_ENGINES[engine]
        warnings.warn(
            f"engine={engine!r} is deprecated: it runs engine={new!r} (the same answers; "
            "a diagram with a Python block runs with the interpreter)",
            DeprecationWarning,
            stacklevel=3,
        )
        engine = new
    allowed = BATCH_ENGINES if batch else ENGINES
    if engine not in allowed:
        what = " for a batch" if batch else ""
        raise ValueError(f"engine must be one of {allowed}{what}; got {engine!r}")
    return engine


def simulate(
    loop: ct.InterconnectedSystem,
    t_final: float | None = None,
    *,
    x0: np.ndarray | None = None,
    engine: str = "compiled",
    signals: Sequence[str] | None = None,
    return_states: bool = False,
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
    engine : {'compiled', 'interpreted', 'control'}
        ``'compiled'`` (default): the diagram compiled with numba
        (:mod:`ftcblocks.engines.compiled`; a block without a kernel makes it run with the
        interpreter, with a warning); ``'interpreted'``: the blocks' own callbacks in the
        flattener's order (:mod:`ftcblocks.engines.interpreted`); ``'control'``:
        :func:`control.input_output_response`.  Same answers, in decreasing speed.
        ``'fast'`` is a deprecated name of ``'compiled'``.
    signals : sequence of str, optional
        Outputs to record, by label (``'e[0]'``) or base name (``'e'``); all of the loop's
        outputs if omitted.  Only these are kept and returned.
    return_states : bool, optional
        Also return the states (``response.states``); by default only the outputs are
        recorded and ``response.states`` is empty (0 rows).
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
        Parameter overrides passed to python-control (keys ``'block.name'``); an unknown
        key is refused before the run (:func:`~ftcblocks.overrides.check_parameter_keys`).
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
    engine = resolve_engine(engine)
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
    check_parameter_keys(params or {}, loop, source="params")
    sampled = loop.dt not in (0, None)
    step = loop.dt if sampled else (output_step or 1e-3)
    U = 0
    if inputs is not None or loop.ninputs:
        from ..exogenous import check_inputs, drive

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
        if engine != "control":
            # The engines run closed diagrams: the inputs become table sources.
            resp = simulate(
                drive(loop, T, U),
                t_final,
                x0=x0,
                engine=engine,
                signals=signals,
                return_states=return_states,
                output_step=output_step,
                method=method,
                rtol=rtol,
                atol=atol,
                max_step=max_step,
                on_violation=on_violation,
                params=params,
            )
            return _as_response_of(loop, resp, U)
    if engine != "control":
        return single_run(
            _BATCH[engine],
            loop,
            t_final,
            x0=x0,
            signals=signals,
            return_states=return_states,
            output_step=output_step,
            method=method,
            rtol=rtol,
            atol=atol,
            max_step=max_step,
            on_violation=on_violation,
            params=params,
        )

    T = time_grid(t_final, step)
    labels = list(loop.output_labels)
    keep = record_plan(None, signals, labels).astype(int)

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
        return _select(resp, keep, labels, return_states)

    try:
        return run(T)
    except SimulationError as err:
        if on_violation == "raise":
            raise
        resp = run(times_before_failure(T, err, sampled))
        resp.violation = err
        return resp


def _select(resp, keep, labels, return_states: bool) -> ct.TimeResponseData:
    """python-control's response with only the recorded outputs (and states if asked),
    as the other engines return it."""
    time = np.asarray(resp.time)
    out = ct.TimeResponseData(
        time,
        np.atleast_2d(resp.outputs)[keep],
        resp.states if return_states else np.zeros((0, time.size)),
        resp.inputs,
        output_labels=[labels[i] for i in keep],
        state_labels=resp.state_labels if return_states else [],
        input_labels=resp.input_labels,
        sysname=resp.sysname,
        title=resp.title,
        issiso=resp.issiso,
        params=resp.params,
    )
    out.violation = None
    return out


def _as_response_of(loop, resp: ct.TimeResponseData, U: np.ndarray) -> ct.TimeResponseData:
    """The driven loop's response with the outputs and inputs of ``loop`` (the exogenous one)."""
    labels = list(resp.output_labels)
    rows = [labels.index(lab) for lab in loop.output_labels if lab in labels]
    nt = np.asarray(resp.time).size
    out = ct.TimeResponseData(
        resp.time,
        np.asarray(resp.outputs)[rows],
        resp.states,
        U[:, :nt],
        output_labels=[labels[i] for i in rows],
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
    engine : {'compiled', 'interpreted'}
        :func:`ftcblocks.engines.compiled.simulate_batch` (default; parallel over cores)
        or :func:`ftcblocks.engines.interpreted.simulate_batch` (one run after the other).
        Every parameter batches on both, matrices included.  ``'fast'`` is a deprecated
        name of ``'compiled'``.
    **options
        The engine's keyword arguments (``params_batch``, ``x0_batch``, ``n_runs``,
        ``params``, ``output_step``, ``decimate``, ``signals``, ``keep_states``,
        ``method``, ``rtol``, ``atol``, ``max_step``, ``progress``).

    Returns
    -------
    BatchResult
        Outputs (nt, ny, B), per-run errors and status.
    """
    return _BATCH[resolve_engine(engine, batch=True)](loop, t_final, **options)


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
