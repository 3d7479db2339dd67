"""The compiled engine: a whole diagram as one fused, numba-compiled step.

For a diagram whose every block declares a kernel (:mod:`ftcblocks.kernels`; state-space
subsystems get a generic one), :func:`compile_diagram` writes one step in the flattener's
evaluation order that calls the blocks' own compiled kernels on one flat signal buffer
(:mod:`~ftcblocks.engines.codegen`), caches it on disk (:mod:`~ftcblocks.engines.cache`)
and runs it: sampled diagrams step in compiled code, batches in parallel over cores (one
run per thread at a time, so results do not depend on the thread count); continuous
diagrams run a compiled right-hand side over all runs' states under SciPy's solver.  A
diagram with a block that has no kernel (a user's Python block) runs with the interpreter
(:mod:`~ftcblocks.engines.interpreted`) after one :class:`CompiledFallbackWarning`.
"""

from __future__ import annotations

import os
import sys
import time
import warnings
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor

import control as ct
import numpy as np

from ..errors import SimulationDivergedError, SimulationError
from ..kernels import DIVERGED, INFO_SIZE
from ..runrules import nonfinite_output_error
from . import interpreted
from .cache import load_source
from .codegen import DiagramPlan, generate_source, kernel_modules, missing_kernels, plan_diagram
from .core import (
    BatchResult,
    follow_solver,
    get_flat,
    prepare_batch,
    progress_bar,
    record_plan,
    single_run,
    solver_class,
)

__all__ = [
    "CompiledFallbackWarning",
    "CompiledDiagram",
    "compile_diagram",
    "compilable",
    "simulate_batch",
    "simulate_compiled",
]

#: Environment variable setting the default number of threads of a batch.
THREADS_ENV = "FTCBLOCKS_THREADS"
# Where a failure was found, besides a block index: the engine's non-finite output check,
# and the solver giving up on a run.
_WHERE_OUTPUT, _WHERE_SOLVER = -1, -2


class CompiledFallbackWarning(UserWarning):
    """A diagram has a block without a kernel: it runs with the interpreter instead."""


class CompiledDiagram:
    """A diagram compiled to one fused step (see :mod:`ftcblocks.engines.compiled`).

    The generated module is loaded (from the disk cache, or compiled) on first use of
    :attr:`module`, so that parameters are packed and checked before anything compiles.

    Parameters
    ----------
    loop : InterconnectedSystem
        The diagram.
    plan : DiagramPlan
        Its layout.
    """

    def __reduce__(self):
        # A cache on the loop (its generated module does not pickle): a pickled loop drops
        # it, and it is made again (from the disk cache) on first use.
        return (_no_cache, ())

    def __init__(self, loop, plan: DiagramPlan):
        self.loop = loop
        self.flat = get_flat(loop)
        self.plan = plan
        self.source = generate_source(plan)
        self._module = None

    @property
    def module(self):
        """The generated module (loaded on first use)."""
        if self._module is None:
            self._module = load_source(self.source, kernel_modules(self.plan))
        return self._module

    def pack(self, params: dict | None, batched: dict, n_runs: int) -> np.ndarray:
        """Every run's parameter vector, (B, nparams): each block's layout packed.

        Parameters
        ----------
        params : dict or None
            Overrides common to all runs.
        batched : dict
            Key → array with a trailing batch axis (from
            :func:`~ftcblocks.engines.core.prepare_batch`).
        n_runs : int
            B.

        Raises
        ------
        ValueError
            A bad value (the block's own check, as on the python-control path), naming the
            run when it is one run's value.
        """
        P = np.empty((n_runs, max(self.plan.nparams, 1)))
        for bp, base in zip(self.plan.blocks, self.flat.block_params(params), strict=True):
            layout = bp.kernel.layout
            lo, hi = bp.params
            if hi == lo:
                continue
            mine = [k for k in layout.keys if k in batched]
            if not mine:
                P[:, lo:hi] = layout.pack(base)
                continue
            for b in range(n_runs):
                values = {**base, **{k: batched[k][..., b] for k in mine}}
                try:
                    P[b, lo:hi] = layout.pack(values)
                except ValueError as err:
                    raise ValueError(f"params_batch run {b}: {err}") from None
        return P

    def error(self, code: int, t: float, info: np.ndarray, where: int, run, labels):
        """The exception for a run's status (made here, in Python, from the numbers).

        Parameters
        ----------
        code : int
            Status code.
        t : float
            Time [s].
        info : ndarray
            Index, value, edge.
        where : int
            Block index, or -1 for the non-finite output check.
        run : int or None
            Run index (None for a single run).
        labels : list of str
            Diagram output labels.
        """
        if where == _WHERE_OUTPUT:
            i = int(info[0])
            return nonfinite_output_error(t, labels[i], i, run=run)
        return self.plan.blocks[where].kernel.error(code, t, info, run=run)


