"""The flight campaign's table for the docs, from a finished campaign folder.

    python analysis/flight_table.py results/flight [--static docs/_static/flight]

Prints an RST table per variant: runs simulated, P(held) and P(held | controllable) with
their Wilson 95 % intervals, the outcome counts and the quantiles of the peak commanded
thrust ``max_abs_u``; with ``--static`` copies the report's figures there.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from ftcblocks.campaigns import read_runs
from ftcblocks.campaigns.stats import held_probability, metric_quantiles, outcome_counts
from ftcblocks.outcomes import OUTCOMES


def rst_table(rows: list[list[str]]) -> str:
    """A simple RST table (first row the header)."""
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    rule = "  ".join("=" * w for w in widths)
    fmt = [("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True))).rstrip() for r in rows]
    return "\n".join([rule, fmt[0], rule, *fmt[1:], rule])


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folder")
    p.add_argument("--static", default=None, help="copy the figures to this folder")
    args = p.parse_args(argv)
    table = read_runs(args.folder)
    held = held_probability(table).set_index("variant")
    counts = outcome_counts(table).set_index("variant")
    q = metric_quantiles(table, q=(0.5, 0.95, 1.0), metrics=["max_abs_u"]).set_index("variant")
    rows = [["variant", "n", "P(held)", "95 % interval", "n ctrl", "P(held | ctrl)",
             "95 % interval", *OUTCOMES[:-1], "error", "max |u| q50/q95/max"]]  # fmt: skip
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
    if args.static:
        dest = Path(args.static)
        dest.mkdir(parents=True, exist_ok=True)
        for f in sorted(Path(args.folder).glob("*.png")):
            shutil.copy(f, dest / f.name)
            print("copied", dest / f.name)


if __name__ == "__main__":
    main()
