"""Fast, exact, batched simulation of assembled diagrams.

The diagram is flattened once (:func:`~ftcblocks.flatten.flatten`): each subsystem's
outputs are computed once per evaluation, in dependency order, by the subsystem's own
functions, over a trailing batch axis of B runs.  No equation is rewritten, so the
answers are python-control's:

- sampled-data diagrams (``dt = h``) are stepped exactly as
  :func:`control.input_output_response` steps them (outputs at tₖ, then xₖ₊₁ = f(tₖ, xₖ, uₖ));
- continuous diagrams (``dt = 0``) are integrated by the same SciPy solver class
  :func:`scipy.integrate.solve_ivp` uses, with the same tolerances, on one flat right-hand
  side over all runs' states, stepped here so that outputs are computed (and decimated) as
  the solver goes instead of storing every state.

A run that leaves the prescribed bound or diverges is stopped alone: its status says when
and where, its samples from then on are NaN, and the other runs go on.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import control as ct
import numpy as np
import pandas as pd
import scipy.integrate as integrate

from .errors import BoundViolationError, SimulationDivergedError, SimulationError
from .flatten import BatchedParams, FlatDiagram, flatten
from .overrides import check_parameter_keys, parameter_keys
from .runrules import (
    check_initial_state,
    check_on_violation,
    nonfinite_output_error,
    time_grid,
    times_before_failure,
)

__all__ = ["simulate_fast", "simulate_batch", "BatchResult", "get_flat"]

_SOLVERS = {
    name: getattr(integrate, name) for name in ("RK23", "RK45", "DOP853", "Radau", "BDF", "LSODA")
}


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


class _Runs:
    """The runs still going: their indices, their parameters, their failures."""

    def __init__(
        self, flat: FlatDiagram, batch: int, params: dict | None, params_batch: dict, single: bool
    ):
        self.flat = flat
        self.batch = batch
        self.single = single
        # One run without batched parameters: the blocks get 1-D signals, as under
        # python-control (and numpy is much faster on scalars than on (n, 1) arrays).
        self.one = single and batch == 1 and not params_batch
        self.alive = np.arange(batch)
        self._base = flat.block_params(params)
        self._batched = params_batch
        self.errors: list[SimulationError | None] = [None] * batch
        self._refresh()

    def _refresh(self):
        sliced = {k: v[..., self.alive] for k, v in self._batched.items()}
        self.params = []
        for blk, base in zip(self.flat.blocks, self._base, strict=True):
            merged = {**base, **sliced}
            if blk.columnwise and sliced:
                per_run = [
                    {**base, **{k: v[..., j] for k, v in sliced.items()}}
                    for j in range(self.alive.size)
                ]
                merged = BatchedParams(merged, per_run)
            self.params.append(merged)

    @property
    def all_alive(self) -> bool:
        """Whether no run has stopped."""
        return self.alive.size == self.batch

    def stop(self, local: int, err: SimulationError) -> int:
        """Stop the run at position ``local`` of the alive set; return its batch index."""
        run = int(self.alive[local])
        # Blocks number runs within the batch they were handed, which shrinks as runs
        # stop: the run index is data on the error, set here to the caller's numbering.
        err.run = None if self.single else run
        self.errors[run] = err
        self.alive = np.delete(self.alive, local)
        self._refresh()
        return local

    def local_of(self, err: SimulationError, nalive: int) -> int:
        """Which alive run a block's error is about (re-raise if it cannot say)."""
        if err.run is not None and 0 <= err.run < nalive:
            return int(err.run)
        if nalive == 1:
            return 0
        raise err


def _nonfinite_error(t, y, labels, local):
    col = y if y.ndim == 1 else y[:, local]
    i = int(np.argmax(~np.isfinite(col)))
    return nonfinite_output_error(t, labels[i], i, run=local if y.ndim == 2 else None)


def _evaluate(
    flat: FlatDiagram,
    runs: _Runs,
    t: float,
    x: np.ndarray,
    labels,
    *,
    update: bool,
    outputs: bool = True,
):
    """Signals (and the update) at (t, x) for the alive runs, stopping those that fail.

    ``x`` is (n, B_alive), or (n,) for a single run.  Returns (x, ylist, outputs,
    next state or derivative) restricted to the runs still alive (None when none is);
    with ``outputs=False`` only the blocks the update needs are evaluated, and the
    outputs are None.
    """
    while True:
        if x.ndim == 2 and x.shape[1] == 0:
            return x, None, None, None
        try:
            buf = flat.signals(t, x, runs.params, update_only=not outputs)
            y = None
            if outputs:
                y = flat.outputs(buf)
                finite = np.atleast_1d(np.isfinite(y).all(axis=0))
                if not finite.all():
                    raise _nonfinite_error(t, y, labels, int(np.argmin(finite)))
            nxt = flat.update(t, x, buf, runs.params) if update else None
            return x, buf, y, nxt
        except SimulationError as err:
            local = runs.local_of(err, 1 if x.ndim == 1 else x.shape[1])
            runs.stop(local, err)
            if x.ndim == 1:
                return x, None, None, None
            x = np.delete(x, local, axis=1)