def _no_cache():
    return None


def compilable(loop: ct.InterconnectedSystem) -> dict[str, str]:
    """Blocks of ``loop`` the compiled engine cannot run, with the reason (empty: none).

    Parameters
    ----------
    loop : InterconnectedSystem
        The diagram.
    """
    return missing_kernels(get_flat(loop))


def compile_diagram(loop: ct.InterconnectedSystem) -> CompiledDiagram:
    """The fused step of a diagram, generated once per loop object (loaded on first use).

    Parameters
    ----------
    loop : InterconnectedSystem
        A diagram whose every block has a kernel (:func:`compilable` is empty).

    Raises
    ------
    ValueError
        If a block has no kernel (the message names it).
    """
    cd = getattr(loop, "_ftc_compiled", None)
    if cd is not None and cd.loop is loop:
        return cd
    cd = CompiledDiagram(loop, plan_diagram(get_flat(loop)))
    loop._ftc_compiled = cd
    return cd


def default_threads() -> int:
    """Threads a batch uses by default: ``$FTCBLOCKS_THREADS``, else the CPU count."""
    env = os.environ.get(THREADS_ENV)
    if env:
        try:
            value = int(env)
        except ValueError:
            value = 0
        if value < 1:
            raise ValueError(f"{THREADS_ENV} must be a whole number >= 1; got {env!r}")
        return value
    return os.cpu_count() or 1


class _Runner:
    """Calls a compiled function on chunks of runs, from a pool of threads.

    The compiled functions release the GIL (``nogil``) and each run is stepped alone by
    one thread, so the results do not depend on how many threads there are.
    """

    def __init__(self, n_runs: int, threads: int | None):
        threads = default_threads() if threads is None else threads
        if isinstance(threads, bool) or int(threads) != threads or threads < 1:
            raise ValueError(f"threads must be a whole number >= 1; got {threads!r}")
        self.threads = int(min(threads, n_runs))
        self.pool = ThreadPoolExecutor(self.threads) if self.threads > 1 else None

    def chunks(self, runs: np.ndarray, per_thread: int = 1) -> list[np.ndarray]:
        if self.pool is None:
            return [runs]
        parts = min(runs.size, self.threads * per_thread)
        return [c for c in np.array_split(runs, parts) if c.size]

    def map(self, call, runs: np.ndarray, per_thread: int = 1) -> None:
        chunks = self.chunks(runs, per_thread)
        if self.pool is None or len(chunks) == 1:
            for c in chunks:
                call(c)
            return
        for _ in self.pool.map(call, chunks):
            pass

    def close(self):
        if self.pool is not None:
            self.pool.shutdown()


class _Status:
    """Per-run status arrays the compiled code fills."""

    def __init__(self, n_runs: int):
        self.code = np.zeros(n_runs, np.int64)
        self.time = np.full(n_runs, np.nan)
        self.info = np.zeros((n_runs, INFO_SIZE))
        self.where = np.zeros(n_runs, np.int64)
        self.alive = np.ones(n_runs, np.uint8)
        self.python: dict[int, SimulationError] = {}

    @property
    def arrays(self):
        return self.code, self.time, self.info, self.where

    def errors(self, cd: CompiledDiagram, labels, single: bool) -> list:
        out = []
        for r in range(self.code.size):
            if r in self.python:
                err = self.python[r]
            elif self.code[r] == 0:
                err = None
            else:
                run = None if single else r
                err = cd.error(
                    int(self.code[r]),
                    float(self.time[r]),
                    self.info[r],
                    int(self.where[r]),
                    run,
                    labels,
                )
            out.append(err)
        return out


