"""What every engine shares: checked arguments, the record plan, results, solver stepping.

The engines (:mod:`~ftcblocks.engines.compiled` for diagrams of kernels,
:mod:`~ftcblocks.engines.interpreted` for diagrams with a user's Python block) differ only
in how they evaluate one step; everything around it is here, written once:

- :func:`prepare_batch`: a batch's arguments checked the same way for every engine;
- :func:`record_plan`: which outputs are recorded (only those asked for);
- :class:`BatchResult`: outputs, states if asked, per-run status;
- :func:`follow_solver`: a SciPy solver stepped to the horizon, its dense output sampled on
  the output grid as it goes (as :func:`scipy.integrate.solve_ivp` does with ``t_eval``);
- :func:`single_run` / :func:`batch_response`: one run of a batch as the
  :class:`control.TimeResponseData` that :func:`ftcblocks.simulate` returns.

A run that leaves the prescribed bound or diverges is stopped alone: its status says when
and where, its samples from then on are NaN, and the other runs go on.  The rules shared
with the python-control path (time grid, truncation, non-finite outputs) are in
:mod:`ftcblocks.runrules`.
"""

from __future__ import annotations

import difflib
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import control as ct
import numpy as np
import pandas as pd
import scipy.integrate as integrate

from ..errors import BoundViolationError, SimulationError
from ..flatten import FlatDiagram, flatten
from ..overrides import check_parameter_keys, parameter_keys
from ..runrules import check_initial_state, check_on_violation, time_grid, times_before_failure

__all__ = [
    "BatchResult",
    "batch_response",
    "follow_solver",
    "get_flat",
    "prepare_batch",
    "progress_bar",
    "record_plan",
    "run_overrides",
    "single_run",
    "solver_class",
]

_SOLVERS = {
    name: getattr(integrate, name) for name in ("RK23", "RK45", "DOP853", "Radau", "BDF", "LSODA")
}


def solver_class(method) -> type:
    """The SciPy solver class named by ``method`` (as :func:`scipy.integrate.solve_ivp`).

    Parameters
    ----------
    method : str or type
        A solver name (``'RK45'``, ...) or an :class:`scipy.integrate.OdeSolver` subclass.

    Raises
    ------
    ValueError
        For anything else.
    """
    if method in _SOLVERS:
        return _SOLVERS[method]
    if isinstance(method, type) and issubclass(method, integrate.OdeSolver):
        return method
    raise ValueError(
        f"method must be one of {sorted(_SOLVERS)} or an OdeSolver class; got {method!r}"
    )


def progress_bar(total: int, progress: bool | None, desc: str, unit: str):
    """A tqdm bar, or None (``progress`` None: only when stderr is a terminal).

    Parameters
    ----------
    total : int
        Number of units.
    progress : bool or None
        Show it.
    desc, unit : str
        Its label and unit.
    """
    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit=unit, leave=False)


def get_flat(loop: ct.InterconnectedSystem) -> FlatDiagram:
    """The loop's flattened diagram, built on first use and cached on the loop.

    Parameters
    ----------
    loop : InterconnectedSystem
        The diagram.
    """
    flat = getattr(loop, "_ftc_flat", None)
    if flat is None or flat.loop is not loop:
        flat = flatten(loop)
        loop._ftc_flat = flat
    return flat


def _status_of(err: SimulationError) -> str:
    if isinstance(err, BoundViolationError):
        return "bound_violation"
    return "diverged"