def _put(dst: np.ndarray, cols, value: np.ndarray) -> None:
    if value.ndim == 1:
        dst[:, 0] = value
    else:
        dst[:, cols] = value


def _progress(total: int, progress: bool | None, desc: str):
    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit="step", leave=False)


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
            raise ValueError(f"unknown signal {s!r}; outputs are {labels}")
        keep += hit
    return np.array(sorted(set(keep)))


def _run_sampled(flat, runs, T, x0, labels, keep_out, every, keep_states, progress):
    nt = T.size
    rec_idx = np.arange(0, nt, every)
    B = runs.batch
    out = np.full((rec_idx.size, keep_out.size, B), np.nan)
    states = np.full((rec_idx.size, flat.nstates, B), np.nan) if keep_states else None
    x = np.array(x0[:, 0] if runs.one else x0, dtype=float)
    bar = _progress(nt, progress, "simulate_batch")
    tick = max(1, nt // 200)
    j = 0
    for k in range(nt):
        t = float(T[k])
        record = k % every == 0
        # Between recorded samples only the blocks feeding a state are evaluated (a
        # non-finite output is then caught at the next recorded sample or by the plant).
        x, buf, y, nxt = _evaluate(flat, runs, t, x, labels, update=True, outputs=record)
        if buf is None:
            break
        if record:
            cols = slice(None) if runs.all_alive else runs.alive
            _put(out[j], cols, y[keep_out])
            if keep_states:
                _put(states[j], cols, x)
            j += 1
        x = nxt
        if bar is not None and k % tick == 0:
            bar.update(min(tick, nt - bar.n))
    if bar is not None:
        bar.close()
    return T[rec_idx], out, states


def _run_continuous(
    flat,
    runs,
    T,
    x0,
    labels,
    keep_out,
    every,
    keep_states,
    progress,
    *,
    method,
    rtol,
    atol,
    max_step,
):
    if method not in _SOLVERS and not (
        isinstance(method, type) and issubclass(method, integrate.OdeSolver)
    ):
        raise ValueError(
            f"method must be one of {sorted(_SOLVERS)} or an OdeSolver class; got {method!r}"
        )
    solver_cls = _SOLVERS.get(method, method)
    n, B = flat.nstates, runs.batch

    def rhs(t, y):
        if runs.one:
            if runs.alive.size == 0:
                return np.zeros(n)
            _, _, _, d = _evaluate(flat, runs, t, y, labels, update=True, outputs=False)
            return np.zeros(n) if d is None else d
        X = y.reshape(n, B)
        xa = X if runs.all_alive else X[:, runs.alive]
        # Once a run has stopped, its state is frozen (zero derivative) and it is no
        # longer evaluated; the solver carries on with the others.
        _, _, _, d = _evaluate(flat, runs, t, xa, labels, update=True, outputs=False)
        dX = np.zeros((n, B))
        if d is not None:
            dX[:, runs.alive] = d
        return dX.reshape(-1)

    options = dict(rtol=rtol, atol=atol)
    if max_step is not None:
        options["max_step"] = max_step
    t_eval = T[::every]
    solver = solver_cls(
        rhs,
        float(T[0]),
        np.asarray(x0, float).reshape(-1),
        float(T[-1]),
        vectorized=False,
        **options,
    )
    out = np.full((t_eval.size, keep_out.size, B), np.nan)
    states = np.full((t_eval.size, n, B), np.nan) if keep_states else None
    bar = _progress(t_eval.size, progress, "simulate_batch")
    i_eval = 0
    status = None
    while status is None:
        message = solver.step()
        if solver.status == "finished":
            status = 0
        elif solver.status == "failed":
            if runs.one or runs.alive.size == 0:
                raise RuntimeError(f"solve_ivp failed: {message}")  # as python-control
            solver = _drop_stiffest(solver, solver_cls, rhs, runs, n, B, message, options)
            continue
        # As solve_ivp does with t_eval: the points up to the new time, from the step's
        # dense output.
        i_new = np.searchsorted(t_eval, solver.t, side="right")
        if i_new > i_eval:
            sol = solver.dense_output()
            ys = sol(t_eval[i_eval:i_new])
            for col, te in enumerate(t_eval[i_eval:i_new]):
                if runs.alive.size == 0:
                    break
                if runs.one:
                    xa = ys[:, col]
                else:
                    xa = ys[:, col].reshape(n, B)[:, runs.alive]
                xa, _, y, _ = _evaluate(flat, runs, float(te), xa, labels, update=False)
                if y is None:
                    continue
                _put(out[i_eval + col], runs.alive, y[keep_out])
                if keep_states:
                    _put(states[i_eval + col], runs.alive, xa)
            if bar is not None:
                bar.update(i_new - i_eval)
            i_eval = i_new
    if bar is not None:
        bar.close()
    return t_eval, out, states


def _drop_stiffest(solver, solver_cls, rhs, runs, n, B, message, options):
    """Stop the run the solver is stuck on and restart the solver for the others.

    A flat batch cannot say which run made the step size collapse; the run whose
    derivative is largest relative to the tolerance scale is the one forcing the tiny
    steps, so it is stopped (reported as diverged, with the solver's message).
    """
    t, y = float(solver.t), np.asarray(solver.y)
    X = y.reshape(n, B)
    d = np.asarray(rhs(t, y)).reshape(n, B)
    scale = np.abs(d) / (options["atol"] + options["rtol"] * np.abs(X))
    alive = runs.alive
    per_run = scale[:, alive].max(axis=0)
    local = int(np.argmax(per_run))
    axis = int(np.argmax(scale[:, alive[local]]))
    err = SimulationDivergedError(
        f"the solver could not continue at t = {t:.6g} s ({message}); run {local} forced "
        f"the step size to zero (largest scaled derivative, state {axis}) and was stopped",
        time=t,
        axis=axis,
        run=local,
    )
    runs.stop(local, err)
    return solver_cls(rhs, t, y, solver.t_bound, vectorized=False, **options)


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
        from .outcomes import batch_outcomes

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
            title=f"ftcblocks fast simulation, run {run}",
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


def simulate_batch(
    loop: ct.InterconnectedSystem,
    t_final: float | None = None,
    *,
    params_batch: Mapping | Sequence[Mapping] | None = None,
    x0_batch: np.ndarray | None = None,
    n_runs: int | None = None,
    params: dict | None = None,
    output_step: float | None = None,
    decimate: int = 1,
    signals: Sequence[str] | None = None,
    keep_states: bool = False,
    method: str = "RK45",
    rtol: float = 1e-6,
    atol: float = 1e-8,
    max_step: float | None = None,
    progress: bool | None = None,
    _single: bool = False,
) -> BatchResult:
    """Simulate B runs of one diagram at once (parameter sets, initial states, faults).

    Parameters
    ----------
    loop : InterconnectedSystem
        A diagram from :func:`control.interconnect` (e.g. :func:`~ftcblocks.paper.paper_loop`).
    t_final : float, optional
        Horizon [s] (the scenario's if omitted).
    params_batch : dict or sequence of dict, optional
        Per-run parameters: a dict ``key → array`` whose last axis has length B (e.g.
        ``{'fault.effectiveness': lam}`` with ``lam`` of shape (4, B)), or a list of B
        dicts of per-run overrides.  Keys must be parameters of the loop, and the blocks
        must broadcast them over the batch (vectors and scalars do; matrices such as J do
        not).
    x0_batch : ndarray, shape (nstates, B) or (nstates,), optional
        Initial states, one column per run (``loop.ftc.x0`` for every run if omitted).
    n_runs : int, optional
        B, when neither ``params_batch`` nor ``x0_batch`` sets it.
    params : dict, optional
        Overrides common to all runs (as python-control's ``params=``).
    output_step : float, optional
        Spacing of the output grid [s].  Sampled model: a whole multiple of h (default h).
        Continuous model: the grid the solver's dense output is sampled on (default 1e-3 s).
    decimate : int, optional
        Keep every ``decimate``-th sample of that grid (combined with ``output_step``).
    signals : sequence of str, optional
        Outputs to record, by label (``'e[0]'``) or base name (``'e'``); all if omitted.
    keep_states : bool, optional
        Also record the states (memory: nt × nstates × B doubles).
    method : str, optional
        SciPy solver (continuous model), as for :func:`scipy.integrate.solve_ivp`.
    rtol, atol : float, optional
        Solver tolerances (continuous model).  The error norm runs over all runs' states
        at once, so a batch takes the steps its hardest run needs.
    max_step : float, optional
        Largest solver step [s] (continuous model).
    progress : bool, optional
        Show a tqdm progress bar (default: only when stderr is a terminal).

    Returns
    -------
    BatchResult
        Outputs (nt, ny, B), per-run errors and :attr:`BatchResult.status`;
        :meth:`BatchResult.to_frame` gives one long DataFrame with a ``run`` column.

    Raises
    ------
    ValueError
        Bad shapes (x0 not (nstates, B)), disagreeing batch sizes, unknown parameter keys,
        a time grid that does not divide the horizon, or an algebraic loop.
    """
    import time as _time

    flat, T, x0, batched, B, every = prepare_batch(
        loop, t_final, x0_batch, params, params_batch, n_runs, output_step, decimate
    )
    labels = list(loop.output_labels)
    keep_out = record_plan(flat, signals, labels)
    runs = _Runs(flat, B, params, batched, single=_single)
    start = _time.perf_counter()
    if flat.sampled:
        times, out, states = _run_sampled(
            flat, runs, T, x0, labels, keep_out, every, keep_states, progress
        )
    else:
        times, out, states = _run_continuous(
            flat,
            runs,
            T,
            x0,
            labels,
            keep_out,
            every,
            keep_states,
            progress,
            method=method,
            rtol=rtol,
            atol=atol,
            max_step=max_step,
        )
    wall = _time.perf_counter() - start
    return BatchResult(
        times,
        out,
        [labels[i] for i in keep_out],
        runs.errors,
        states,
        list(loop.state_labels),
        "sampled" if flat.sampled else "continuous",
        wall,
    )


def simulate_fast(
    loop: ct.InterconnectedSystem,
    t_final: float | None = None,
    *,
    x0: np.ndarray | None = None,
    output_step: float | None = None,
    method: str = "RK45",
    rtol: float = 1e-6,
    atol: float = 1e-8,
    max_step: float | None = None,
    on_violation: str = "raise",
    params: dict | None = None,
    progress: bool | None = False,
) -> ct.TimeResponseData:
    """One run with the flattened engine; the same response as :func:`~ftcblocks.simulate`.

    Parameters
    ----------
    loop : InterconnectedSystem
        The diagram.
    t_final : float, optional
        Horizon [s] (the scenario's if omitted).
    x0 : ndarray, shape (nstates,), optional
        Initial state (``loop.ftc.x0`` if omitted).
    output_step : float, optional
        Continuous model: spacing of the returned samples [s] (default 1e-3).  Ignored
        for the sampled model, which returns every step (as :func:`~ftcblocks.simulate`).
    method : str, optional
        SciPy solver for the continuous model.
    rtol, atol : float, optional
        Solver tolerances (continuous model).
    max_step : float, optional
        Largest solver step [s] (continuous model).
    on_violation : {'raise', 'truncate'}
        On a bound violation or divergence: raise the
        :class:`~ftcblocks.errors.SimulationError`, or return the samples before it with
        the error as ``response.violation`` (the same samples as :func:`~ftcblocks.simulate`).
    params : dict, optional
        Parameter overrides (keys ``'block.name'``).
    progress : bool, optional
        Show a progress bar.

    Returns
    -------
    TimeResponseData
        Times, outputs and states with the loop's labels; ``response.violation`` is None
        or the error that truncated it.
    """
    check_on_violation(on_violation)
    if x0 is not None:
        x0 = check_initial_state(loop, x0)
    sampled = loop.dt not in (0, None)
    res = simulate_batch(
        loop,
        t_final,
        x0_batch=x0,
        params=params,
        output_step=None if sampled else output_step,
        keep_states=True,
        method=method,
        rtol=rtol,
        atol=atol,
        max_step=max_step,
        progress=progress,
        _single=True,
    )
    return batch_response(loop, res, on_violation=on_violation, params=params)


def batch_response(
    loop: ct.InterconnectedSystem,
    res: BatchResult,
    *,
    on_violation: str = "raise",
    params: dict | None = None,
) -> ct.TimeResponseData:
    """Run 0 of a one-run batch as :func:`~ftcblocks.simulate.simulate` returns it.

    Parameters
    ----------
    loop : InterconnectedSystem
        The diagram.
    res : BatchResult
        A batch of one run, states recorded.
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
    resp = ct.TimeResponseData(
        res.time[:keep],
        res.outputs[:keep, :, 0].T,
        res.states[:keep, :, 0].T,
        np.zeros((loop.ninputs, keep)),
        output_labels=list(loop.output_labels),
        state_labels=list(loop.state_labels),
        input_labels=list(loop.input_labels),
        sysname=loop.name,
        title="Input/output response for " + str(loop.name),
        issiso=loop.issiso(),
        params=params,
    )
    resp.violation = err
    return resp