def _run_sampled(cd, P, T, X0, keep, every, keep_states, status, progress, runner):
    nrec = (T.size + every - 1) // every
    B = X0.shape[0]
    # Every sample is written by the run (NaN from a failure on), so no pre-fill: for one
    # run of the paper's loop the states alone are ~20 MB, touched twice by a fill.
    out = np.empty((nrec, keep.size, B))
    states = np.empty((nrec, cd.plan.nstates, B) if keep_states else (0, 0, 0))
    run = cd.module.run_sampled
    bar = progress_bar(B, progress, "simulate_batch", "run")
    # Blocks of runs only to move the progress bar: runs are independent.
    block = B if bar is None else max(1, -(-B // 20))
    for start in range(0, B, block):
        runs = np.arange(start, min(B, start + block), dtype=np.int64)
        runner.map(
            lambda c: run(T, X0, P, int(every), keep, out, states, c, *status.arrays),
            runs,
            per_thread=4,  # runs that stop early leave work for the others
        )
        if bar is not None:
            bar.update(runs.size)
    if bar is not None:
        bar.close()
    return T[::every], out, (states if keep_states else None)


def _run_continuous(
    cd, P, T, X0, keep, every, keep_states, status, progress, runner, options, method
):
    solver_cls = solver_class(method)
    mod = cd.module
    B, n = X0.shape
    alive = status.alive
    everyone = np.arange(B, dtype=np.int64)

    def rhs(t, y):
        y = np.ascontiguousarray(y, dtype=float)
        dy = np.empty(n * B)
        t = float(t)
        runner.map(lambda c: mod.rhs_batch(t, y, P, alive, dy, c, *status.arrays), everyone)
        return dy

    def on_points(i0, ts, dense):
        Ys = np.ascontiguousarray(dense(ts).T)
        args = (ts, Ys, P, alive, keep, out, i0, states)
        runner.map(lambda c: mod.outputs_at(*args, c, *status.arrays), everyone)

    def on_failure(solver, message):
        if B == 1 or not alive.any():
            raise RuntimeError(f"solve_ivp failed: {message}")  # as python-control
        return _drop_stiffest(solver, solver_cls, rhs, status, n, message, options)

    t_eval = T[::every]
    out = np.full((t_eval.size, keep.size, B), np.nan)
    states = np.full((t_eval.size, n, B) if keep_states else (0, 0, 0), np.nan)
    solver = solver_cls(rhs, float(T[0]), X0.reshape(-1).copy(), float(T[-1]), **options)
    bar = progress_bar(t_eval.size, progress, "simulate_batch", "sample")
    follow_solver(solver, t_eval, on_points, on_failure, bar)
    if bar is not None:
        bar.close()
    return t_eval, out, (states if keep_states else None)


def _drop_stiffest(solver, solver_cls, rhs, status, n, message, options):
    """Stop the run the solver is stuck on and restart the solver for the others.

    A flat batch cannot say which run made the step size collapse; the run whose
    derivative is largest relative to the tolerance scale is the one forcing the tiny
    steps, so it is stopped (reported as diverged, with the solver's message).
    """
    t, y = float(solver.t), np.asarray(solver.y)
    X = y.reshape(-1, n)
    d = np.asarray(rhs(t, y)).reshape(-1, n)
    scale = np.abs(d) / (options["atol"] + options["rtol"] * np.abs(X))
    alive = np.flatnonzero(status.alive)
    r = int(alive[np.argmax(scale[alive].max(axis=1))])
    axis = int(np.argmax(scale[r]))
    status.alive[r] = 0
    status.code[r] = DIVERGED
    status.time[r] = t
    status.where[r] = _WHERE_SOLVER
    status.python[r] = SimulationDivergedError(
        f"the solver could not continue at t = {t:.6g} s ({message}); this run forced the "
        f"step size to zero (largest scaled derivative, state {axis}) and was stopped",
        time=t,
        axis=axis,
        run=r,
    )
    return solver_cls(rhs, t, y, solver.t_bound, **options)


_PACKAGE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _caller_level() -> int:
    """``stacklevel`` of the first frame outside ftcblocks (the user's call)."""
    frame, level = sys._getframe(1), 1
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(_PACKAGE_DIR):
        frame, level = frame.f_back, level + 1
    return level


def _fallback(loop, missing: dict[str, str]) -> None:
    detail = "; ".join(f"{name}: {why}" for name, why in missing.items())
    warnings.warn(
        f"engine='compiled': {detail}. Running this diagram with the interpreter "
        "(same answers, slower); give the block a kernel (ftcblocks.kernels) to compile it.",
        CompiledFallbackWarning,
        stacklevel=_caller_level(),
    )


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
    threads: int | None = None,
    _single: bool = False,
) -> BatchResult:
    """Simulate B runs of one diagram with the compiled engine (parallel over cores).

    Every parameter batches, matrices included (``'plant.J'`` of shape (3, m, B)): each
    run's values are packed into its own parameter vector.  A diagram with a block that
    has no kernel runs with the interpreter
    (:func:`ftcblocks.engines.interpreted.simulate_batch`), after one
    :class:`CompiledFallbackWarning`.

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
        Outputs to record, by label or base name (all if omitted): with a coarse
        ``output_step`` this keeps only what summary metrics need.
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
    threads : int, optional
        Threads the runs are spread over (default ``$FTCBLOCKS_THREADS``, else the CPU
        count).  Each run is stepped by one thread, so results do not depend on it.

    Returns
    -------
    BatchResult
        Outputs (nt, ny, B), per-run errors and status.

    Raises
    ------
    ValueError
        Bad shapes, sizes, keys or parameter values, before anything is compiled or run.
    """
    missing = compilable(loop) if isinstance(loop, ct.InterconnectedSystem) else {}
    if missing:
        _fallback(loop, missing)
        return interpreted.simulate_batch(
            loop,
            t_final,
            params_batch=params_batch,
            x0_batch=x0_batch,
            n_runs=n_runs,
            params=params,
            output_step=output_step,
            decimate=decimate,
            signals=signals,
            keep_states=keep_states,
            method=method,
            rtol=rtol,
            atol=atol,
            max_step=max_step,
            progress=progress,
            _single=_single,
        )
    flat, T, x0, batched, B, every = prepare_batch(
        loop, t_final, x0_batch, params, params_batch, n_runs, output_step, decimate
    )
    labels = list(loop.output_labels)
    keep = np.ascontiguousarray(record_plan(flat, signals, labels), dtype=np.int64)
    cd = compile_diagram(loop)
    P = cd.pack(params, batched, B)  # every value checked before any compiled code runs
    X0 = np.ascontiguousarray(x0.T, dtype=float)
    status = _Status(B)
    runner = _Runner(B, threads)
    _ = cd.module  # load (or compile) before the clock starts
    start = time.perf_counter()
    try:
        if flat.sampled:
            times, out, states = _run_sampled(
                cd, P, T, X0, keep, every, keep_states, status, progress, runner
            )
        else:
            options = dict(rtol=rtol, atol=atol)
            if max_step is not None:
                options["max_step"] = max_step
            times, out, states = _run_continuous(
                cd, P, T, X0, keep, every, keep_states, status, progress, runner, options, method
            )
    finally:
        runner.close()
    wall = time.perf_counter() - start
    return BatchResult(
        times,
        out,
        [labels[i] for i in keep],
        status.errors(cd, labels, _single),
        states,
        list(loop.state_labels),
        "sampled" if flat.sampled else "continuous",
        wall,
    )


def simulate_compiled(
    loop: ct.InterconnectedSystem, t_final: float | None = None, **options
) -> ct.TimeResponseData:
    """One run with the compiled engine: ``ftcblocks.simulate(loop, t_final, **options)``.

    Parameters
    ----------
    loop : InterconnectedSystem
        The diagram.
    t_final : float, optional
        Horizon [s] (the scenario's if omitted).
    **options
        The keyword arguments of :func:`ftcblocks.simulate` but ``engine``.
    """
    return single_run(simulate_batch, loop, t_final, **options)
