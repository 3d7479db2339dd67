"""Benchmark of the compiled engine against the limit and python-control (the paper's loop).

Prints, side by side and measured in one run (medians of ``--repeats``):

1. one sampled run (h = 1e-3): the limit (tests/oracles/limit.py, a hand-written monolithic
   numba loop), the compiled engine, the interpreter and python-control.  Two pairs, each
   recording the same kind of thing: ``simulate(loop, t)`` (every output, no states, the
   default) against the limit recording e and its 9 states, and ``simulate(loop, t,
   signals=["e"])`` against the limit recording e only (targets: <= 1.5x the limit, >= 300x
   python-control);
2. ``--runs`` dispersed sampled runs (fault magnitudes and J misalignment), recording only
   the tracking error every 10 ms: the compiled batch against the limit's own parallel batch,
   per run (target <= 1.5x), and the process's peak memory (target < 1 GiB);
3. the continuous model, RK45 with the same rtol/atol: compiled vs python-control (>= 20x);
4. compile cost: a first process with an empty cache against a second one (cached);
5. optionally (``--cli``) ``ftcblocks reproduce`` (< 30 s) and ``ftcblocks margins`` (< 10 s).

python-control costs ~25 s per 20 s run: it is timed once per invocation, on
``--control-horizon`` seconds (default: the full horizon) and scaled to the horizon if shorter
(said so in the output).

Usage::

    python benchmarks/bench_compiled.py                 # the paper's 20 s horizon, 1000 runs
    python benchmarks/bench_compiled.py --quick         # 2 s horizons, 200 runs
    python benchmarks/bench_compiled.py --cli           # also time the two CLI commands

The machine may be shared: read the medians, and rerun when in doubt.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import control as ct
import numba
import numpy as np

HERE = Path(__file__).resolve().parent
# This checkout's ftcblocks (not an installed copy), and the test oracle (the limit).
sys.path[:0] = [str(HERE.parent), str(HERE.parent / "tests" / "oracles")]

from limit import PAPER, simulate_limit, simulate_limit_batch  # noqa: E402

from ftcblocks.engines.api import simulate, simulate_batch  # noqa: E402
from ftcblocks.engines.compiled import compile_diagram  # noqa: E402
from ftcblocks.paper import paper_loop  # noqa: E402

RTOL, ATOL = 1e-6, 1e-8


def _median(fn, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), times


def _peak_rss_mib():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux


def dispersion(runs: int, seed: int = 0) -> dict:
    """Fault magnitudes around the paper's and a misaligned true J, per run.

    Parameters
    ----------
    runs : int
        Number of runs B.
    seed : int, optional
        Random seed.

    Returns
    -------
    dict
        ``effectiveness`` (4, B) in [0, 1] (σ = 0.1, clipped), ``bias`` (4, B) (σ = 0.5),
        ``J`` (3, 4, B): the nominal J with each entry perturbed by σ = 0.02 (the
        controller and observer keep the nominal J).
    """
    rng = np.random.default_rng(seed)
    lam = np.clip(PAPER["effectiveness"][:, None] + 0.1 * rng.standard_normal((4, runs)), 0, 1)
    bias = PAPER["bias"][:, None] + 0.5 * rng.standard_normal((4, runs))
    J = PAPER["J"][:, :, None] + 0.02 * rng.standard_normal((3, 4, runs))
    return dict(effectiveness=lam, bias=bias, J=J)


def engine_params(loop, disp: dict) -> tuple[dict, dict]:
    """(params_batch, params) of the dispersion for the library's loop.

    The true J is the plant's (and the fault block's, which reports d_l with it); the nominal
    model the controller and observer use is pinned to the paper's J.
    """
    cd = compile_diagram(loop)
    keys = set()
    for bp in cd.plan.blocks:
        keys |= set(bp.kernel.layout.keys)
    keys |= set(loop.params)
    batch = {"fault.effectiveness": disp["effectiveness"], "fault.bias": disp["bias"]}
    true_J = [k for k in ("plant.J", "fault.J") if k in keys]
    batch.update({k: disp["J"] for k in true_J})
    nominal = {k: PAPER["J"] for k in ("model.J", "observer.J", "controller.J") if k in keys}
    return batch, nominal


def _control_run(loop, t_final):
    T = np.arange(int(round(t_final / 1e-3)) + 1) * 1e-3
    kwargs = {}
    if loop.dt == 0:
        kwargs = dict(solve_ivp_method="RK45", solve_ivp_kwargs=dict(rtol=RTOL, atol=ATOL))
    return ct.input_output_response(loop, T, 0, loop.ftc.x0, **kwargs)


def bench_batch(t_final, runs, repeats):
    loop = paper_loop()
    disp = dispersion(runs)
    batch, nominal = engine_params(loop, disp)
    simulate_batch(loop, 0.01, params_batch={k: v[..., :2] for k, v in batch.items()},
                   params=nominal, signals=["e"])  # compile  # fmt: skip
    simulate_limit_batch(0.01, disp["effectiveness"][:, :2], disp["bias"][:, :2],
                         disp["J"][:, :, :2])  # fmt: skip
    rss0 = _peak_rss_mib()
    keep = []

    def engine():
        keep.clear()
        keep.append(
            simulate_batch(loop, t_final, params_batch=batch, params=nominal, signals=["e"],
                           output_step=0.01, progress=False)
        )  # fmt: skip

    def limit():
        simulate_limit_batch(t_final, disp["effectiveness"], disp["bias"], disp["J"])

    # Interleaved, so that a change in the machine's load hits both sides.
    all_eng, all_lim = [], []
    for _ in range(repeats):
        all_eng.append(_median(engine, 1)[0])
        all_lim.append(_median(limit, 1)[0])
    t_eng, t_lim = statistics.median(all_eng), statistics.median(all_lim)
    rss1 = _peak_rss_mib()
    res = keep[0]
    e_lim, status_lim = simulate_limit_batch(
        t_final, disp["effectiveness"], disp["bias"], disp["J"]
    )
    ok = res.ok
    diff = np.nanmax(np.abs(res.outputs[:, :, ok] - e_lim[:, :, ok])) if ok.any() else np.nan
    return dict(
        t_eng=t_eng, all_eng=all_eng, t_lim=t_lim, all_lim=all_lim, rss0=rss0, rss1=rss1,
        status=res.status.status.value_counts().to_dict(), stored=res.outputs.nbytes / 2**20,
        same_status=bool(np.array_equal(ok, status_lim == 0)), diff=diff,
    )  # fmt: skip


def bench_single(t_final, repeats, control_horizon):
    loop = paper_loop()
    simulate(loop, 0.01)  # compile (or load)
    simulate_limit(0.01)
    # Interleaved, so that a change in the machine's load hits both sides of a pair.
    t_lim, all_lim, t_cmp, all_cmp = [], [], [], []
    t_lim_e, t_cmp_e = [], []
    for _ in range(repeats):
        for side, fn in (
            (t_lim, lambda: simulate_limit(t_final, keep_states=True)),
            (t_cmp, lambda: simulate(loop, t_final)),
            (t_lim_e, lambda: simulate_limit(t_final, keep_states=False)),
            (t_cmp_e, lambda: simulate(loop, t_final, signals=["e"])),
        ):
            start = time.perf_counter()
            fn()
            side.append(time.perf_counter() - start)
    all_lim, all_cmp = list(t_lim), list(t_cmp)
    t_lim, t_cmp = statistics.median(t_lim), statistics.median(t_cmp)
    t_lim_e, t_cmp_e = statistics.median(t_lim_e), statistics.median(t_cmp_e)
    t_int, _ = _median(lambda: simulate(loop, min(t_final, 0.5), engine="interpreted"), 1)
    t_int *= t_final / min(t_final, 0.5)
    start = time.perf_counter()
    _control_run(loop, control_horizon)
    t_ctl = (time.perf_counter() - start) * t_final / control_horizon
    e_lim, x_lim, _ = simulate_limit(1.0)
    resp = simulate(loop, 1.0)
    labels = list(resp.output_labels)
    e_eng = resp.outputs[[labels.index(f"e[{i}]") for i in range(3)]].T
    return dict(
        t_lim=t_lim, all_lim=all_lim, t_cmp=t_cmp, all_cmp=all_cmp, t_int=t_int, t_ctl=t_ctl,
        t_lim_e=t_lim_e, t_cmp_e=t_cmp_e, diff=float(np.abs(e_eng - e_lim).max()),
    )  # fmt: skip


def bench_continuous(t_final, repeats, control_horizon):
    loop = paper_loop(timebase="continuous")
    simulate(loop, 0.01, rtol=RTOL, atol=ATOL)
    t_cmp, all_cmp = _median(lambda: simulate(loop, t_final, rtol=RTOL, atol=ATOL), repeats)
    start = time.perf_counter()
    ref = _control_run(loop, control_horizon)
    t_ctl = (time.perf_counter() - start) * t_final / control_horizon
    ours = simulate(loop, control_horizon, rtol=RTOL, atol=ATOL)
    diff = float(np.abs(ours.states - ref.states).max())
    return dict(t_cmp=t_cmp, all_cmp=all_cmp, t_ctl=t_ctl, diff=diff)


_PROBE = """
import time
start = time.perf_counter()
from ftcblocks.paper import paper_loop
from ftcblocks.engines.api import simulate
loop = paper_loop({kw})
imported = time.perf_counter()
simulate(loop, 0.01)
print(imported - start, time.perf_counter() - imported)
"""


def bench_compile(kw=""):
    """First-compile and cached costs, each in a fresh process (empty, then warm cache)."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, FTCBLOCKS_CACHE_DIR=cache, PYTHONPATH=str(HERE.parent))
        out = []
        for _ in range(2):
            text = subprocess.run(
                [sys.executable, "-c", _PROBE.format(kw=kw)], env=env, capture_output=True,
                text=True, check=True, cwd=HERE.parent,
            ).stdout.split()  # fmt: skip
            out.append((float(text[0]), float(text[1])))
    return out


