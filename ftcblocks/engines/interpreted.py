"""The interpreter: a diagram with a user's Python block, one run at a time.

A block without a kernel (a plain :func:`control.nlsys` with Python callbacks) cannot be
compiled; such a diagram is evaluated here, in the flattener's order
(:func:`~ftcblocks.flatten.flatten`), each block by its own python-control callbacks, so
the answers are python-control's:

- sampled-data diagrams (``dt = h``) are stepped as :func:`control.input_output_response`
  steps them (outputs at tₖ, then xₖ₊₁ = f(tₖ, xₖ, uₖ));
- continuous diagrams (``dt = 0``) are integrated by the SciPy solver class
  :func:`scipy.integrate.solve_ivp` uses, with the same tolerances, the outputs computed
  on the output grid as the solver goes.

A batch is its runs one after the other (each with its own parameter values, matrices
included); the compiled engine (:mod:`~ftcblocks.engines.compiled`) is the one that runs
batches in parallel.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence

import control as ct
import numpy as np

from ..errors import SimulationDivergedError, SimulationError
from ..runrules import nonfinite_output_error
from .core import (
    BatchResult,
    follow_solver,
    prepare_batch,
    progress_bar,
    record_plan,
    run_overrides,
    solver_class,
)

__all__ = ["simulate_batch"]


class _Run:
    """One run's evaluation: the flattened diagram with this run's block parameters."""

    def __init__(self, flat, overrides: dict, labels):
        self.flat = flat
        self.params = flat.block_params(overrides)
        self.labels = labels

    def outputs(self, t: float, x: np.ndarray) -> np.ndarray:
        y = self.flat.outputs(self.flat.signals(t, x, self.params))
        if not np.isfinite(y).all():
            i = int(np.argmax(~np.isfinite(y)))
            raise nonfinite_output_error(t, self.labels[i], i)
        return y

    def step(self, t: float, x: np.ndarray, *, record: bool):
        """(outputs or None, next state or derivative) at (t, x)."""
        flat = self.flat
        # Between recorded samples only the blocks feeding a state are evaluated (a
        # non-finite output is then caught at the next recorded sample or by the plant).
        buf = flat.signals(t, x, self.params, update_only=not record)
        y = None
        if record:
            y = flat.outputs(buf)
            if not np.isfinite(y).all():
                i = int(np.argmax(~np.isfinite(y)))
                raise nonfinite_output_error(t, self.labels[i], i)
        return y, flat.update(t, x, buf, self.params)


def _run_sampled(run: _Run, T, x0, keep, every, out, states, bar):
    x = np.array(x0, dtype=float)
    j = 0
    for k in range(T.size):
        t = float(T[k])
        record = k % every == 0
        y, nxt = run.step(t, x, record=record)
        if record:
            out[j] = y[keep]
            if states is not None:
                states[j] = x
            j += 1
            if bar is not None:
                bar.update(1)
        x = nxt


def _run_continuous(run: _Run, T, x0, keep, every, out, states, bar, solver_cls, options, single):
    def rhs(t, y):
        return run.step(float(t), y, record=False)[1]

    def on_points(i0, ts, dense):
        xs = dense(ts)
        for c, te in enumerate(ts):
            out[i0 + c] = run.outputs(float(te), xs[:, c])[keep]
            if states is not None:
                states[i0 + c] = xs[:, c]

    def on_failure(solver, message):
        if single:
            raise RuntimeError(f"solve_ivp failed: {message}")  # as python-control
        # In a batch the others go on: this run stops, as the compiled engine stops the
        # run that forces the step size to zero.
        t = float(solver.t)
        raise SimulationDivergedError(
            f"the solver could not continue at t = {t:.6g} s ({message}); the run was stopped",
            time=t,
            axis=-1,
        )

    solver = solver_cls(rhs, float(T[0]), np.array(x0, dtype=float), float(T[-1]), **options)
    follow_solver(solver, T[::every], on_points, on_failure, bar)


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
    """Simulate B runs of a diagram with the interpreter, one run after the other.

    The same arguments and result as :func:`ftcblocks.engines.compiled.simulate_batch`
    (without ``threads``); every parameter batches, matrices included.

    Parameters
    ----------
    loop : InterconnectedSystem
        The diagram.
    t_final : float, optional
        Horizon [s] (the scenario's if omitted).
    params_batch : dict or sequence of dict, optional
        Per-run parameters (a trailing batch axis, or one dict per run).
    x0_batch : ndarray, shape (nstates, B) or (nstates,), optional
        Initial states.
    n_runs : int, optional
        B, when nothing else sets it.
    params : dict, optional
        Overrides common to all runs.
    output_step : float, optional
        Spacing of the recorded samples [s] (sampled: a whole multiple of h).
    decimate : int, optional
        Keep every ``decimate``-th sample of that grid.
    signals : sequence of str, optional
        Outputs to record, by label or base name (all if omitted).
    keep_states : bool, optional
        Also record the states.
    method : str, optional
        SciPy solver (continuous model).
    rtol, atol : float, optional
        Solver tolerances (continuous model).
    max_step : float, optional
        Largest solver step [s] (continuous model).
    progress : bool, optional
        Show a tqdm progress bar (default: only when stderr is a terminal).

    Returns
    -------
    BatchResult
        Outputs (nt, ny, B), per-run errors and status.
    """
    flat, T, x0, batched, B, every = prepare_batch(
        loop, t_final, x0_batch, params, params_batch, n_runs, output_step, decimate
    )
    labels = list(loop.output_labels)
    keep = record_plan(flat, signals, labels).astype(int)
    options = dict(rtol=rtol, atol=atol)
    if max_step is not None:
        options["max_step"] = max_step
    solver_cls = None if flat.sampled else solver_class(method)
    times = T[::every]
    out = np.full((times.size, keep.size, B), np.nan)
    states = np.full((times.size, flat.nstates, B), np.nan) if keep_states else None
    errors: list[SimulationError | None] = [None] * B
    bar = progress_bar(B * times.size, progress, "simulate_batch", "sample")
    start = time.perf_counter()
    for b in range(B):
        run = _Run(flat, run_overrides(params, batched, b), labels)
        # Per-run views: a run writes its own column only.
        out_b = out[:, :, b]
        states_b = None if states is None else states[:, :, b]
        try:
            if flat.sampled:
                _run_sampled(run, T, x0[:, b], keep, every, out_b, states_b, bar)
            else:
                _run_continuous(
                    run, T, x0[:, b], keep, every, out_b, states_b, bar, solver_cls, options,
                    _single,
                )  # fmt: skip
        except SimulationError as err:
            err.run = None if _single else b
            errors[b] = err
            # Samples from the failure on stay NaN: a step that raised wrote nothing.
    wall = time.perf_counter() - start
    if bar is not None:
        bar.close()
    return BatchResult(
        times,
        out,
        [labels[i] for i in keep],
        errors,
        states,
        list(loop.state_labels),
        "sampled" if flat.sampled else "continuous",
        wall,
    )

