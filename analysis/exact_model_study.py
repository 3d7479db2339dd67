"""The paper-model and the exact-model loops on the exact rigid-body plant, side by side.

Usage: ``python analysis/exact_model_study.py [OUT_DIR]`` (default ``results/exact_model``).

Runs the paper scenario (with and without the paper's faults) on the rigid-body truth plant
with the observer and controller on either nominal model, sampled (h = 1 ms, exact delays,
sgn) and continuous (Padé order 5, tanh, RK45), and writes ``exact_model.csv``, one row per
run, as it goes.  Columns (definitions):

- ``held``: the tracking error stayed inside the prescribed bound for the whole horizon;
- ``t_end``: last kept sample [s] (the time the bound was lost if not held);
- ``margin_min``: min over time and axes of the distance of e₁ to the nearer bound edge [rad];
- ``margin_rel_min``: the same divided by the bound's half-width φ(t);
- ``rmse_all`` / ``rmse_10_20``: per-axis RMS of e₁ over the kept run / over t ∈ [10, 20] s;
- ``peak_thrust``: max |u_j| over time and thrusters (commanded);
- ``dhat_rel_err``: RMS over t ∈ [5, 20] s of d̂ − κ d_l, divided by the RMS of d_l, κ the
  observer's steady gain 1/(1 + q(1 − l₁)/(l₂ + l₃)) and d_l = J(u_a − u) + d the true
  body-frame lumped disturbance.
"""

from __future__ import annotations

import csv
import sys
import time
from pathlib import Path

import numpy as np

from ftcblocks import simulate, trajectory_frame
from ftcblocks.blocks.faults import ActuatorFault
from ftcblocks.paper import paper_loop
from ftcblocks.scenarios import get_scenario

COLUMNS = ["timebase", "faults", "model", "observer", "controller", "held", "t_end",
           "margin_min", "margin_rel_min", "rmse_all", "rmse_10_20", "peak_thrust",
           "dhat_rel_err", "wall_s", "stopped"]  # fmt: skip


def _cols(frame, base):
    return np.stack([frame[f"{base}[{i}]"].to_numpy() for i in range(3)], 1)


def measure(timebase: str, faults: str, model: str, observer: str = "ilo",
            controller: str = "ppb") -> dict:  # fmt: skip
    """One run's row (see the module docstring for the definitions)."""
    sc = get_scenario("paper")
    if faults == "none":
        sc = sc.with_(name="paper-healthy", fault=ActuatorFault.healthy(4))
    start = time.perf_counter()
    loop = paper_loop(sc, plant="rigid-body", model=model, timebase=timebase,
                      observer=observer, controller=controller)  # fmt: skip
    resp = simulate(loop, on_violation="truncate")
    wall = time.perf_counter() - start
    f = trajectory_frame(resp)
    t = f["time"].to_numpy()
    e, lo, hi = _cols(f, "e"), _cols(f, "bound_lo"), _cols(f, "bound_hi")
    margin = np.minimum(hi - e, e - lo)
    half = 0.5 * (hi - lo)
    gains = sc.observer_gains if observer == "ilo" else sc.observer_gains.traditional()
    kappa = gains.steady_gain
    dl, dhat = _cols(f, "d_l"), _cols(f, "dhat")
    win = (t >= 5.0) & (t <= 20.0)
    rel = (np.sqrt(np.mean((dhat[win] - kappa * dl[win]) ** 2, 0))
           / np.sqrt(np.mean(dl[win] ** 2, 0))) if win.any() else np.full(3, np.nan)  # fmt: skip
    late = (t >= 10.0) & (t <= 20.0)
    u = np.stack([f[f"u[{j}]"].to_numpy() for j in range(4)], 1)
    v = resp.violation
    return {
        "timebase": timebase, "faults": faults, "model": model, "observer": observer,
        "controller": controller, "held": v is None, "t_end": float(t[-1]),
        "margin_min": float(margin.min()), "margin_rel_min": float((margin / half).min()),
        "rmse_all": np.sqrt(np.mean(e**2, 0)).round(5).tolist(),
        "rmse_10_20": np.sqrt(np.mean(e[late] ** 2, 0)).round(5).tolist() if late.any() else None,
        "peak_thrust": float(np.abs(u).max()),
        "dhat_rel_err": rel.round(5).tolist(), "wall_s": round(wall, 1),
        "stopped": "" if v is None else str(v),
    }  # fmt: skip


def main(out_dir: str = "results/exact_model") -> None:
    from tqdm import tqdm

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cases = [(tb, faults, model, "ilo", "ppb") for tb in ("sampled", "continuous")
             for faults in ("paper", "none") for model in ("rigid-body", "paper")]  # fmt: skip
    cases += [("sampled", "paper", "rigid-body", "tlo", "ppb"),
              ("sampled", "paper", "rigid-body", "ilo", "backstepping")]  # fmt: skip
    path = out / "exact_model.csv"
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, COLUMNS)
        writer.writeheader()
        for case in tqdm(cases, desc="exact-model study"):
            try:
                row = measure(*case)
            except Exception as err:  # recorded, never lost
                row = dict(zip(COLUMNS[:5], case, strict=True), held=False, stopped=repr(err))
            writer.writerow(row)
            fh.flush()
            print(row, flush=True)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "results/exact_model")