def record_plan(flat: FlatDiagram, signals, labels) -> np.ndarray:
    """Indices of the loop outputs to keep (all, or those named / with these base names).

    Parameters
    ----------
    flat : FlatDiagram
        The diagram.
    signals : str or sequence of str or None
        Output labels or base names (None: all).
    labels : list of str
        The loop's output labels.
    """
    if signals is None:
        return np.arange(len(labels))
    if isinstance(signals, str):
        signals = [signals]
    keep = []
    for s in signals:
        hit = [i for i, lab in enumerate(labels) if lab == s or lab.startswith(s + "[")]
        if not hit:
            bases = list(dict.fromkeys(lab.split("[")[0] for lab in labels))
            close = difflib.get_close_matches(s, bases + list(labels), n=3)
            hint = f" (did you mean {close}?)" if close else ""
            raise ValueError(f"unknown signal {s!r}{hint}; the outputs are {labels}")
        keep += hit
    return np.array(sorted(set(keep)))


def follow_solver(
    solver,
    t_eval: np.ndarray,
    on_points: Callable,
    on_failure: Callable,
    bar=None,
) -> None:
    """Step ``solver`` to its end; after each step, hand over the output times it passed.

    Parameters
    ----------
    solver : scipy.integrate.OdeSolver
        A solver at the first time.
    t_eval : ndarray
        The output grid.
    on_points : callable
        ``on_points(i0, ts, dense)``: the points ``t_eval[i0:i0 + len(ts)]`` and the step's
        dense output (a callable of time).
    on_failure : callable
        ``on_failure(solver, message) -> solver``: a solver to go on with, or raise.
    bar : tqdm, optional
        Advanced by the number of points.
    """
    i_eval = 0
    while True:
        message = solver.step()
        if solver.status == "failed":
            solver = on_failure(solver, message)
            continue
        i_new = int(np.searchsorted(t_eval, solver.t, side="right"))
        if i_new > i_eval:
            on_points(i_eval, np.ascontiguousarray(t_eval[i_eval:i_new]), solver.dense_output())
            if bar is not None:
                bar.update(i_new - i_eval)
            i_eval = i_new
        if solver.status == "finished":
            return


def run_overrides(params: dict | None, batched: dict, run: int) -> dict:
    """One run's parameter overrides: the common ones, then the run's batched values.

    Parameters
    ----------
    params : dict or None
        Overrides common to all runs.
    batched : dict
        Key → array with a trailing batch axis.
    run : int
        The run.
    """
    return {**(params or {}), **{k: v[..., run] for k, v in batched.items()}}


def _as_params_batch(params_batch, base: dict, known: set) -> tuple[dict, int | None]:
    if params_batch is None:
        return {}, None
    if isinstance(params_batch, Mapping):
        batched = {k: np.asarray(v, dtype=float) for k, v in params_batch.items()}
    elif isinstance(params_batch, Sequence) and not isinstance(params_batch, str):
        if not params_batch:
            raise ValueError("params_batch is an empty sequence; give one dict per run")
        keys = sorted(set().union(*(d.keys() for d in params_batch)))
        batched = {}
        for k in keys:
            if k not in known:
                continue
            vals = [np.asarray(d.get(k, base.get(k)), dtype=float) for d in params_batch]
            batched[k] = np.stack(vals, axis=-1)
    else:
        raise ValueError(
            "params_batch must be a dict of arrays with a trailing batch axis "
            f"or a sequence of dicts (one per run); got {type(params_batch)}"
        )
    unknown = sorted(set(batched) - known)
    if isinstance(params_batch, Sequence):
        unknown = sorted(set().union(*(d.keys() for d in params_batch)) - known)
    if unknown:
        raise ValueError(
            f"params_batch key(s) {unknown} are not parameters of this loop; "
            f"known keys: {sorted(known)}"
        )
    sizes = {k: v.shape[-1] if v.ndim else None for k, v in batched.items()}
    if any(s is None for s in sizes.values()):
        raise ValueError(
            f"every params_batch value needs a trailing batch axis; got shapes "
            f"{ {k: v.shape for k, v in batched.items()} }"
        )
    distinct = set(sizes.values())
    if len(distinct) > 1:
        raise ValueError(f"params_batch values disagree on the batch size B: {sizes}")
    return batched, (distinct.pop() if distinct else None)


