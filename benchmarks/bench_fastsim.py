"""Benchmark of the fast engine against python-control on the paper's loop.

Prints, side by side and measured in one run (medians of ``--repeats``):

1. sampled-data model, h = 1e-3: :func:`control.input_output_response` vs
   :func:`ftcblocks.fastsim.simulate_fast` on the same diagram (target ≥ 20×);
2. continuous model, RK45 with the same rtol/atol: the same comparison (target ≥ 5×);
3. a batch of ``--runs`` sampled runs with dispersed fault magnitudes vs one fast run
   (target ≤ 20× the wall time of one run) and the process's peak memory (< 2 GiB);
4. for the continuous model, one flat batch vs the same runs one by one;
5. where the time of a fast single run goes (block functions vs the engine).

Usage::

    python benchmarks/bench_fastsim.py            # the paper's 20 s horizon
    python benchmarks/bench_fastsim.py --quick    # 2 s horizons, 200 runs

The machine may be shared: read the medians, and rerun when in doubt.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import platform
import pstats
import resource
import statistics
import sys
import time

import control as ct
import numpy as np
from ftcblocks.fastsim import get_flat, simulate_batch, simulate_fast

from ftcblocks.paper import paper_loop

RTOL, ATOL = 1e-6, 1e-8


def _median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), times


def _peak_rss_mib():
    # Linux reports ru_maxrss in KiB.
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def dispersed_faults(runs: int, seed: int = 0):
    """Effectiveness and bias drawn around the paper's Λ = diag(0.5, 1, 1, 0.7), Δu = [2, 3, 0, 0].

    Parameters
    ----------
    runs : int
        Number of runs B.
    seed : int, optional
        Random seed.

    Returns
    -------
    dict
        ``params_batch`` for :func:`~ftcblocks.fastsim.simulate_batch`: effectiveness
        (4, B) in [0, 1] (σ = 0.1, clipped) and bias (4, B) (σ = 0.5).
    """
    rng = np.random.default_rng(seed)
    lam = np.clip(
        np.array([0.5, 1.0, 1.0, 0.7])[:, None] + 0.1 * rng.standard_normal((4, runs)), 0.0, 1.0
    )
    bias = np.array([2.0, 3.0, 0.0, 0.0])[:, None] + 0.5 * rng.standard_normal((4, runs))
    return {"fault.effectiveness": lam, "fault.bias": bias}


def _control_run(loop, t_final):
    T = np.arange(int(round(t_final / 1e-3)) + 1) * 1e-3
    kwargs = {}
    if loop.dt == 0:
        kwargs = dict(solve_ivp_method="RK45", solve_ivp_kwargs=dict(rtol=RTOL, atol=ATOL))
    return ct.input_output_response(loop, T, 0, loop.ftc.x0, **kwargs)


def bench_batch(t_final, runs, repeats, output_step):
    loop = paper_loop()
    get_flat(loop)
    params_batch = dispersed_faults(runs)
    rss0 = _peak_rss_mib()
    results = []

    def run():
        # Free the previous repeat's outputs first: the peak is then one batch's.
        results.clear()
        results.append(
            simulate_batch(
                loop, t_final, params_batch=params_batch, output_step=output_step, progress=False
            )
        )

    t_batch, all_batch = _median_time(run, repeats)
    rss1 = _peak_rss_mib()
    res = results[-1]
    t_one, all_one = _median_time(lambda: simulate_fast(loop, t_final), repeats)
    counts = res.status.status.value_counts().to_dict()
    stored = res.outputs.nbytes / 2**20
    return dict(
        t_batch=t_batch,
        all_batch=all_batch,
        t_one=t_one,
        all_one=all_one,
        ratio=t_batch / t_one,
        rss_before=rss0,
        rss_after=rss1,
        status=counts,
        stored_mib=stored,
        nt=res.time.size,
    )


def bench_single(timebase, t_final, repeats):
    loop = paper_loop(timebase=timebase)
    get_flat(loop)
    t_ctl, all_ctl = _median_time(lambda: _control_run(loop, t_final), repeats)
    t_fast, all_fast = _median_time(
        lambda: simulate_fast(loop, t_final, rtol=RTOL, atol=ATOL), repeats
    )
    ref = _control_run(loop, min(t_final, 1.0))
    fast = simulate_fast(loop, min(t_final, 1.0), rtol=RTOL, atol=ATOL)
    diff = float(np.max(np.abs(ref.states - fast.states)))
    return dict(
        t_ctl=t_ctl,
        all_ctl=all_ctl,
        t_fast=t_fast,
        all_fast=all_fast,
        ratio=t_ctl / t_fast,
        max_state_diff_1s=diff,
    )


def bench_continuous_batch(t_final, runs, repeats):
    loop = paper_loop(timebase="continuous")
    pb = dispersed_faults(runs, seed=1)

    def singles():
        for b in range(runs):
            simulate_fast(loop, t_final, params={k: v[:, b] for k, v in pb.items()})

    t_flat, _ = _median_time(lambda: simulate_batch(loop, t_final, params_batch=pb), repeats)
    t_each, _ = _median_time(singles, repeats)
    return dict(t_flat=t_flat, t_each=t_each)


def profile_single(t_final):
    loop = paper_loop()
    simulate_fast(loop, 0.01)
    prof = cProfile.Profile()
    prof.enable()
    simulate_fast(loop, t_final)
    prof.disable()
    stats = pstats.Stats(prof)
    by_file: dict[str, float] = {}
    total = 0.0
    for (filename, _, _func), (_, _, tottime, _, _) in stats.stats.items():
        total += tottime
        key = os.path.basename(filename) if "ftcblocks" in filename else "numpy/python"
        by_file[key] = by_file.get(key, 0.0) + tottime
    top = sorted(((v, k) for k, v in by_file.items()), reverse=True)
    attitude = sum(
        tt for (fn, _, func), (_, _, tt, _, _) in stats.stats.items() if func == "attitude_f"
    )
    return total, top, attitude


def numba_probe(t_final, repeats):
    """Time a fast run with attitude_f compiled by numba (if importable): a measurement only."""
    import inspect

    try:
        import numba
    except ImportError:
        return None
    import ftcblocks.controllers as C
    import ftcblocks.observers as O
    import ftcblocks.plant as P

    # The same source text; for the 1-D signals of a single run numba wants np.array
    # where np.stack is given a list of scalars.
    src = inspect.getsource(P.attitude_f)
    ns = {"np": np, "ArrayLike": object}
    exec(src.replace("np.stack([f1, f2, f3])", "np.array((f1, f2, f3))"), ns)  # noqa: S102
    compiled = numba.njit(ns["attitude_f"])

    loop = paper_loop()
    base, _ = _median_time(lambda: simulate_fast(loop, t_final), repeats)
    original = P.attitude_f
    try:
        for mod in (P, C, O):
            mod.attitude_f = compiled
        loop2 = paper_loop()
        simulate_fast(loop2, 0.01)
        jit, _ = _median_time(lambda: simulate_fast(loop2, t_final), repeats)
        ok = np.allclose(
            simulate_fast(loop2, 0.5).states, simulate_fast(loop, 0.5).states, rtol=0, atol=1e-9
        )
    finally:
        for mod in (P, C, O):
            mod.attitude_f = original
    return dict(base=base, jit=jit, gain=base / jit, same=ok, version=numba.__version__)


def _cpu_model():
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def _print_batch(b, runs, t_final, output_step):
    print(
        f"\nbatch of {runs} sampled runs ({t_final} s, outputs every {output_step} s, "
        f"{b['nt']} samples x 41 outputs):"
    )
    print(
        f"  batch {b['t_batch']:.2f} s vs one fast run {b['t_one']:.3f} s: "
        f"{b['ratio']:.1f}x one run (target <= 20x: {b['ratio'] <= 20}); "
        f"{b['t_batch'] / runs * 1e3:.1f} ms per run"
    )
    print(
        f"  peak RSS of the process: {b['rss_before']:.0f} MiB before, "
        f"{b['rss_after']:.0f} MiB after the batch (target < 2048 MiB: "
        f"{b['rss_after'] < 2048}); stored outputs {b['stored_mib']:.0f} MiB"
    )
    print(f"  run status: {b['status']}")
    print(
        f"  all times: batch {np.round(b['all_batch'], 2).tolist()}, "
        f"one {np.round(b['all_one'], 3).tolist()}"
    )


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="2 s horizons and 200 runs")
    p.add_argument("--t-final", type=float, default=None, help="horizon [s] (default 20)")
    p.add_argument("--runs", type=int, default=None, help="batch size (default 1000)")
    p.add_argument("--repeats", type=int, default=3, help="repeats per timing (median)")
    p.add_argument(
        "--output-step", type=float, default=0.01, help="recorded sample spacing of the batch [s]"
    )
    p.add_argument("--skip-continuous", action="store_true")
    p.add_argument(
        "--batch-only",
        action="store_true",
        help="only the batch timing and memory (no python-control runs)",
    )
    p.add_argument(
        "--numba-probe",
        action="store_true",
        help="also time a run with attitude_f compiled by numba, if importable",
    )
    args = p.parse_args(argv)
    t_final = args.t_final or (2.0 if args.quick else 20.0)
    runs = args.runs or (200 if args.quick else 1000)
    print(
        f"machine: {os.cpu_count()} CPUs, {_cpu_model()}; python {sys.version.split()[0]}, "
        f"numpy {np.__version__}, control {ct.__version__}"
    )
    print(f"horizon {t_final} s, repeats {args.repeats} (medians), batch of {runs} runs\n")

    # The batch first, so that the peak RSS after it is the batch's, not the others'.
    b = bench_batch(t_final, runs, args.repeats, args.output_step)
    if args.batch_only:
        _print_batch(b, runs, t_final, args.output_step)
        return 0
    s = bench_single("sampled", t_final, args.repeats)
    rows = [("sampled, h=1e-3", s["t_ctl"], s["t_fast"], s["ratio"], ">= 20x", s["ratio"] >= 20)]
    c = None
    if not args.skip_continuous:
        c = bench_single("continuous", t_final, args.repeats)
        rows.append(
            ("continuous, RK45", c["t_ctl"], c["t_fast"], c["ratio"], ">= 5x", c["ratio"] >= 5)
        )
    print(f"{'case':<22}{'control [s]':>13}{'fast [s]':>11}{'ratio':>9}  target   met")
    for name, tc, tf, ratio, target, met in rows:
        print(f"{name:<22}{tc:>13.3f}{tf:>11.3f}{ratio:>8.1f}x  {target:<8} {met}")
    print(
        f"  max |state diff| over 1 s: sampled {s['max_state_diff_1s']:.2e}"
        + (f", continuous {c['max_state_diff_1s']:.2e}" if c else "")
    )
    print(
        f"  all times: sampled control {np.round(s['all_ctl'], 3).tolist()}, "
        f"fast {np.round(s['all_fast'], 3).tolist()}"
    )
    if c:
        print(
            f"             continuous control {np.round(c['all_ctl'], 3).tolist()}, "
            f"fast {np.round(c['all_fast'], 3).tolist()}"
        )

    _print_batch(b, runs, t_final, args.output_step)

    if not args.skip_continuous:
        nb = 8
        cb = bench_continuous_batch(min(t_final, 2.0), nb, 1 if args.quick else 2)
        print(
            f"\ncontinuous batch of {nb} ({min(t_final, 2.0)} s): one flat RHS "
            f"{cb['t_flat']:.2f} s vs {nb} separate solves {cb['t_each']:.2f} s "
            f"({cb['t_each'] / cb['t_flat']:.1f}x)"
        )

    total, top, attitude = profile_single(1.0)
    print("\nwhere a fast sampled run's time goes (cProfile, 1 s, own time per file):")
    for v, k in top[:8]:
        print(f"  {k:<22}{100 * v / total:5.1f} %")
    print(f"  of which attitude_f (f(chi), 6 calls per step): {100 * attitude / total:.1f} %")
    if args.numba_probe:
        nb = numba_probe(min(t_final, 2.0), args.repeats)
        if nb is None:
            print("\nnumba probe: numba not importable")
        else:
            print(
                f"\nnumba probe (numba {nb['version']}, attitude_f compiled, same source): "
                f"{nb['base']:.3f} s -> {nb['jit']:.3f} s per {min(t_final, 2.0)} s run "
                f"({nb['gain']:.2f}x; same states to 1e-9: {nb['same']})"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
