"""Benchmark of the generic sampled update (kernels.rk4_update): stages on the stack against
the same scheme with its stages allocated at every step (the former form), side by side.

Both step the paper plant's derivative kernel over the same states in one compiled loop;
their results are asserted equal (bit for bit) before they are timed.  Prints the median
time per step of each over ``--repeats`` and their ratio.

Usage::

    python benchmarks/bench_rk4.py [--steps 200000] [--repeats 7]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from ftcblocks.blocks.plant import attitude_plant, plant_derivative  # noqa: E402
from ftcblocks.kernels import OK, rk4_update  # noqa: E402


@numba.njit(inline="always")
def _rk4_allocating(derivative, t, x, u, p, xn, info, h, substeps):
    # The scheme of rk4_update with its scratch allocated at each call.
    n = x.size
    work = np.empty(5 * n)
    k1, k2, k3, k4, tmp = (work[0:n], work[n:2 * n], work[2 * n:3 * n], work[3 * n:4 * n],
                           work[4 * n:5 * n])  # fmt: skip
    for i in range(n):
        xn[i] = x[i]
    dt = h / substeps
    for s in range(substeps):
        ts = t + s * dt
        code = derivative(ts, xn, u, p, k1, info)
        if code != OK:
            return code
        for i in range(n):
            tmp[i] = xn[i] + 0.5 * dt * k1[i]
        code = derivative(ts + 0.5 * dt, tmp, u, p, k2, info)
        if code != OK:
            return code
        for i in range(n):
            tmp[i] = xn[i] + 0.5 * dt * k2[i]
        code = derivative(ts + 0.5 * dt, tmp, u, p, k3, info)
        if code != OK:
            return code
        for i in range(n):
            tmp[i] = xn[i] + dt * k3[i]
        code = derivative(ts + dt, tmp, u, p, k4, info)
        if code != OK:
            return code
        for i in range(n):
            xn[i] = xn[i] + dt / 6.0 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i])
    return OK


@numba.njit
def _run_stack(x0, u, p, h, steps, out):
    x, xn, info = x0.copy(), np.empty(x0.size), np.zeros(3)
    for k in range(steps):
        rk4_update(plant_derivative, k * h, x, u, p, xn, info, h, 1)
        x[:] = xn
    out[:] = x


@numba.njit
def _run_alloc(x0, u, p, h, steps, out):
    x, xn, info = x0.copy(), np.empty(x0.size), np.zeros(3)
    for k in range(steps):
        _rk4_allocating(plant_derivative, k * h, x, u, p, xn, info, h, 1)
        x[:] = xn
    out[:] = x


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200_000)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    block = attitude_plant(h=1e-3)
    p = block.kernel.layout.pack(block.params)
    x0 = np.array([0.3, -0.2, 0.5, 0.1, -0.4, 0.2])
    u = np.array([0.01, -0.02, 0.005, 0.03, 1e-4, -2e-4, 3e-4])
    a, b = np.empty(6), np.empty(6)
    _run_stack(x0, u, p, 1e-3, 1000, a)
    _run_alloc(x0, u, p, 1e-3, 1000, b)
    assert np.array_equal(a, b), (a, b)
    times = {"stack": [], "allocating": []}
    for _ in range(args.repeats):
        for name, fn in (("stack", _run_stack), ("allocating", _run_alloc)):
            t0 = time.perf_counter()
            fn(x0, u, p, 1e-3, args.steps, a)
            times[name].append((time.perf_counter() - t0) / args.steps)
    med = {k: statistics.median(v) for k, v in times.items()}
    for k, v in med.items():
        print(f"{k:>10}: {v * 1e9:8.1f} ns per step (median of {args.repeats})")
    print(f"allocating / stack = {med['allocating'] / med['stack']:.2f}x")


if __name__ == "__main__":
    main()