@dataclass
class BatchResult:
    """Outputs and per-run status of :func:`simulate_batch`.

    Parameters
    ----------
    time : ndarray, shape (nt,)
        Recorded times [s].
    outputs : ndarray, shape (nt, ny, B)
        Recorded outputs; NaN from the time a run stopped.
    output_labels : list of str
        Labels of the ``ny`` recorded outputs.
    errors : list
        Per run: None, or the :class:`~ftcblocks.errors.SimulationError` that stopped it
        (``run`` set to the run's index).
    states : ndarray or None, shape (nt, nstates, B)
        Recorded states, when ``keep_states=True``.
    state_labels : list of str
        State labels of the loop.
    timebase : str
        ``'sampled'`` or ``'continuous'``.
    wall_time : float
        Wall-clock time of the simulation [s].
    """

    time: np.ndarray
    outputs: np.ndarray
    output_labels: list
    errors: list
    states: np.ndarray | None
    state_labels: list
    timebase: str
    wall_time: float = float("nan")

    @property
    def n_runs(self) -> int:
        """Number of runs B."""
        return self.outputs.shape[2]

    @property
    def ok(self) -> np.ndarray:
        """Bool mask of the runs that reached the horizon."""
        return np.array([e is None for e in self.errors])

    @property
    def status(self) -> pd.DataFrame:
        """One row per run: ``run``, ``status`` (``'ok'``, ``'bound_violation'``,
        ``'diverged'``), ``time`` and ``axis`` of the failure, ``message``."""
        rows = []
        for run, err in enumerate(self.errors):
            if err is None:
                rows.append(dict(run=run, status="ok", time=np.nan, axis=-1, message=""))
            else:
                rows.append(
                    dict(
                        run=run,
                        status=_status_of(err),
                        time=err.time,
                        axis=err.axis,
                        message=str(err),
                    )
                )
        return pd.DataFrame(rows)

    @property
    def outcome(self) -> np.ndarray:
        """Per run, its outcome class (:data:`ftcblocks.outcomes.OUTCOMES`): ``'held'``,
        ``'bound_lost'``, ``'tumbling'`` or ``'diverged'`` (see :mod:`ftcblocks.outcomes`).

        Read from the recorded ``e`` (and ``bound_lo``/``bound_hi``) samples: a batch
        recorded without ``e`` raises ValueError.
        """
        from ..outcomes import batch_outcomes

        return batch_outcomes(self.output_labels, self.outputs, self.errors)

    def output(self, label: str) -> np.ndarray:
        """One output for every run, shape (nt, B).

        Parameters
        ----------
        label : str
            Output label, e.g. ``'e[0]'``.
        """
        if label not in self.output_labels:
            raise ValueError(f"unknown output {label!r}; recorded: {self.output_labels}")
        return self.outputs[:, self.output_labels.index(label), :]

    def to_frame(self, runs: Sequence[int] | None = None) -> pd.DataFrame:
        """All runs as one long DataFrame: columns ``run``, ``time``, then the outputs.

        Parameters
        ----------
        runs : sequence of int, optional
            Runs to include (all if omitted).
        """
        runs = np.arange(self.n_runs) if runs is None else np.asarray(runs, dtype=int)
        nt = self.time.size
        data = {"run": np.repeat(runs, nt), "time": np.tile(self.time, runs.size)}
        sel = self.outputs[:, :, runs]  # (nt, ny, R)
        for i, label in enumerate(self.output_labels):
            data[label] = sel[:, i, :].T.reshape(-1)
        return pd.DataFrame(data)

    def response(self, run: int) -> ct.TimeResponseData:
        """One run as a :class:`control.TimeResponseData` (``violation`` attribute set).

        Parameters
        ----------
        run : int
            Run index.
        """
        resp = ct.TimeResponseData(
            self.time,
            self.outputs[:, :, run].T,
            None if self.states is None else self.states[:, :, run].T,
            np.zeros((0, self.time.size)),
            output_labels=list(self.output_labels),
            state_labels=list(self.state_labels),
            input_labels=[],
            issiso=False,
            title=f"ftcblocks simulation, run {run}",
        )
        resp.violation = self.errors[run]
        return resp


