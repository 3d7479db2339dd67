"""Benchmark of fault campaigns on the paper's loop (analysis/campaigns/paper_faults.toml).

Prints, measured in one run:

1. per-run wall time of the paper campaign in this process (``--runs`` runs per variant,
   the file's chunk size and 20 s horizon), and the estimate for ``--target`` runs per
   variant on one core;
2. the same small campaign on a Dask LocalCluster with 1 and 2 worker processes: wall
   times (medians of ``--repeats``) and the speed-up 2 vs 1;
3. the process's peak memory.

Usage::

    PYTHONPATH=. python benchmarks/bench_campaigns.py        # 100 runs/variant, scaling on 50
    PYTHONPATH=. python benchmarks/bench_campaigns.py --runs 50 --scaling-runs 50 --t-final 5

The machine may be shared: read the medians, and rerun when in doubt.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import tempfile
import time
from pathlib import Path

from ftcblocks.campaigns import load_campaign, run_campaign

CONFIG = Path(__file__).resolve().parents[1] / "analysis" / "campaigns" / "paper_faults.toml"


def _timed(campaign, *, cpu: list | None = None, **kw) -> float:
    with tempfile.TemporaryDirectory() as out:
        start, cpu0 = time.perf_counter(), time.process_time()
        run_campaign(campaign, out, progress=False, **kw)
        if cpu is not None:
            cpu.append(time.process_time() - cpu0)
        return time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100, help="runs per variant, part 1")
    ap.add_argument(
        "--scaling-runs", type=int, default=50, help="runs per variant, part 2 (0: skip it)"
    )
    ap.add_argument("--t-final", type=float, default=None, help="horizon [s] (file's: 20)")
    ap.add_argument("--chunk-size", type=int, default=None, help="runs per chunk")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--target", type=int, default=10000, help="runs per variant to estimate")
    args = ap.parse_args()
    camp = load_campaign(CONFIG)
    changes = {}
    if args.t_final is not None:
        changes["t_final"] = args.t_final
        changes["metrics"] = camp.metrics.__class__(
            None, camp.metrics.tracking_tol, camp.metrics.observer_rho
        )
    if args.chunk_size is not None:
        changes["chunk_size"] = args.chunk_size
    camp = camp.with_(**changes)
    nv = len(camp.variants)

    one = camp.with_(runs=args.runs)
    cpu: list = []
    wall = _timed(one, cpu=cpu)
    n = args.runs * nv
    per_run, cpu_run = wall / n, cpu[0] / n
    print(
        f"1. in-process, {n} runs ({nv} variants, T = {camp.t_final:g} s, chunks of "
        f"{camp.chunk_size}): wall {wall:.1f} s = {per_run * 1e3:.0f} ms per run; "
        f"CPU {cpu[0]:.1f} s = {cpu_run * 1e3:.0f} ms per run"
    )
    est = cpu_run * args.target * nv
    print(
        f"   estimate for {args.target} runs x {nv} variants on one free core (CPU time): "
        f"{est / 60:.0f} min"
    )

    if args.scaling_runs < 1:
        return
    small = camp.with_(runs=args.scaling_runs, chunk_size=max(1, args.scaling_runs // 2))
    times = {}
    for workers in (1, 2):
        times[workers] = statistics.median(
            _timed(small, scheduler="dask", workers=workers) for _ in range(args.repeats)
        )
    n = args.scaling_runs * nv
    print(
        f"2. Dask LocalCluster, {n} runs in chunks of {small.chunk_size}: "
        f"1 worker {times[1]:.1f} s | 2 workers {times[2]:.1f} s | "
        f"speed-up {times[1] / times[2]:.2f}x (cluster start-up included)"
    )
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"3. peak memory of this process: {peak:.0f} MiB (workers not included)")


if __name__ == "__main__":
    main()
