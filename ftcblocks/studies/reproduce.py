"""``ftcblocks reproduce``: the paper's Section 5 study, side by side with its numbers.

Runs the paper's scenario (:doc:`/model`) in the sampled-data model with the ILO and the TLO,
with and without the prescribed performance bound, then the same four loops under each
interpretation the paper forced; writes the figures (PNG), the tables (CSV) and
``report.md`` to one folder.

Run pieces are in :mod:`~ftcblocks.studies.paper_runs` (what is simulated),
:mod:`~ftcblocks.studies.paper_metrics` (criteria), :mod:`~ftcblocks.studies.paper_tables`,
:mod:`~ftcblocks.studies.paper_figures` and :mod:`~ftcblocks.studies.paper_report`.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Iterable
from pathlib import Path

from ..cli_options import positive_float
from ..names import DEPRECATED_ENGINES, ENGINES

# The runs, tables and figures are imported by the functions that make them, so that
# ``ftcblocks reproduce --help`` and its argument errors import nothing heavy.

__all__ = ["run", "add_parser", "QUICK_T_FINAL", "QUICK_VARIANTS", "TABLES"]

#: Horizon [s] of ``--quick`` (long enough for the as-printed run to lose its bound, ≈ 2.9 s).
QUICK_T_FINAL = 4.0
#: Variants of ``--quick``.
QUICK_VARIANTS = ("as-printed",)
#: Table names, written as ``<name>.csv``.
TABLES = (
    "rmse",
    "tracking_convergence",
    "observer_convergence",
    "observer_accuracy",
    "effort_bound",
    "claims",
    "variants",
)


def _variant_list(variants: bool | Iterable[str]) -> tuple[str, ...]:
    from .paper_runs import VARIANTS

    if variants is True:
        return VARIANTS
    if variants is False or variants is None:
        return ()
    if isinstance(variants, str):
        raise ValueError(
            f"variants must be True, False or a sequence of names from "
            f"{list(VARIANTS)}; got the string {variants!r}"
        )
    chosen = tuple(variants)
    unknown = [v for v in chosen if v not in VARIANTS]
    if unknown:
        raise ValueError(f"unknown variant(s) {unknown}; choose from {list(VARIANTS)}")
    return chosen


def _variant_notes(variants: tuple[str, ...]) -> dict[str, str]:
    from ..scenarios import scenario_variants

    sv = scenario_variants()
    notes = {"paper": sv["paper"].description + "; h = 1 ms (Ti = 20 steps)"}
    for v in variants:
        notes[v] = (
            "paper scenario at h = 0.5 ms (Ti = 40 steps)" if v == "h-half" else sv[v].description
        )
    return notes


def _write_figures(results: dict, out: Path, variants: tuple[str, ...]) -> dict[str, str]:
    from . import paper_figures as figs
    from .paper_runs import Case

    def frame(obs, ctrl, variant="paper"):
        return results[Case(variant, obs, ctrl)].frame

    made = {}
    ilo, tlo = frame("ilo", "ppb"), frame("tlo", "ppb")
    for i in range(3):
        made[f"fig{i + 1:02d}_dl{i + 1}_estimate"] = figs.observer_estimate_figure(ilo, tlo, i)
        made[f"fig{i + 4:02d}_dl{i + 1}_error"] = figs.observer_error_figure(ilo, tlo, i)
        made[f"fig{i + 7:02d}_tracking_{('roll', 'pitch', 'yaw')[i]}"] = figs.tracking_error_figure(
            ilo, frame("ilo", "backstepping"), i
        )
    made["fig10_thrust"] = figs.thrust_figure(ilo)
    if "as-printed" in variants:
        r = results[Case("as-printed", "ilo", "ppb")]
        v = r.violation
        made["fig11_as_printed_bound_loss"] = figs.bound_loss_figure(
            r.frame, t_loss=None if v is None else v.time, axis_lost=None if v is None else v.axis
        )
    return {name: figs.save(fig, out / f"{name}.png").name for name, fig in made.items()}


def run(
    out_dir: str | Path = "results/paper",
    *,
    t_final: float | None = None,
    engine: str | None = None,
    variants: bool | Iterable[str] = True,
    progress: bool | None = None,
    workers: int | None = None,
) -> dict:
    """Run the reproduction study and write its figures, tables and report.

    Parameters
    ----------
    out_dir : str or Path, optional
        Output folder (created), default ``results/paper``.
    t_final : float, optional
        Horizon [s] of every run (the scenario's 20 s if omitted).
    engine : {'compiled', 'interpreted', 'control'}, optional
        Simulation engine; default ``'compiled'`` (``'fast'``: deprecated, runs it).
    variants : bool or sequence of str, optional
        True: every variant of :data:`~ftcblocks.studies.paper_runs.VARIANTS`; False: the
        paper scenario only; or a sequence of variant names.
    progress : bool, optional
        Progress bar over the runs; None (default) shows it only on a terminal.
    workers : int, optional
        Processes for the interpreter's batches (default min(2, CPU count)).

    Returns
    -------
    dict
        ``tables`` (name → DataFrame), ``figures`` (name → file name), ``report`` (Path of
        report.md), ``runtime_s``, ``runs`` (Case → RunResult), ``summaries``, ``settings``.
    """
    from ..engines.api import resolve_engine
    from ..scenarios import scenario_variants
    from . import paper_tables as tabs
    from .paper_report import render_report
    from .paper_runs import default_engine, run_cases, study_cases

    start = time.perf_counter()
    engine = default_engine() if engine is None else engine
    engine = resolve_engine(engine)
    chosen = _variant_list(variants)
    horizon = scenario_variants()["paper"].t_final if t_final is None else float(t_final)
    if not horizon > 0:
        raise ValueError(f"t_final must be > 0 s; got {t_final!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)

    results = run_cases(
        study_cases(chosen), horizon, engine=engine, progress=progress, workers=workers
    )
    summaries = tabs.summarize(results, horizon)
    all_variants = ("paper", *chosen)
    tables = {
        "rmse": tabs.rmse_table(summaries),
        "tracking_convergence": tabs.tracking_convergence_table(summaries),
        "observer_convergence": tabs.observer_convergence_table(summaries),
        "observer_accuracy": tabs.observer_accuracy_table(summaries),
        "effort_bound": tabs.effort_bound_table(summaries),
        "claims": tabs.claims_table(summaries, all_variants),
        "variants": tabs.variants_table(summaries, all_variants),
    }
    for name, table in tables.items():
        table.to_csv(out / f"{name}.csv", index=False, float_format="%.6g")
    figures = _write_figures(results, out, chosen)
    settings = {
        "engine": engine,
        "t_final": f"{horizon:g} s",
        "h": "1 ms",
        "variants": ", ".join(chosen) or "none",
        "command": f"ftcblocks reproduce --out {out}"
        + ("" if t_final is None else f" --t-final {horizon:g}"),
    }
    runtime = time.perf_counter() - start
    report = out / "report.md"
    report.write_text(
        render_report(
            tables=tables,
            figures=figures,
            settings=settings,
            runtime_s=runtime,
            variant_notes=_variant_notes(chosen),
        )
    )
    return {
        "tables": tables,
        "figures": figures,
        "report": report,
        "runtime_s": runtime,
        "runs": results,
        "summaries": summaries,
        "settings": settings,
    }


def _main(args: argparse.Namespace) -> int:
    t_final = args.t_final
    variants: bool | tuple[str, ...] = True
    if args.quick:
        t_final = QUICK_T_FINAL if t_final is None else t_final
        variants = QUICK_VARIANTS
    # A bad value raises ValueError: ftcblocks.cli.main reports it in one line (exit 2).
    res = run(args.out, t_final=t_final, engine=args.engine, variants=variants)
    print(tabs_summary(res))
    print(
        f"wrote {res['report']} and {len(res['tables'])} tables, "
        f"{len(res['figures'])} figures to {args.out}"
    )
    print(f"study runtime: {res['runtime_s']:.1f} s")
    return 0


def tabs_summary(res: dict) -> str:
    """The claims table in one word per cell (yes / no / partly / n/a); details in the report.

    Parameters
    ----------
    res : dict
        Return value of :func:`run`.
    """
    claims = res["tables"]["claims"].set_index("variant")
    short = claims.apply(lambda col: col.str.split(r"[ :]", n=1, regex=True).str[0])
    return "claims (details in report.md):\n" + short.to_string()


def add_parser(subparsers) -> None:
    """Register ``reproduce`` on an argparse sub-parser collection.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        From ``ArgumentParser.add_subparsers``.
    """
    p = subparsers.add_parser(
        "reproduce",
        help="reproduce the paper's Section 5 study",
        description="Run the paper's scenario (ILO/TLO, with/without PPB) and every "
        "interpretation variant; write figures, CSV tables and report.md.",
    )
    p.add_argument("--out", default="results/paper/", help="output folder")
    p.add_argument("--t-final", type=positive_float, default=None, help="horizon [s] (default 20)")
    p.add_argument(
        "--quick",
        action="store_true",
        help=f"short check: {QUICK_T_FINAL:g} s horizon, variants {', '.join(QUICK_VARIANTS)} only",
    )
    p.add_argument(
        "--engine",
        default=None,
        choices=[*ENGINES, *DEPRECATED_ENGINES],
        help="simulation engine (default: compiled)",
    )
    p.set_defaults(func=_main)