def prepare_batch(loop, t_final, x0_batch, params, params_batch, n_runs, output_step, decimate):
    """Check a batch's arguments: (flat, T, x0 (nstates, B), batched params, B, every).

    Shared by the engines so that every one refuses the same bad input the same way.

    Parameters
    ----------
    loop : InterconnectedSystem
        The diagram.
    t_final : float or None
        Horizon [s] (the scenario's if None).
    x0_batch : ndarray or None
        Initial states.
    params : dict or None
        Common overrides.
    params_batch : dict or sequence of dict or None
        Per-run parameters.
    n_runs : int or None
        Batch size.
    output_step : float or None
        Recorded sample spacing [s].
    decimate : int
        Keep every ``decimate``-th sample.
    """
    if not isinstance(loop, ct.InterconnectedSystem):
        raise ValueError(f"loop must be an interconnected diagram; got {type(loop).__name__}")
    flat = get_flat(loop)
    info = getattr(loop, "ftc", None)
    if t_final is None:
        if info is None or info.scenario is None:
            raise ValueError("t_final is required for a loop without a scenario")
        t_final = info.scenario.t_final
    known = parameter_keys(loop)
    check_parameter_keys(params or {}, known, source="params")
    if isinstance(params_batch, Mapping):
        check_parameter_keys(params_batch, known, source="params_batch")
    elif isinstance(params_batch, Sequence) and not isinstance(params_batch, str):
        for b, run in enumerate(params_batch):
            if isinstance(run, Mapping):
                check_parameter_keys(run, known, source=f"params_batch[{b}]")
    batched, B_params = _as_params_batch(params_batch, {**loop.params, **(params or {})}, known)
    n = loop.nstates
    if x0_batch is None:
        if info is None or info.x0 is None:
            raise ValueError("x0 is required for a loop without a default initial state")
        x0_batch = info.x0
    x0 = np.asarray(x0_batch, dtype=float)
    if x0.ndim == 1:
        if x0.shape != (n,):
            raise ValueError(f"x0 must have shape ({n},) or ({n}, B); got {x0.shape}")
        B_x = None
    elif x0.ndim == 2 and x0.shape[0] == n:
        B_x = x0.shape[1]
    else:
        raise ValueError(
            f"x0_batch must have shape ({n}, B) (states first, runs last) or ({n},); got {x0.shape}"
        )
    sizes = {
        k: v
        for k, v in (("x0_batch", B_x), ("params_batch", B_params), ("n_runs", n_runs))
        if v is not None
    }
    if len(set(sizes.values())) > 1:
        raise ValueError(f"batch sizes disagree: {sizes}")
    B = next(iter(sizes.values()), 1)
    if int(B) != B or B < 1:
        raise ValueError(f"the batch needs at least one run; got B = {B}")
    if x0.ndim == 1:
        x0 = np.repeat(x0[:, None], B, axis=1)
    sampled = flat.sampled
    step = loop.dt if sampled else 1e-3
    if not sampled and output_step is not None:
        step = output_step
    T = time_grid(t_final, step)
    every = int(decimate)
    if every < 1:
        raise ValueError(f"decimate must be an integer >= 1; got {decimate!r}")
    if sampled and output_step is not None:
        ratio = output_step / loop.dt
        whole = int(round(ratio))
        if whole < 1 or abs(whole - ratio) > 1e-9 * max(1.0, ratio):
            raise ValueError(
                f"output_step = {output_step!r} s must be a whole multiple of the "
                f"sample time {loop.dt!r} s"
            )
        every *= whole
    return flat, T, x0, batched, B, every


