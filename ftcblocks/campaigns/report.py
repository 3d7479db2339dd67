"""A finished campaign's summary (``summary.json``) and figures, written to its folder."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd

from .spec import Campaign
from .stats import (
    QUANTILE_DEFINITION,
    bound_probability,
    failure_map,
    held_probability,
    metric_quantiles,
    outcome_counts,
)
from .summary import metric_definitions

__all__ = ["grid_columns", "runs_per_variant", "summarize", "markdown_report", "write_report"]


def runs_per_variant(table: pd.DataFrame) -> dict[str, int]:
    """How many runs of each variant the table holds (what a report summarises).

    Parameters
    ----------
    table : DataFrame
        A run table.
    """
    counts = table.groupby("variant", sort=False).size()
    return {str(v): int(n) for v, n in counts.items()}


def _runs_text(table: pd.DataFrame) -> str:
    counts = runs_per_variant(table)
    if len(set(counts.values())) == 1:
        return f"{next(iter(counts.values()))} runs per variant"
    return "runs per variant: " + ", ".join(f"{v} {n}" for v, n in counts.items())


def grid_columns(campaign: Campaign) -> list[str]:
    """One run-table column per grid axis (its first key, e.g. ``'fault.effectiveness[3]'``).

    Parameters
    ----------
    campaign : Campaign
        The campaign.
    """
    return [keys[0].text for keys, _ in campaign.dispersions.grid.axes.values()]


def _clean(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_clean(v) for v in value]
    return value


def _timing(out: Path) -> dict:
    path = out / "timing.jsonl"
    if not path.exists():
        return {}
    lines = [json.loads(x) for x in path.read_text().splitlines() if x.strip()]
    runs = sum(x["runs"] for x in lines)
    wall = sum(x["wall_time"] for x in lines)
    return {
        "chunks": len(lines),
        "runs": runs,
        "worker_seconds": wall,
        "seconds_per_run": wall / runs if runs else None,
    }


def summarize(table: pd.DataFrame, campaign: Campaign, *, out_dir=None) -> dict:
    """The campaign's headline numbers, JSON-ready.

    Parameters
    ----------
    table : DataFrame
        The run table.
    campaign : Campaign
        The campaign.
    out_dir : str or Path, optional
        Its folder (for the timing of its chunks).
    """
    prob = bound_probability(table)
    status = table.groupby(["variant", "status"], sort=False).size().unstack(fill_value=0)
    quant = metric_quantiles(table)
    out = {
        "campaign": campaign.describe(),
        "runs_per_variant": runs_per_variant(table),
        "bound_probability": prob.to_dict(orient="records"),
        "status_counts": {v: {k: int(n) for k, n in row.items()} for v, row in status.iterrows()},
        "quantiles": quant.to_dict(orient="records"),
        "definitions": {
            **metric_definitions(campaign.metrics, campaign.t_final),
            "p": "fraction of the simulated runs (status not 'error') with bound_held",
            "p_lo, p_hi": "Wilson score 95 % interval of p",
            "quantile": QUANTILE_DEFINITION,
            "loss_time_median": "median (quantile 0.5) of loss_time over the runs that lost "
            "the bound",
        },
    }
    cols = grid_columns(campaign)
    if cols:
        out["grid"] = {
            col: bound_probability(table, by=["variant", col]).to_dict(orient="records")
            for col in cols
        }
    if _has_outcomes(table):
        out["held_probability"] = held_probability(table).to_dict(orient="records")
        out["outcome_counts"] = outcome_counts(table).to_dict(orient="records")
        out["definitions"].update(
            {
                "p_held": "fraction of the simulated runs whose outcome is 'held'",
                "p_held_controllable": "the same among the runs with controllable = True "
                "(P(held | controllable))",
                "p_held_lo, p_held_hi, p_held_controllable_lo, p_held_controllable_hi": (
                    "Wilson score 95 % intervals"
                ),
            }
        )
    if out_dir is not None:
        out["timing"] = _timing(Path(out_dir))
    return _clean(out)


def _has_outcomes(table: pd.DataFrame) -> bool:
    # A folder written before the outcome columns existed is still summarised (without them).
    return {"outcome", "controllable"} <= set(table.columns)


def _fmt(frame: pd.DataFrame) -> str:
    """A DataFrame as a Markdown table (no extra dependency)."""
    cols = list(frame.columns)
    lines = ["| " + " | ".join(map(str, cols)) + " |", "|" + "---|" * len(cols)]
    for _, row in frame.iterrows():
        cells = [f"{v:.3g}" if isinstance(v, float) else str(v) for v in row]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def markdown_report(table: pd.DataFrame, campaign: Campaign, figures: list[str]) -> str:
    """The campaign report: how often each variant keeps its bound, overall and along each
    grid axis, where it fails, and the figures.

    Parameters
    ----------
    table : DataFrame
        The run table.
    campaign : Campaign
        The campaign.
    figures : list of str
        File names of the figures (linked at the end).
    """
    prob = bound_probability(table)
    keep = ["variant", "n", "held", "p", "p_lo", "p_hi", "n_error", "loss_time_median"]
    parts = [
        f"# Campaign {campaign.name}",
        "",
        f"{_runs_text(table)} in the table, horizon {campaign.t_final:g} s, seed "
        f"{campaign.dispersions.seed}, engine {campaign.engine!r}; every variant runs the same "
        "draws.  p: fraction of the simulated runs that kept the prescribed bound over the "
        "whole horizon, with its Wilson 95 % interval [p_lo, p_hi]; runs that raised "
        "(n_error) are left out.  Every quantile and median here (loss_time_median, "
        f"q0.5, ...) is one definition: the {QUANTILE_DEFINITION}; loss_time_median is "
        "over the runs that lost the bound, as q0.5 of loss_time.",
        "",
        "## Probability that the bound holds",
        "",
        _fmt(prob[keep]),
    ]
    for col in grid_columns(campaign):
        by = bound_probability(table, by=["variant", col])
        wide = by.pivot_table(index=col, columns="variant", values="p", sort=False)
        wide = wide[[v for v in dict.fromkeys(table["variant"]) if v in wide.columns]]
        parts += ["", f"## P(bound held) against {col}", "", _fmt(wide.reset_index())]
    sim = table[table["status"] != "error"]
    status = sim.groupby(["variant", "status"], sort=False).size().unstack(fill_value=0)
    parts += ["", "## Status", "", _fmt(status.reset_index())]
    if _has_outcomes(table):
        held = held_probability(table)
        parts += [
            "",
            "## Outcome classes and P(held | controllable)",
            "",
            "held: the bound kept to the horizon; bound_lost: the band left, |e| <= pi; "
            "tumbling: |e| > pi on some axis; diverged: a state diverged.  controllable: "
            "J Lambda_eff of rank 3 over the whole run (smallest singular value sigma_min "
            "above 1e-6 sigma_1(J)); the uncontrollable runs fail whatever the controller "
            "does.  Intervals: Wilson 95 %.",
            "",
            _fmt(outcome_counts(table)),
            "",
            _fmt(held),
        ]
    q = metric_quantiles(
        table, metrics=[m for m in ("min_margin", "loss_time", "max_abs_u") if m in table]
    )
    parts += ["", "## Quantiles", "", _fmt(q)]
    parts += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figures]
    return "\n".join(parts) + "\n"


def write_report(
    table: pd.DataFrame, campaign: Campaign, out_dir, *, worst: bool = True
) -> list[Path]:
    """Write ``summary.json``, the figures (PNG) and ``report.md``; returns the files.

    Parameters
    ----------
    table : DataFrame
        The run table.
    campaign : Campaign
        The campaign.
    out_dir : str or Path
        Its folder.
    worst : bool, optional
        Also re-run the worst cases at full resolution and plot them.
    """
    import matplotlib.pyplot as plt

    from . import figures
    from .runner import read_trajectories

    out = Path(out_dir)
    written = []
    path = out / "summary.json"
    path.write_text(json.dumps(summarize(table, campaign, out_dir=out), indent=2))
    written.append(path)

    def save(fig, name):
        p = out / name
        fig.savefig(p, dpi=120, bbox_inches="tight")
        plt.close(fig)
        written.append(p)

    cols = grid_columns(campaign)
    for i, col in enumerate(cols):
        prob = bound_probability(table, by=["variant", col])
        save(figures.probability_figure(prob, col), f"probability_axis{i}.png")
    if len(cols) >= 2:
        cells = failure_map(table, cols[0], cols[1])
        save(figures.failure_map_figure(cells, cols[0], cols[1]), "failure_map.png")
    traj = read_trajectories(out)
    if traj is not None and all(f"{b}[0]" in traj for b in ("e", "bound_lo", "bound_hi")):
        save(figures.envelope_figure(traj), "envelopes.png")
    if worst:
        save(figures.worst_cases_figure(campaign, table), "worst_cases.png")
    md = out / "report.md"
    md.write_text(markdown_report(table, campaign, [p.name for p in written if p.suffix == ".png"]))
    written.append(md)
    return written
