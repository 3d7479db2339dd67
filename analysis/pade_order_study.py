"""Accuracy of the continuous (Padé) observer against the exact-delay sampled one.

Runs :func:`ftcblocks.benches.observer_bench` (paper's ILO, paper's disturbance, f ≡ 0) in the
sampled-data model at two steps h and in the continuous model at Padé orders 1..10, and
prints the relative RMS difference of d̂ over [0, t_final] and the wall time of each
continuous run.  This is the study behind ``DEFAULT_PADE_ORDER``.

Usage: ``python analysis/pade_order_study.py [--t-final 3] [--out results/pade]``
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import control as ct
import numpy as np
import pandas as pd

from ftcblocks.benches import observer_bench, observer_bench_initial_state
from ftcblocks.engines.api import time_grid


def pade_accuracy(
    t_final: float = 3.0,
    *,
    orders=(1, 2, 3, 4, 5, 6, 8, 10),
    steps=(1e-3, 2.5e-4),
    rtol: float = 1e-8,
    atol: float = 1e-10,
) -> pd.DataFrame:
    """Relative RMS difference of the Padé observer's d̂ from the sampled observer's.

    Parameters
    ----------
    t_final : float
        Horizon [s].
    orders : sequence of int
        Padé orders.
    steps : sequence of float
        Steps h [s] of the sampled references.
    rtol, atol : float
        solve_ivp tolerances for the continuous runs (RK45).
    """
    grid = time_grid(t_final, 1e-3)
    refs = {}
    for h in steps:
        bench = observer_bench(timebase="sampled", h=h)
        th = time_grid(t_final, h)
        resp = ct.input_output_response(bench, th, 0, observer_bench_initial_state(bench))
        refs[h] = np.array([np.interp(grid, th, resp.outputs[3 + i]) for i in range(3)])
    rows = []
    for n in orders:
        bench = observer_bench(timebase="continuous", pade_order=n)
        start = time.perf_counter()
        resp = ct.input_output_response(
            bench,
            grid,
            0,
            observer_bench_initial_state(bench),
            solve_ivp_method="RK45",
            solve_ivp_kwargs=dict(rtol=rtol, atol=atol),
        )
        wall = time.perf_counter() - start
        dhat = resp.outputs[3:6]
        scale = np.sqrt(np.mean(dhat**2))
        row = {"pade_order": n, "wall_time_s": wall}
        for h, ref in refs.items():
            row[f"rel_rms_diff_h={h:g}"] = float(np.sqrt(np.mean((dhat - ref) ** 2)) / scale)
        rows.append(row)
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    """Command-line entry: print and save the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--t-final", type=float, default=3.0)
    parser.add_argument("--out", default="results/pade")
    args = parser.parse_args(argv)
    table = pade_accuracy(args.t_final)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    table.to_csv(out / "pade_accuracy.csv", index=False)
    print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
