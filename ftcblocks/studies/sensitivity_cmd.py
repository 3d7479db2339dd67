"""``ftcblocks sensitivity``: Sobol indices of a campaign's outcomes (Saltelli design)."""

from __future__ import annotations

import argparse

from ..cli_options import nonnegative_int, positive_int

__all__ = ["add_parser"]


def _main(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from ..campaigns import load_campaign
    from ..sensitivity import run_sensitivity

    res = run_sensitivity(
        load_campaign(args.config),
        args.out,
        n=args.n,
        seed=args.seed,
        variant=args.variant,
        scheduler=args.scheduler,
        workers=args.workers,
    )
    print(f"{len(res['table'])} runs in {args.out}/campaign; files:")
    for f in res["files"]:
        print("  ", f)
    top = res["indices"].dropna().sort_values("ST", ascending=False)
    top = top.groupby("outcome", sort=False).head(1)
    for r in top.itertuples():
        print(f"  {r.outcome}: largest total index {r.parameter} ST = {r.ST:.3f} ± {r.ST_conf:.3f}")
    return 0


def add_parser(subparsers) -> None:
    """Register ``sensitivity`` on an argparse sub-parser collection."""
    from ..cli_options import SCHEDULERS

    p = subparsers.add_parser(
        "sensitivity",
        help="Sobol indices of campaign outcomes (Saltelli design, SALib)",
        description="Replace a campaign's random draws with a Saltelli design, run it "
        "(resumable) and write first-order and total Sobol indices of min_margin, max_abs_u "
        "and loss_time with 95 % intervals: sobol.csv, sobol.png, report.md in --out.",
    )
    p.add_argument("config", help="campaign TOML file (random dispersions only)")
    p.add_argument("--out", required=True, help="output folder (an existing one is resumed)")
    p.add_argument("--n", type=positive_int, default=64, help="base sample size N (power of 2)")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="scrambling seed")
    p.add_argument("--variant", default=None, help="variant analysed (default: the first)")
    p.add_argument("--workers", type=positive_int, default=1, help="worker processes")
    p.add_argument(
        "--scheduler",
        default="inproc",
        help=f"{' | '.join(SCHEDULERS)} | a Dask scheduler ADDRESS (tcp://host:port)",
    )
    p.set_defaults(
        func=_main, on_interrupt="finished chunks are saved; the same command resumes the design"
    )
