"""``ftcblocks campaign``: run a fault campaign from a TOML file and write its report."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from ..cli_options import SCHEDULERS, nonnegative_int, positive_int

__all__ = ["run", "add_parser"]


def run(
    config: str | Path,
    out_dir: str | Path,
    *,
    runs: int | None = None,
    seed: int | None = None,
    workers: int = 1,
    scheduler: str = "inproc",
    progress: bool | None = None,
    worst: bool = True,
) -> dict:
    """Run (or resume) the campaign of ``config`` into ``out_dir`` and write its report.

    Parameters
    ----------
    config : str or Path
        Campaign TOML file (schema: ``docs/campaigns.rst``).
    out_dir : str or Path
        Output folder: ``runs/`` (Parquet chunks, one table), ``summary.json``, figures.
    runs : int, optional
        Runs per variant (the file's if omitted).
    seed : int, optional
        Seed (the file's if omitted).
    workers : int, optional
        Worker processes (``processes`` and ``dask``).
    scheduler : str, optional
        ``'inproc'``, ``'processes'``, ``'dask'`` or a Dask scheduler address.
    progress : bool, optional
        Progress bar (default: when stderr is a terminal).
    worst : bool, optional
        Re-run and plot the worst cases at full resolution.

    Returns
    -------
    dict
        ``table`` (the run table), ``files`` (the report's files), ``wall_time`` [s].
    """
    from ..campaigns import load_campaign, run_campaign
    from ..campaigns.report import write_report

    campaign = load_campaign(config)
    if runs is not None:
        campaign = campaign.with_(runs=runs)
    if seed is not None:
        campaign = campaign.with_seed(seed)
    start = time.perf_counter()
    table = run_campaign(campaign, out_dir, scheduler=scheduler, workers=workers, progress=progress)
    wall = time.perf_counter() - start
    files = write_report(table, campaign, out_dir, worst=worst)
    return {"table": table, "files": files, "wall_time": wall}


def _main(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    # A bad file or value raises ValueError (an unreachable scheduler OSError): reported in
    # one line on stderr by ftcblocks.cli.main (exit 2); Ctrl-C there too (exit 130).
    res = run(
        args.config,
        args.out,
        runs=args.runs,
        seed=args.seed,
        workers=args.workers,
        scheduler=args.scheduler,
        worst=not args.no_worst,
    )
    table = res["table"]
    print(f"{len(table)} runs in {args.out}/runs ({res['wall_time']:.1f} s); report:")
    for f in res["files"]:
        print("  ", f)
    sim = table[table["status"] != "error"]
    for name, sub in sim.groupby("variant", sort=False):
        line = f"  {name}: bound held in {sub['bound_held'].mean():.1%} of {len(sub)} runs"
        ctrl = sub[sub["controllable"]] if "controllable" in sub else sub.iloc[:0]
        if len(ctrl) and len(ctrl) < len(sub):
            line += f"; {(ctrl['outcome'] == 'held').mean():.1%} of the {len(ctrl)} controllable"
        print(line)
    n_err = int((table["status"] == "error").sum())
    if n_err:
        print(f"  {n_err} run(s) raised; see the 'message' column")
    return 0


def add_parser(subparsers) -> None:
    """Register ``campaign`` on an argparse sub-parser collection."""
    p = subparsers.add_parser(
        "campaign",
        help="run a Monte Carlo fault campaign from a TOML file",
        description="Run (or resume) a fault campaign: runs/ (Parquet chunks), "
        "summary.json and figures in --out.",
    )
    p.add_argument("config", help="campaign TOML file")
    p.add_argument("--out", required=True, help="output folder (an existing one is resumed)")
    p.add_argument("--runs", type=positive_int, default=None, help="runs per variant")
    p.add_argument("--seed", type=nonnegative_int, default=None, help="seed of the draws")
    p.add_argument("--workers", type=positive_int, default=1, help="worker processes")
    p.add_argument(
        "--scheduler",
        default="inproc",
        help=f"{' | '.join(SCHEDULERS)} | a Dask scheduler ADDRESS (tcp://host:port)",
    )
    p.add_argument("--no-worst", action="store_true", help="skip re-running the worst cases")
    p.set_defaults(
        func=_main,
        on_interrupt="the finished chunks are saved; the same command resumes the campaign",
    )
