"""The diagnosis campaign's headline numbers against its targets, from a finished folder.

    python analysis/fdi_report.py results/fdi

Target cell: a single-thruster loss of 30 % or more (every loss of fdi.toml: λ in [0, 0.7])
after t = 2 s (every onset: [2, 12] s).  Prints, per variant: median detection delay,
isolation rate, the fraction and median of abs(λ̂ − λ) five seconds after onset, the false
alarms of the fault-free runs (with Garwood's one-sided 95 % bound per hour), and passive
against active P(held), median peak thrust (whole run and after the onset) and the fraction
of runs whose post-onset peak the active loop lowers, per cell (fault kind × number of
thrusters), and for the target cell the post-onset peak by the loss's λ.
"""

from __future__ import annotations

import sys

import numpy as np

from ftcblocks.blocks.diagnosis import garwood_upper
from ftcblocks.campaigns.fdi import fdi_summary
from ftcblocks.campaigns.runner import read_runs
from ftcblocks.fault_cases import FAULT_KINDS, thruster_set


def _peak_by_severity(table) -> None:
    """Target cell: post-onset peak thrust, passive against active, by the loss's λ."""
    cell = table[(table["kind"] == "loss") & (table["n_faulty"] == 1)]
    if "fault.case_severity" not in cell or cell["variant"].nunique() != 2:
        return
    p, a = (cell[cell["variant"] == v].set_index("run") for v in cell["variant"].unique())
    diff = a["fdi_peak_thrust_post"] - p["fdi_peak_thrust_post"]
    lam = p["fault.case_severity"]
    print("\nsingle loss, post-onset peak thrust by lambda (median passive / active, "
          "fraction of runs the active loop lowers):")
    for lo, hi in ((0.0, 0.2), (0.2, 0.4), (0.4, 0.55), (0.55, 0.7)):
        s = (lam >= lo) & (lam < hi) if hi < 0.7 else (lam >= lo)
        print(f"  lambda in [{lo:g}, {hi:g}): {int(s.sum())} runs, "
              f"{p['fdi_peak_thrust_post'][s].median():.3g} / "
              f"{a['fdi_peak_thrust_post'][s].median():.3g}, lower in {(diff[s] < 0).mean():.2f}")


def main(argv=None) -> int:
    out = (argv or sys.argv[1:])[0]
    table = read_runs(out)
    table = table[table["status"] != "error"].copy()
    table["n_faulty"] = [len(thruster_set(s)) for s in table["fdi_set"].fillna(0)]
    table["kind"] = [FAULT_KINDS[int(k)] for k in table["fdi_kind"]]
    print(f"{len(table)} runs in {out}")
    for variant, sub in table.groupby("variant", sort=False):
        cell = sub[(sub["kind"] == "loss") & (sub["n_faulty"] == 1)]
        free = sub[sub["kind"] == "none"]
        lam = cell["fdi_lambda_err"].dropna()
        fa = int(free["fdi_false_alarm"].sum())
        hours = float(sub["fdi_free_hours"].sum())
        fa_all = int(sub["fdi_false_alarm"].sum())
        print(f"\n## {variant}")
        print(f"single loss runs: {len(cell)}; detected {int((cell['fdi_missed'] == 0).sum())}; "
              f"median delay {cell['fdi_delay'].median():.3f} s; "
              f"isolation {cell['fdi_isolation_correct'].fillna(0).mean():.3f}; "
              f"|lambda err| <= 0.05 in {np.mean(lam <= 0.05) if len(lam) else np.nan:.3f} "
              f"(median {lam.median():.3f}, n {len(lam)})")  # fmt: skip
        print(f"fault-free runs: {len(free)}, false alarms {fa}; all runs: {fa_all} false alarms "
              f"in {hours:.3f} h of fault-free flight, rate {fa_all / hours:.3g}/h, "
              f"upper 95 % {garwood_upper(fa_all, hours):.3g}/h")  # fmt: skip
        conf = (cell.groupby(["fdi_set", "fdi_isolated"]).size()
                if len(cell) else None)  # fmt: skip
        print("single-loss isolation (true mask, isolated mask -> runs):", conf.to_dict()
              if conf is not None else {})  # fmt: skip
    _peak_by_severity(table)
    summ = fdi_summary(table)
    if summ.get("paired"):
        keys = list(summ["paired"][0])
        print("\n| " + " | ".join(keys) + " |\n|" + "---|" * len(keys))
        for r in summ["paired"]:
            vals = list(r.values())
            print("| " + " | ".join(f"{v:.3g}" if isinstance(v, float) else str(v)
                                    for v in vals) + " |")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
