"""Sobol sensitivity indices of campaign outcomes with respect to the dispersed parameters.

A campaign's random dispersions define the input distributions; a Saltelli design
(:func:`SALib.sample.sobol.sample`, Sobol' sequence, N·(D + 2) runs without second-order
terms) replaces the random draws with explicit rows
(:class:`~ftcblocks.campaigns.dispersions.Dispersions` ``design``), the campaign runner
simulates them (resumable, in chunks), and :func:`SALib.analyze.sobol.analyze` gives
first-order (S1) and total (ST) indices with bootstrap confidence intervals
(Saltelli et al. 2010, *Comput. Phys. Commun.* 181, 259–270; Jansen's total-effect
estimator).

Outcomes (run-table columns): ``min_margin`` (smallest distance to the prescribed band,
negative past a loss), ``max_abs_u`` (peak commanded thrust), and ``loss_time`` with a run
that keeps its bound counted as losing it at the horizon (t_final): the loss time is
censored there, which the index then reads as "lost later or never".
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from .campaigns import Campaign
from .campaigns.dispersions import (
    Dispersions,
    LogUniform,
    Normal,
    TruncatedNormal,
    Uniform,
    column_names,
)

__all__ = [
    "OUTCOMES",
    "sobol_problem",
    "saltelli_campaign",
    "sobol_analysis",
    "sobol_indices",
    "plot_sobol",
    "run_sensitivity",
]

#: Outcomes analysed by default.
OUTCOMES = ("min_margin", "max_abs_u", "loss_time")


def _entries(campaign: Campaign) -> tuple[dict, list]:
    """Problem variables: one per dispersed entry (name, SALib dist, bounds, log?)."""
    loop = campaign.build_loop(campaign.variants[0])
    base = campaign.base_params(loop)
    disp = campaign.dispersions
    if disp.grid.axes or disp.design:
        raise ValueError(
            "Sobol indices need a campaign of random dispersions only (no [grid], no design)"
        )
    names, dists, bounds, logs, keys = [], [], [], [], []
    for name, (key_group, dist) in disp.random.items():
        if len(key_group) > 1:
            raise ValueError(
                f"dispersion {name!r} ties several keys to one draw; Sobol indices need "
                "one key per dispersion"
            )
        key = key_group[0]
        shape = () if key.index is not None else np.shape(base[key.base])
        cols = column_names(key, shape)

        def arg(v, shape=shape):
            return np.broadcast_to(np.asarray(v, float), shape).reshape(-1)

        for j, col in enumerate(cols):
            if isinstance(dist, Uniform):
                dists.append("unif")
                bounds.append([float(arg(dist.low)[j]), float(arg(dist.high)[j])])
                logs.append(False)
            elif isinstance(dist, LogUniform):
                dists.append("unif")
                bounds.append([float(np.log(arg(dist.low)[j])), float(np.log(arg(dist.high)[j]))])
                logs.append(True)
            elif isinstance(dist, TruncatedNormal):
                dists.append("truncnorm")
                bounds.append([float(arg(dist.low)[j]), float(arg(dist.high)[j]),
                               float(arg(dist.mean)[j]), float(arg(dist.std)[j])])  # fmt: skip
                logs.append(False)
            elif isinstance(dist, Normal):
                if float(arg(dist.std)[j]) <= 0:
                    raise ValueError(f"{col!r}: a normal with std 0 is not a dispersed input")
                dists.append("norm")
                bounds.append([float(arg(dist.mean)[j]), float(arg(dist.std)[j])])
                logs.append(False)
            else:
                raise ValueError(
                    f"dispersion {name!r} ({dist.name}) has no Sobol design here; use "
                    "uniform, log_uniform, normal or truncated_normal"
                )
            names.append(col)
            keys.append(col)
    if not names:
        raise ValueError("the campaign disperses nothing: Sobol indices need [dispersions]")
    problem = {"num_vars": len(names), "names": names, "bounds": bounds, "dists": dists}
    return problem, logs


def sobol_problem(campaign: Campaign) -> dict:
    """The SALib problem of a campaign's random dispersions (one variable per entry).

    Parameters
    ----------
    campaign : Campaign
        A campaign with random dispersions only.

    Returns
    -------
    dict
        SALib's problem (``num_vars``, ``names``, ``bounds``, ``dists``) plus ``log``: which
        variables are sampled as logarithms (log-uniform dispersions).
    """
    problem, logs = _entries(campaign)
    return {**problem, "log": logs}


def saltelli_campaign(campaign: Campaign, n: int, *, seed: int = 0) -> tuple[Campaign, dict]:
    """The campaign with its random draws replaced by a Saltelli design of base size ``n``.

    Parameters
    ----------
    campaign : Campaign
        A campaign with random dispersions only.
    n : int
        Base sample size N (a power of 2); runs = N·(D + 2).
    seed : int, optional
        Scrambling seed of the Sobol' sequence.

    Returns
    -------
    (Campaign, dict)
        The design campaign (runs = design rows) and the problem.
    """
    from SALib.sample import sobol as sobol_sample

    if isinstance(n, bool) or int(n) != n or n < 2 or (int(n) & (int(n) - 1)):
        raise ValueError(f"n must be a power of 2 >= 2 (Sobol' sequence); got {n!r}")
    problem = sobol_problem(campaign)
    salib = {k: problem[k] for k in ("num_vars", "names", "bounds", "dists")}
    x = sobol_sample.sample(salib, int(n), calc_second_order=False, seed=int(seed))
    x = np.where(np.array(problem["log"])[None, :], np.exp(x), x)
    design = {name: x[:, j] for j, name in enumerate(problem["names"])}
    disp = Dispersions(random={}, grid=campaign.dispersions.grid, seed=campaign.dispersions.seed,
                       design=design)  # fmt: skip
    return replace(campaign, dispersions=disp, runs=int(x.shape[0])), problem


def sobol_analysis(
    problem: dict, y: np.ndarray, *, confidence: float = 0.95, seed: int = 0
) -> pd.DataFrame:
    """First-order and total Sobol indices of one output with confidence half-widths.

    Parameters
    ----------
    problem : dict
        The SALib problem (``names``, ``bounds``, ...; extra keys ignored).
    y : ndarray
        The output at the design's rows, in order (finite).
    confidence : float, optional
        Level of the bootstrap intervals.
    seed : int, optional
        Seed of the bootstrap.

    Returns
    -------
    DataFrame
        ``parameter``, ``S1``, ``S1_conf``, ``ST``, ``ST_conf`` (half-widths); NaN for an
        output that is constant over the design (no variance to apportion).
    """
    from SALib.analyze import sobol as sobol_analyze

    y = np.asarray(y, float)
    if not np.all(np.isfinite(y)):
        raise ValueError(f"the output has {int(np.sum(~np.isfinite(y)))} non-finite values")
    if np.ptp(y) == 0:
        # A constant output has no variance to apportion: the indices are undefined.
        nan = np.full(len(problem["names"]), np.nan)
        return pd.DataFrame({"parameter": problem["names"], "S1": nan, "S1_conf": nan,
                             "ST": nan, "ST_conf": nan})  # fmt: skip
    salib = {k: problem[k] for k in ("num_vars", "names", "bounds") if k in problem}
    if "dists" in problem:
        salib["dists"] = problem["dists"]
    res = sobol_analyze.analyze(
        salib, y, calc_second_order=False, conf_level=confidence, seed=seed
    )
    return pd.DataFrame(
        {
            "parameter": problem["names"],
            "S1": res["S1"],
            "S1_conf": res["S1_conf"],
            "ST": res["ST"],
            "ST_conf": res["ST_conf"],
        }
    )


def sobol_indices(
    table: pd.DataFrame,
    problem: dict,
    *,
    outcomes: Sequence[str] = OUTCOMES,
    t_final: float,
    confidence: float = 0.95,
    seed: int = 0,
) -> pd.DataFrame:
    """Sobol indices of campaign outcomes from a design campaign's run table.

    Parameters
    ----------
    table : DataFrame
        One variant's run table, runs 0..R−1 of the design.
    problem : dict
        From :func:`saltelli_campaign`.
    outcomes : sequence of str, optional
        Run-table columns.
    t_final : float
        Horizon: a run that keeps its bound loses it "at t_final" for ``loss_time``.
    confidence : float, optional
        Level of the intervals.
    seed : int, optional
        Bootstrap seed.

    Returns
    -------
    DataFrame
        ``outcome`` then :func:`sobol_analysis`'s columns.
    """
    t = table.sort_values("run")
    n_err = int((t["status"] == "error").sum())
    if n_err:
        raise ValueError(
            f"{n_err} run(s) raised (status 'error'); a Saltelli design has no estimator with "
            "holes — see their messages"
        )
    frames = []
    for col in outcomes:
        if col not in t:
            raise ValueError(f"no column {col!r} in the run table")
        y = t[col].to_numpy(float)
        if col == "loss_time":
            y = np.where(np.isnan(y), float(t_final), y)
        frame = sobol_analysis(problem, y, confidence=confidence, seed=seed)
        frame.insert(0, "outcome", col)
        frames.append(frame)
    return pd.concat(frames, ignore_index=True)


def plot_sobol(indices: pd.DataFrame):
    """Bar charts of S1 and ST with their intervals, one panel per outcome.

    Parameters
    ----------
    indices : DataFrame
        From :func:`sobol_indices`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    outs = list(dict.fromkeys(indices["outcome"]))
    fig, axes = plt.subplots(1, len(outs), figsize=(4.5 * len(outs), 3.8), squeeze=False)
    for ax, out in zip(axes[0], outs, strict=True):
        sub = indices[indices["outcome"] == out]
        x = np.arange(len(sub))
        ax.bar(x - 0.2, sub["S1"], 0.4, yerr=sub["S1_conf"], capsize=3, label="S1 (first order)")
        ax.bar(x + 0.2, sub["ST"], 0.4, yerr=sub["ST_conf"], capsize=3, label="ST (total)")
        ax.set_xticks(x, sub["parameter"], rotation=45, ha="right", fontsize=8)
        ax.set_title(out)
        ax.axhline(0, color="0.6", lw=0.8)
        if not np.isfinite(sub[["S1", "ST"]].to_numpy(float)).any():
            # Said on the panel, not left as an empty chart that reads as "zero".
            ax.text(0.5, 0.5, "constant over the design:\nindices undefined", ha="center",
                    va="center", transform=ax.transAxes, fontsize=9, color="0.3",
                    bbox={"facecolor": "white", "edgecolor": "none"})  # fmt: skip
            ax.set_yticks([])
    axes[0][0].set_ylabel("Sobol index (95 % interval)")
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def run_sensitivity(
    campaign: Campaign,
    out_dir: str | Path,
    *,
    n: int = 64,
    seed: int = 0,
    variant: str | None = None,
    outcomes: Sequence[str] = OUTCOMES,
    scheduler: str = "inproc",
    workers: int = 1,
    progress: bool | None = None,
) -> dict:
    """Run (or resume) a Saltelli design of a campaign and write its Sobol indices.

    Parameters
    ----------
    campaign : Campaign
        A campaign with random dispersions only.
    out_dir : str or Path
        Output folder: ``campaign/`` (the design's runs, resumable), ``sobol.csv``,
        ``sobol.png``, ``report.md``.
    n : int, optional
        Base sample size N (power of 2).
    seed : int, optional
        Scrambling seed of the design.
    variant : str, optional
        The variant analysed (default the first).
    outcomes : sequence of str, optional
        Run-table columns analysed.
    scheduler, workers : optional
        Where the runs execute (:func:`~ftcblocks.campaigns.run_campaign`).
    progress : bool, optional
        Progress bar.

    Returns
    -------
    dict
        ``indices`` (DataFrame), ``problem``, ``files``.
    """
    import matplotlib.pyplot as plt

    from .campaigns import run_campaign

    names = [v.name for v in campaign.variants]
    vname = variant or names[0]
    if vname not in names:
        raise ValueError(f"variant {vname!r} is not one of {names}")
    camp = campaign.with_(variants=tuple(v for v in campaign.variants if v.name == vname))
    design, problem = saltelli_campaign(camp, n, seed=seed)
    out = Path(out_dir)
    table = run_campaign(design, out / "campaign", scheduler=scheduler, workers=workers,
                         progress=progress)  # fmt: skip
    indices = sobol_indices(table, problem, outcomes=outcomes, t_final=design.t_final)
    out.mkdir(parents=True, exist_ok=True)
    files = [out / "sobol.csv", out / "sobol.png", out / "report.md"]
    indices.to_csv(files[0], index=False)
    fig = plot_sobol(indices)
    fig.savefig(files[1], dpi=110)
    plt.close(fig)
    top = indices.dropna().sort_values("ST", ascending=False)
    top = top.groupby("outcome", sort=False).head(3)
    lines = [
        f"# Sobol indices of campaign `{campaign.name}`, variant `{vname}`",
        "",
        f"Saltelli design (Sobol' sequence, scrambling seed {seed}), base size N = {n}, "
        f"D = {problem['num_vars']} dispersed entries, {design.runs} runs; first-order (S1) "
        "and total (ST) indices, 95 % bootstrap intervals (SALib). A run that keeps its "
        f"bound counts as losing it at t_final = {design.t_final:g} s for `loss_time`.",
        "",
        "| outcome | parameter | S1 | ± | ST | ± |",
        "|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {r.outcome} | `{r.parameter}` | {r.S1:.3f} | {r.S1_conf:.3f} | {r.ST:.3f} | "
        f"{r.ST_conf:.3f} |"
        for r in indices.itertuples()
    ]
    const = sorted(set(indices.loc[indices["S1"].isna(), "outcome"]))
    if const:
        lines += ["", f"Constant over the design (indices undefined, NaN): {', '.join(const)}."]
    lines += ["", "Largest total indices per outcome:", ""]
    lines += [f"- {r.outcome}: `{r.parameter}` ST = {r.ST:.3f} ± {r.ST_conf:.3f}"
              for r in top.itertuples()]  # fmt: skip
    lines += ["", "![Sobol indices](sobol.png)", ""]
    files[2].write_text("\n".join(lines))
    return {"indices": indices, "problem": problem, "files": files, "table": table}
