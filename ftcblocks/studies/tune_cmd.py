"""``ftcblocks tune``: tune loop parameters against a campaign's statistics (Optuna)."""

from __future__ import annotations

import argparse

from ..cli_options import nonnegative_int, positive_int

__all__ = ["run", "add_parser"]


def run(
    config: str,
    out_dir: str,
    *,
    trials: int | None = None,
    runs: int | None = None,
    seed: int | None = None,
    workers: int = 1,
    scheduler: str = "inproc",
    progress: bool | None = None,
) -> dict:
    """Run (or resume) the tuning study of ``config`` into ``out_dir``.

    Parameters
    ----------
    config : str
        Tuning TOML file (schema: the docs, *Tuning*).
    out_dir : str
        Output folder (an existing one is resumed).
    trials : int, optional
        Trials the study should hold (the file's if omitted).
    runs : int, optional
        Runs of the last rung (the file's if omitted).
    seed : int, optional
        Tuning seed (the campaign's if omitted).
    workers : int, optional
        Tuner processes (``inproc``), or the workers of each trial's runs.
    scheduler : str, optional
        Where a trial's runs execute.
    progress : bool, optional
        Progress bar (default: when stderr is a terminal).

    Returns
    -------
    dict
        :func:`~ftcblocks.tuning.run.run_tuning`'s result.
    """
    from ..tuning import load_tuning, run_tuning

    return run_tuning(
        load_tuning(config),
        out_dir,
        trials=trials,
        runs=runs,
        seed=seed,
        workers=workers,
        scheduler=scheduler,
        progress=progress,
    )


def _main(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    res = run(
        args.config,
        args.out,
        trials=args.trials,
        runs=args.runs,
        seed=args.seed,
        workers=args.workers,
        scheduler=args.scheduler,
    )
    trials = res["trials"]
    print(f"{len(trials)} trials in {args.out}/study.db ({res['wall_time']:.1f} s); files:")
    for f in res["files"]:
        print("  ", f)
    val = res["validation"]
    if val is not None:
        for name in ("baseline", "best"):
            e = val[name]
            print(
                f"  {name}: P(held | controllable) = {e['p_held_controllable']:.3f} "
                f"(lower bound {e['lower_bound']:.3f}) on the held-out seed {val['holdout_seed']}"
            )
    return 0


def add_parser(subparsers) -> None:
    """Register ``tune`` on an argparse sub-parser collection."""
    from ..cli_options import SCHEDULERS

    p = subparsers.add_parser(
        "tune",
        help="tune loop parameters against a campaign's statistics",
        description="Tune loop parameters with Optuna against a campaign's P(held | "
        "controllable) and thrust; study.db, trials.parquet, best.toml, validation.json and "
        "report.md in --out (an existing study is resumed).",
    )
    p.add_argument("config", help="tuning TOML file")
    p.add_argument("--out", required=True, help="output folder (an existing study is resumed)")
    p.add_argument("--trials", type=positive_int, default=None, help="trials the study holds")
    p.add_argument("--runs", type=positive_int, default=None, help="runs of the last rung")
    p.add_argument("--seed", type=nonnegative_int, default=None, help="tuning seed")
    p.add_argument(
        "--workers", type=positive_int, default=1,
        help="tuner processes (inproc) or workers of each trial's runs",
    )  # fmt: skip
    p.add_argument(
        "--scheduler",
        default="inproc",
        help=f"{' | '.join(SCHEDULERS)} | a Dask scheduler ADDRESS (tcp://host:port)",
    )
    p.set_defaults(
        func=_main,
        on_interrupt="finished trials and runs are saved; the same command resumes the study",
    )
