"""The flight campaign's stuck thrusters: the thrust each froze at, against the outcome.

    python analysis/flight_stuck.py results/flight [--variant exact-TLO]

A stuck thruster holds the thrust it delivered at its onset sample.  With the flight J the
four thrusters' columns sum to zero (J (1, 1, 1, 1) = 0, the null vector), so a torque-free
hold of thruster i frozen at s needs the other three at s each: a thruster frozen near the
limit leaves the others little authority, which the rank test of ``controllable`` does not
see.  For every controllable draw of ``--variant`` in the campaign folder with one stuck
thruster, this re-runs the draw (the campaign's values, the compiled engine) to just after
its onset, reads the frozen thrust, and prints P(held) by abs(frozen thrust); with
``--option``, also how many of those draws it holds when its observer reads the command
through the known thruster lag and measurement delay (``loop_observer_sees_lag`` of
``flight_late_losses.py``).
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np
import pandas as pd

from ftcblocks import simulate
from ftcblocks.campaigns import read_runs
from ftcblocks.campaigns.stats import wilson_interval

sys.path.insert(0, os.path.dirname(__file__))
from flight_late_losses import (  # noqa: E402
    campaign,
    loop_observer_sees_lag,
    run_params,
    run_table,
    signals,
)


def frozen_thrust(c, variant: str, run: int, thruster: int, onset: float) -> float:
    """The thrust thruster ``thruster`` of ``run`` freezes at (NaN if the run ends first)."""
    loop, par = run_params(c, variant, run)
    h = loop.dt
    r = simulate(loop, (np.ceil(onset / h) + 2) * h, params=par, on_violation="truncate")
    if r.time[-1] < onset:
        return np.nan
    return float(signals(r, "ua")[thruster, -1])


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folder")
    p.add_argument("--variant", default="exact-TLO")
    p.add_argument("--option", action="store_true", help="also re-run with the option")
    args = p.parse_args(argv)
    table = read_runs(args.folder)
    t = table[(table["variant"] == args.variant) & table["controllable"]]
    stuck = t[[f"fault.stuck[{i}]" for i in range(4)]].to_numpy() > 0
    one = t[stuck.sum(axis=1) == 1].copy()
    c = campaign(int(table["run"].max()) + 1)
    values = []
    for _, row in one.iterrows():
        i = int(np.flatnonzero([row[f"fault.stuck[{k}]"] > 0 for k in range(4)])[0])
        values.append(frozen_thrust(c, args.variant, int(row["run"]), i, row[f"fault.onset[{i}]"]))
    one["frozen"] = np.abs(values)
    one["held"] = one["outcome"] == "held"
    print(f"{args.variant}: {len(one)} controllable draws with one stuck thruster "
          f"(of {len(t)} controllable); P(held) {one['held'].mean():.3f}")  # fmt: skip
    bins = pd.cut(one["frozen"], [0, 5, 10, 15, 20, 25, 30.001], right=False)
    rows = []
    for b, g in one.groupby(bins, observed=True):
        lo, hi = wilson_interval(int(g["held"].sum()), len(g))
        rows.append({"abs(frozen thrust)": str(b), "n": len(g), "held": int(g["held"].sum()),
                     "P(held)": g["held"].mean(), "95 %": f"{lo:.2f}-{hi:.2f}"})  # fmt: skip
    print(pd.DataFrame(rows).to_string(index=False, float_format=lambda v: f"{v:.2f}"))
    lost = one[~one["held"]]
    print(f"loss times of the lost ones: median {lost['loss_time'].median():.2f} s, "
          f"min {lost['loss_time'].min():.2f} s")  # fmt: skip
    if args.option:
        opt = run_table(c, args.variant, one["run"].tolist(), factory=loop_observer_sees_lag)
        opt = opt.set_index("run").loc[one["run"]]
        held = (opt["outcome"] == "held").to_numpy()
        print(f"with the observer reading the lagged, delayed command: held {int(held.sum())} "
              f"of {len(one)}; of those frozen at abs(thrust) >= 25: "
              f"{int(held[one['frozen'].to_numpy() >= 25].sum())} of "
              f"{int((one['frozen'] >= 25).sum())}")  # fmt: skip


if __name__ == "__main__":
    main()
