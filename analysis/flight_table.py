"""The flight campaign's table for the docs, from a finished campaign folder.

    python analysis/flight_table.py results/flight [--static docs/_static/flight]

Prints an RST table per variant: runs simulated, P(held) and P(held | controllable) with
their Wilson 95 % intervals, the outcome counts and the quantiles of the peak commanded
thrust ``max_abs_u``; then, when the campaign draws stuck thrusters, P(held | controllable)
of the runs without and with a stuck thruster; with ``--static`` copies the report's
figures there.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from ftcblocks.campaigns import read_runs
from ftcblocks.campaigns.stats import (
    held_probability,
    metric_quantiles,
    outcome_counts,
    wilson_interval,
)
from ftcblocks.outcomes import OUTCOMES


def rst_table(rows: list[list[str]]) -> str:
    """A simple RST table (first row the header)."""
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    rule = "  ".join("=" * w for w in widths)
    fmt = [("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True))).rstrip() for r in rows]
    return "\n".join([rule, fmt[0], rule, *fmt[1:], rule])


def figure(table, held):
    """P(held) and P(held | controllable) per variant with Wilson 95 % intervals, and the
    peak commanded thrust per run (the delivered thrust is limited to 30)."""
    import matplotlib.pyplot as plt
    import numpy as np

    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 3.8))
    names = list(held.index)
    x = np.arange(len(names))
    for off, col, label in ((-0.18, "p_held", "P(held)"),
                            (0.18, "p_held_controllable", "P(held | controllable)")):  # fmt: skip
        p = held[col].to_numpy(float)
        err = [p - held[col + "_lo"].to_numpy(float), held[col + "_hi"].to_numpy(float) - p]
        a.bar(x + off, p, 0.36, yerr=err, capsize=3, label=label)
    a.set_xticks(x, names, rotation=45, ha="right", fontsize=8)
    a.set_ylim(0, 1.05)
    a.set_ylabel("probability (Wilson 95 %)")
    a.legend(fontsize=8)
    sim = table[table["outcome"] != "error"]
    data = [sim.loc[sim["variant"] == v, "max_abs_u"].dropna().to_numpy() for v in names]
    b.boxplot(data, whis=(5, 95), showfliers=False)
    b.set_yscale("log")
    b.axhline(30.0, color="k", ls="--", lw=0.8, label="thrust limit 30")
    b.set_xticks(x + 1, names, rotation=45, ha="right", fontsize=8)
    b.set_ylabel("peak commanded |u| (5-95 %)")
    b.legend(fontsize=8)
    fig.suptitle("Flight campaign: how often the bound holds, and the thrust the laws ask for")
    return fig


def stuck_rows(table, stuck_cols) -> list[list[str]]:
    """P(held | controllable) per variant for the runs without and with a stuck thruster."""
    rows = [["variant", "n ctrl, none stuck", "P(held)", "95 % interval",
             "n ctrl, one stuck", "P(held)", "95 % interval"]]  # fmt: skip
    sim = table[(table["outcome"] != "error") & table["controllable"]]
    n_stuck = (sim[stuck_cols] > 0).sum(axis=1)
    for v in dict.fromkeys(sim["variant"]):
        row = [v]
        for k in (0, 1):
            g = sim[(sim["variant"] == v) & (n_stuck == k)]
            held = int((g["outcome"] == "held").sum())
            lo, hi = wilson_interval(held, len(g))
            row += [str(len(g)), f"{held / len(g):.3f}" if len(g) else "-", f"{lo:.3f}–{hi:.3f}"]
        rows.append(row)
    return rows


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folder")
    p.add_argument("--static", default=None, help="copy the figures to this folder")
    p.add_argument("--figure", default=None, help="write the P(held) / peak-thrust figure here")
    args = p.parse_args(argv)
    table = read_runs(args.folder)
    held = held_probability(table).set_index("variant")
    counts = outcome_counts(table).set_index("variant")
    q = metric_quantiles(table, q=(0.5, 0.95, 1.0), metrics=["max_abs_u"]).set_index("variant")
    rows = [["variant", "n", "P(held)", "95 % interval", "n ctrl", "P(held | ctrl)",
             "95 % interval", *OUTCOMES[:-1], "error", "max abs(u) q50/q95/max"]]  # fmt: skip
    for v, r in held.iterrows():
        c = counts.loc[v]
        rows.append(
            [
                v,
                str(int(r["n"])),
                f"{r['p_held']:.3f}",
                f"{r['p_held_lo']:.3f}–{r['p_held_hi']:.3f}",
                str(int(r["n_controllable"])),
                f"{r['p_held_controllable']:.3f}",
                f"{r['p_held_controllable_lo']:.3f}–{r['p_held_controllable_hi']:.3f}",
                *[str(int(c[o])) for o in OUTCOMES[:-1]],
                str(int(c["error"])),
                "/".join(f"{q.loc[v, k]:.0f}" for k in ("q0.5", "q0.95", "q1")),
            ]
        )
    print(rst_table(rows))
    stuck_cols = [c for c in table.columns if c.startswith("fault.stuck[")]
    if stuck_cols:
        print()
        print(rst_table(stuck_rows(table, stuck_cols)))
    if args.figure:
        figure(table, held).savefig(args.figure, dpi=120, bbox_inches="tight")
        print("wrote", args.figure)
    if args.static:
        dest = Path(args.static)
        dest.mkdir(parents=True, exist_ok=True)
        for f in sorted(Path(args.folder).glob("*.png")):
            shutil.copy(f, dest / f.name)
            print("copied", dest / f.name)


if __name__ == "__main__":
    main()