def bench_cli(command: list[str]) -> float:
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "ftcblocks.cli", *command, "--out", out],
            check=True, capture_output=True, cwd=HERE.parent,
            env=dict(os.environ, PYTHONPATH=str(HERE.parent)),
        )  # fmt: skip
        return time.perf_counter() - start


def _cpu_model():
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def _row(name, value, unit, target, met):
    print(f"  {name:<50}{value:>12.4g} {unit:<4} {target:<14} {'met' if met else 'MISSED'}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="2 s horizons, 200 runs")
    p.add_argument("--t-final", type=float, default=None, help="horizon [s] (default 20)")
    p.add_argument("--runs", type=int, default=None, help="batch size (default 1000)")
    p.add_argument("--repeats", type=int, default=3, help="repeats per timing (median)")
    p.add_argument(
        "--control-horizon",
        type=float,
        default=None,
        help="horizon of the one python-control run [s], scaled (default: full)",
    )
    p.add_argument("--skip-continuous", action="store_true")
    p.add_argument("--skip-compile", action="store_true", help="skip the cold/warm processes")
    p.add_argument("--cli", action="store_true", help="also time reproduce and margins")
    args = p.parse_args(argv)  # fmt: skip
    t_final = args.t_final or (2.0 if args.quick else 20.0)
    runs = args.runs or (200 if args.quick else 1000)
    ctl_h = min(args.control_horizon or t_final, t_final)
    print(
        f"machine: {os.cpu_count()} CPUs, {_cpu_model()}; python {sys.version.split()[0]}, "
        f"numpy {np.__version__}, numba {numba.__version__}, control {ct.__version__}; "
        f"FTCBLOCKS_THREADS={os.environ.get('FTCBLOCKS_THREADS', '(cpu count)')}"
    )
    scaled = "" if ctl_h == t_final else f" (timed on {ctl_h:g} s, scaled)"
    print(f"horizon {t_final:g} s, {runs} runs, medians of {args.repeats}; python-control once"
          f"{scaled}\n")  # fmt: skip

    b = bench_batch(t_final, runs, args.repeats)  # first: the peak RSS is then the batch's
    s = bench_single(t_final, args.repeats, ctl_h)
    print(f"one sampled run, {t_final:g} s at h = 1e-3 (ILO + PPB):")
    print(f"  limit {s['t_lim'] * 1e3:.1f} ms, compiled {s['t_cmp'] * 1e3:.1f} ms, interpreter "
          f"{s['t_int']:.1f} s (0.5 s timed, scaled), python-control "
          f"{s['t_ctl']:.1f} s")  # fmt: skip
    _row("compiled (all outputs) / limit (e + 9 states)", s["t_cmp"] / s["t_lim"], "x", "<= 1.5",
         s["t_cmp"] <= 1.5 * s["t_lim"])  # fmt: skip
    _row("compiled (e) / limit (e)", s["t_cmp_e"] / s["t_lim_e"], "x", "<= 1.5",
         s["t_cmp_e"] <= 1.5 * s["t_lim_e"])  # fmt: skip
    print(f"  (e only: limit {s['t_lim_e'] * 1e3:.1f} ms, compiled {s['t_cmp_e'] * 1e3:.1f} ms)")
    _row("python-control / compiled", s["t_ctl"] / s["t_cmp"], "x", ">= 300",
         s["t_ctl"] >= 300 * s["t_cmp"])  # fmt: skip
    print(f"  max abs(e_compiled - e_limit) over 1 s: {s['diff']:.2e}")
    print(f"  all times [ms]: limit {np.round(np.array(s['all_lim']) * 1e3, 1).tolist()}, "
          f"compiled {np.round(np.array(s['all_cmp']) * 1e3, 1).tolist()}")  # fmt: skip

    print(f"\n{runs} dispersed sampled runs (faults, J misalignment; e every 10 ms only):")
    per_eng, per_lim = b["t_eng"] / runs, b["t_lim"] / runs
    print(f"  compiled batch {b['t_eng']:.2f} s ({per_eng * 1e3:.2f} ms a run), limit's "
          f"parallel batch {b['t_lim']:.2f} s ({per_lim * 1e3:.2f} ms a run)")  # fmt: skip
    _row("compiled / limit, per run", per_eng / per_lim, "x", "<= 1.5", per_eng <= 1.5 * per_lim)
    _row("peak RSS of the process", b["rss1"], "MiB", "< 1024", b["rss1"] < 1024)
    print(f"  (RSS before the batch {b['rss0']:.0f} MiB; stored outputs {b['stored']:.0f} MiB); "
          f"status {b['status']}; same runs failed as the limit: {b['same_status']}; "
          f"max abs(e diff) {b['diff']:.2e}")  # fmt: skip
    print(f"  all times [s]: compiled {np.round(b['all_eng'], 2).tolist()}, "
          f"limit {np.round(b['all_lim'], 2).tolist()}")  # fmt: skip

    if not args.skip_continuous:
        c = bench_continuous(t_final, args.repeats, ctl_h)
        print(f"\ncontinuous model, RK45 (rtol {RTOL:g}, atol {ATOL:g}), {t_final:g} s:")
        print(f"  compiled {c['t_cmp']:.2f} s, python-control {c['t_ctl']:.1f} s; max abs state"
              f" diff over {ctl_h:g} s {c['diff']:.2e}")  # fmt: skip
        _row("python-control / compiled", c["t_ctl"] / c["t_cmp"], "x", ">= 20",
             c["t_ctl"] >= 20 * c["t_cmp"])  # fmt: skip

    if not args.skip_compile:
        (imp0, first), (imp1, cached) = bench_compile()
        print("\ncompile cost of the sampled paper loop (fresh processes; import excluded):")
        print(f"  empty cache {first:.1f} s, cached {cached:.2f} s (imports {imp0:.1f} / "
              f"{imp1:.1f} s)")  # fmt: skip
        _row("cached first run", cached, "s", "about 1", cached < 2)

    if args.cli:
        print("\ncommand line (warm cache):")
        t_rep = bench_cli(["reproduce"])
        _row("ftcblocks reproduce", t_rep, "s", "< 30", t_rep < 30)
        t_mar = bench_cli(["margins"])
        _row("ftcblocks margins (the linear tools')", t_mar, "s", "< 10", t_mar < 10)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
