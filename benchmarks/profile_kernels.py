"""Where a compiled sampled run of the paper's loop spends its time.

Prints, side by side in one process (minimum over ``--repeats``, the machine being shared):

1. each block's kernel timed alone: ``--calls`` calls in a compiled loop on the inputs the
   diagram gives it at t = 1 s (so the controller takes its full path, not the bound-lost exit);
2. one 20 s run: the limit (tests/oracles/limit.py), the generated run loop alone (without and
   with recording every state), and the whole :func:`ftcblocks.simulate` call, which also
   allocates the records and builds the response.

The gap between (1)'s sum and the run loop is the fused step's own work (gathers, output
checks, the reference counting of the views it passes); the gap between the run loop and
``simulate`` is recording and packaging.

Usage::

    python benchmarks/profile_kernels.py
    python benchmarks/profile_kernels.py --repeats 9 --t-final 20
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numba
import numpy as np

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE.parent), str(HERE.parent / "tests" / "oracles")]

from limit import simulate_limit  # noqa: E402

from ftcblocks.engines.api import simulate  # noqa: E402
from ftcblocks.engines.compiled import compile_diagram  # noqa: E402
from ftcblocks.paper import paper_loop  # noqa: E402


@numba.njit(nogil=True)
def _call_many(fn, n, t, x, u, p, out, info):
    total = 0
    for k in range(n):
        total += fn(t + k * 1e-9, x, u, p, out, info)
    return total


def _best(fn, repeats):
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def kernel_times(loop, calls: int, repeats: int) -> list[tuple[str, str, float]]:
    """(block, kernel name, seconds for ``calls`` calls) of every kernel of ``loop``."""
    cd = compile_diagram(loop)
    resp = simulate(loop, 1.0)
    x = np.ascontiguousarray(resp.states[:, -1])
    t = float(resp.time[-1])
    P = cd.pack(None, {}, 1)[0]
    buf, info, where = np.zeros(cd.plan.nbuf), np.zeros(3), np.zeros(1, np.int64)
    if cd.module.outputs_pass(t, x, P, buf, info, where) != 0:
        raise RuntimeError("the loop failed at t = 1 s; no representative inputs")
    rows = []
    for bp in cd.plan.blocks:
        kern = bp.kernel
        xs = x[bp.states[0] : bp.states[1]].copy()
        u = buf[bp.inputs[0] : bp.inputs[1]].copy()
        p = P[bp.params[0] : bp.params[1]].copy()
        for fn, size in ((kern.output, kern.noutputs), (kern.state_function, kern.nstates)):
            if fn is None or size == 0:
                continue
            out = np.empty(size)
            args = (t, xs, u, p, out, info)
            _call_many(fn, 10, *args)
            secs = _best(lambda fn=fn, args=args: _call_many(fn, calls, *args), repeats)
            rows.append((kern.name, fn.__name__, secs))
    return rows


def run_times(loop, t_final: float, repeats: int) -> dict:
    """Seconds of one run: the limit, the generated loop (no states / all states), simulate."""
    cd = compile_diagram(loop)
    mod = cd.module
    P = cd.pack(None, {}, 1)
    X0 = np.asarray(loop.ftc.x0, float)[None, :].copy()
    T = np.arange(int(round(t_final / 1e-3)) + 1) * 1e-3
    keep = np.arange(len(cd.plan.outputs), dtype=np.int64)

    def run(keep_states):
        out = np.full((T.size, keep.size, 1), np.nan)
        shape = (T.size, cd.plan.nstates, 1) if keep_states else (0, 0, 0)
        states = np.full(shape, np.nan)
        status = (np.zeros(1, np.int64), np.zeros(1), np.zeros((1, 3)), np.zeros(1, np.int64))
        mod.run_sampled(T, X0, P, 1, keep, out, states, np.zeros(1, np.int64), *status)

    run(False)
    simulate(loop, 0.01)
    simulate_limit(0.01)
    return {
        "limit": _best(lambda: simulate_limit(t_final, keep_states=True), repeats),
        "run loop, no states": _best(lambda: run(False), repeats),
        f"run loop, all {cd.plan.nstates} states": _best(lambda: run(True), repeats),
        "simulate()": _best(lambda: simulate(loop, t_final), repeats),
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=20000, help="calls per kernel timing")
    parser.add_argument("--repeats", type=int, default=7, help="repeats (minimum taken)")
    parser.add_argument("--t-final", type=float, default=20.0, help="horizon of the run [s]")
    args = parser.parse_args(argv)
    loop = paper_loop()
    rows = kernel_times(loop, args.calls, args.repeats)
    print(f"each kernel alone, {args.calls} calls (min of {args.repeats}):")
    for block, name, secs in rows:
        print(f"  {block:12s} {name:32s} {secs * 1e3:8.2f} ms")
    print(f"  {'sum':45s} {sum(r[2] for r in rows) * 1e3:8.2f} ms")
    times = run_times(loop, args.t_final, args.repeats)
    print(f"one {args.t_final:g} s run at h = 1e-3 (min of {args.repeats}):")
    for label, secs in times.items():
        ratio = secs / times["limit"]
        print(f"  {label:45s} {secs * 1e3:8.2f} ms  {ratio:5.2f} x the limit")


if __name__ == "__main__":
    main()