def batch_response(
    loop: ct.InterconnectedSystem,
    res: BatchResult,
    *,
    on_violation: str = "raise",
    params: dict | None = None,
) -> ct.TimeResponseData:
    """Run 0 of a one-run batch as :func:`~ftcblocks.simulate` returns it.

    Parameters
    ----------
    loop : InterconnectedSystem
        The diagram.
    res : BatchResult
        A batch of one run (states recorded or not).
    on_violation : {'raise', 'truncate'}
        Raise the run's error, or keep the samples before it (the truncation rule of
        :func:`~ftcblocks.runrules.times_before_failure`).
    params : dict, optional
        Recorded on the response.
    """
    sampled = res.timebase == "sampled"
    err = res.errors[0]
    keep = res.time.size
    if err is not None:
        if on_violation == "raise":
            raise err
        keep = len(times_before_failure(res.time, err, sampled))
    # States not asked for are not recorded: the response then has none (0 rows).
    if res.states is None:
        states, state_labels = np.zeros((0, keep)), []
    else:
        states, state_labels = res.states[:keep, :, 0].T, list(loop.state_labels)
    resp = ct.TimeResponseData(
        res.time[:keep],
        res.outputs[:keep, :, 0].T,
        states,
        np.zeros((loop.ninputs, keep)),
        output_labels=list(res.output_labels),
        state_labels=state_labels,
        input_labels=list(loop.input_labels),
        sysname=loop.name,
        title="Input/output response for " + str(loop.name),
        issiso=loop.issiso(),
        params=params,
    )
    resp.violation = err
    return resp


def single_run(
    run_batch: Callable,
    loop: ct.InterconnectedSystem,
    t_final: float | None = None,
    *,
    x0: np.ndarray | None = None,
    signals: Sequence[str] | None = None,
    return_states: bool = False,
    output_step: float | None = None,
    method: str = "RK45",
    rtol: float = 1e-6,
    atol: float = 1e-8,
    max_step: float | None = None,
    on_violation: str = "raise",
    params: dict | None = None,
    progress: bool | None = False,
) -> ct.TimeResponseData:
    """One run of an engine's batch function, as :func:`ftcblocks.simulate` returns it.

    Parameters
    ----------
    run_batch : callable
        The engine's ``simulate_batch``.
    loop : InterconnectedSystem
        The diagram.
    t_final : float, optional
        Horizon [s] (the scenario's if omitted).
    x0 : ndarray, shape (nstates,), optional
        Initial state (``loop.ftc.x0`` if omitted).
    signals : sequence of str, optional
        Outputs to record, by label or base name (all if omitted).
    return_states : bool, optional
        Also record the states (``response.states``; otherwise empty, 0 rows).
    output_step : float, optional
        Continuous model: spacing of the returned samples [s] (default 1e-3).  Ignored
        for the sampled model, which returns every step.
    method : str, optional
        SciPy solver for the continuous model.
    rtol, atol : float, optional
        Solver tolerances (continuous model).
    max_step : float, optional
        Largest solver step [s] (continuous model).
    on_violation : {'raise', 'truncate'}
        Raise the run's :class:`~ftcblocks.errors.SimulationError`, or return the samples
        before it with the error as ``response.violation``.
    params : dict, optional
        Parameter overrides (keys ``'block.name'``).
    progress : bool, optional
        Show a progress bar.
    """
    check_on_violation(on_violation)
    if x0 is not None:
        x0 = check_initial_state(loop, x0)
    sampled = loop.dt not in (0, None)
    res = run_batch(
        loop,
        t_final,
        x0_batch=x0,
        params=params,
        output_step=None if sampled else output_step,
        signals=signals,
        keep_states=return_states,
        method=method,
        rtol=rtol,
        atol=atol,
        max_step=max_step,
        progress=progress,
        _single=True,
    )
    return batch_response(loop, res, on_violation=on_violation, params=params)


