"""Set the diagnosis's CUSUM threshold from a target false-alarm rate on fault-free runs.

    python analysis/fdi_threshold.py --runs 200 --rate 0.01 --out results/fdi_threshold.json

Fault-free runs of the diagnosis campaign's loop (:func:`ftcblocks.fault_cases.fdi_study_loop`,
the paper's disturbance, rate-gyro noise with seeds 10**6 + i, disjoint from the campaign's
0..10**6 - 1) run with the threshold at infinity; each run's largest CUSUM statistic after
the arming time feeds :func:`ftcblocks.blocks.diagnosis.calibrate_threshold` (exponential tail).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from ftcblocks.blocks.diagnosis import DiagnosisSettings, calibrate_threshold
from ftcblocks.campaigns.runner import simulate_runs
from ftcblocks.fault_cases import fdi_study_loop


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--rate", type=float, default=0.01, help="target false alarms per hour")
    ap.add_argument("--t-final", type=float, default=20.0)
    ap.add_argument("--chunk", type=int, default=50)
    ap.add_argument("--engine", default="fast", choices=["fast", "compiled"])
    ap.add_argument("--out", default="results/fdi_threshold.json")
    args = ap.parse_args(argv)
    settings = DiagnosisSettings(threshold=np.inf)
    loop = fdi_study_loop(diagnosis=settings)
    peaks = []
    start = time.perf_counter()
    from tqdm.auto import tqdm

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
    cal.update(rate_per_hour=args.rate, run_hours=hours, t_final=args.t_final,
               wall_time_s=time.perf_counter() - start, peaks=peaks)  # fmt: skip
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(cal, indent=2))
    print(f"threshold H = {cal['threshold']:.4g} for {args.rate:g} false alarms/h "
          f"(u0 = {cal['u0']:.4g}, theta = {cal['theta']:.4g}, max peak {cal['max_peak']:.4g}, "
          f"{cal['n_runs']} runs); wrote {out}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
