"""Design the diagnosis's CUSUM: its reference ν from the smallest loss of interest, its
threshold H from a target false-alarm rate on fault-free runs.

    python analysis/fdi_threshold.py --design-runs 40 --runs 60 --rate 0.01 \
        --out results/fdi_threshold.json

1. **Reference ν** (skipped with ``--drift``): ``--design-runs`` runs of the diagnosis
   campaign's loop (:func:`ftcblocks.fault_cases.fdi_study_loop`: the paper's disturbance,
   rate-gyro noise with seeds 2·10**6 + i) with the smallest loss of interest (λ =
   ``--design-lambda``, 0.7: a 30 % loss) on each thruster in turn, onset uniform in
   [2, 12] s, the detector never alarming.  μ₀ is the mean of the residual z over the armed
   time before the onset, μ₁ its mean over ``tau_offset`` after the onset (the time the
   offset tracker takes to absorb a step: the change is seen in the innovation that long);
   ν = (μ₀ + μ₁)/2, Page's reference for a shift from μ₀ to μ₁.
2. **Threshold H**: ``--runs`` fault-free runs (gyro-noise seeds 10**6 + i) with that ν and
   the threshold at infinity; each run's largest CUSUM statistic after the arming time feeds
   :func:`ftcblocks.blocks.diagnosis.calibrate_threshold` (exponential tail).

Both sets of seeds are disjoint from the campaigns' (0..10**6 − 1).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from ftcblocks.blocks.diagnosis import DiagnosisSettings, calibrate_threshold
from ftcblocks.campaigns.runner import simulate_runs
from ftcblocks.fault_cases import FAULT_KINDS, fdi_study_loop


def design_drift(n_runs: int, lam: float, *, t_final: float, chunk: int, engine: str) -> dict:
    """μ₀, μ₁ and ν = (μ₀ + μ₁)/2 from loss runs with λ = ``lam`` (see the module)."""
    settings = DiagnosisSettings(threshold=np.inf)
    loop = fdi_study_loop(diagnosis=settings)
    rng = np.random.default_rng(20261222)
    onsets = rng.uniform(2.0, 12.0, n_runs)
    pre, post = [], []
    for first in range(0, n_runs, chunk):
        idx = np.arange(first, min(first + chunk, n_runs))
        k = idx.size
        batch = {
            "noise.seed": 2 * 10**6 + idx.astype(float),
            "fault.case_kind": np.full(k, float(FAULT_KINDS.index("loss"))),
            "fault.case_thrusters": 2.0 ** (idx % 4),
            "fault.case_severity": np.full(k, lam),
            "fault.case_onset": onsets[idx],
            "fault.case_seed": np.zeros(k),
        }
        res = simulate_runs(loop, t_final, params_batch=batch, n_runs=k, engine=engine,
                            signals=["residual"], output_step=1e-3)  # fmt: skip
        z = res.outputs[:, res.output_labels.index("residual"), :]
        for r, on in enumerate(onsets[idx]):
            pre.append(z[(res.time >= settings.arm_time) & (res.time < on), r])
            post.append(z[(res.time >= on) & (res.time < on + settings.tau_offset), r])
    mu0 = float(np.mean(np.concatenate(pre)))
    mu1 = float(np.mean(np.concatenate(post)))
    return {"mu0": mu0, "mu1": mu1, "drift": 0.5 * (mu0 + mu1), "design_runs": n_runs,
            "design_lambda": lam}  # fmt: skip


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=60, help="fault-free runs for H")
    ap.add_argument("--design-runs", type=int, default=40, help="loss runs for the reference")
    ap.add_argument("--design-lambda", type=float, default=0.7)
    ap.add_argument("--drift", type=float, default=None, help="use this reference, no design")
    ap.add_argument("--rate", type=float, default=0.01, help="target false alarms per hour")
    ap.add_argument("--t-final", type=float, default=20.0)
    ap.add_argument("--chunk", type=int, default=20)
    ap.add_argument("--engine", default="compiled", choices=["fast", "compiled"])
    ap.add_argument("--out", default="results/fdi_threshold.json")
    args = ap.parse_args(argv)
    start = time.perf_counter()
    from tqdm.auto import tqdm

    if args.drift is None:
        design = design_drift(args.design_runs, args.design_lambda, t_final=args.t_final,
                              chunk=args.chunk, engine=args.engine)  # fmt: skip
        print(f"reference: mu0 = {design['mu0']:.4g}, mu1 = {design['mu1']:.4g} "
              f"(lambda = {args.design_lambda:g}, {args.design_runs} runs), "
              f"nu = {design['drift']:.4g}")  # fmt: skip
    else:
        design = {"drift": args.drift}
    settings = DiagnosisSettings(threshold=np.inf, drift=design["drift"])
    loop = fdi_study_loop(diagnosis=settings)
    peaks = []
    for first in tqdm(range(0, args.runs, args.chunk), desc="fault-free runs"):
        n = min(args.chunk, args.runs - first)
        seeds = 10**6 + np.arange(first, first + n, dtype=float)
        res = simulate_runs(loop, args.t_final, params_batch={"noise.seed": seeds},
                            n_runs=n, engine=args.engine, signals=["cusum"])  # fmt: skip
        idx = res.output_labels.index("cusum")
        armed = res.time >= settings.arm_time
        peaks += np.nanmax(res.outputs[armed, idx, :], axis=0).tolist()
    hours = (args.t_final - settings.arm_time) / 3600.0
    cal = calibrate_threshold(np.array(peaks), hours, args.rate)
    cal.update(design)
    cal.update(rate_per_hour=args.rate, run_hours=hours, t_final=args.t_final,
               wall_time_s=time.perf_counter() - start, peaks=peaks)  # fmt: skip
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(cal, indent=2))
    print(f"threshold H = {cal['threshold']:.4g} for {args.rate:g} false alarms/h with "
          f"nu = {design['drift']:.4g} (u0 = {cal['u0']:.4g}, theta = {cal['theta']:.4g}, "
          f"max peak {cal['max_peak']:.4g}, {cal['n_runs']} runs); wrote {out}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
