"""Figures of a campaign: failure maps, bound probability against severity, quantile
envelopes of the tracking error against the prescribed band, and the worst cases.

Each function takes the data (run table, :func:`~ftcblocks.campaigns.stats.failure_map`
frame, trajectories) and returns a matplotlib figure.
"""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from .runner import rerun, worst_runs
from .spec import Campaign

__all__ = [
    "failure_map_figure",
    "probability_figure",
    "envelope_figure",
    "worst_cases_figure",
]

_AXIS_NAMES = ("roll", "pitch", "yaw")


def failure_map_figure(cells: pd.DataFrame, x: str, y: str, *, variant_col: str = "variant"):
    """Heat map of the smallest bound margin over a 2-D grid, with the bound-loss contour.

    One panel per variant; colour = the smallest ``min_margin`` of the cell's runs, the
    black line the zero-margin contour (the boundary of failure), and each cell's label
    the percentage of its runs that kept the bound.  A cell with uncontrollable runs
    (``controllable_fraction`` < 1: J·Λ_eff of rank < 3, :mod:`ftcblocks.outcomes`) is
    hatched, ``xx`` when all its runs are, ``//`` when some are.

    Parameters
    ----------
    cells : DataFrame
        From :func:`~ftcblocks.campaigns.stats.failure_map`.
    x, y : str
        The grid columns.
    variant_col : str, optional
        Column with one panel per value.
    """
    variants = list(dict.fromkeys(cells[variant_col]))
    fig, axes = plt.subplots(
        1, len(variants), figsize=(4.2 * len(variants), 3.8), squeeze=False, sharey=True
    )
    values = cells["value_min"].to_numpy(dtype=float)
    # Colours span the safe margins; deeper losses are clipped (the colour bar says so).
    pos = values[values > 0]
    lim = float(np.nanmax(pos)) if pos.size else float(np.nanmax(np.abs(values)))
    lim = lim if np.isfinite(lim) and lim > 0 else 1.0
    for ax, name in zip(axes[0], variants, strict=True):
        sub = cells[cells[variant_col] == name]
        vmap = sub.pivot_table(index=y, columns=x, values="value_min", aggfunc="min")
        pmap = sub.pivot_table(index=y, columns=x, values="p", aggfunc="mean")
        xs, ys = vmap.columns.to_numpy(float), vmap.index.to_numpy(float)
        z = vmap.to_numpy(float)
        # Cells on their grid indices: severity grids are rarely evenly spaced.
        ix, iy = np.arange(xs.size), np.arange(ys.size)
        mesh = ax.pcolormesh(
            ix, iy, np.clip(z, -lim, lim), cmap="RdBu", vmin=-lim, vmax=lim, shading="nearest"
        )
        if xs.size > 1 and ys.size > 1 and np.nanmin(z) < 0 < np.nanmax(z):
            ax.contour(ix, iy, z, levels=[0.0], colors="k", linewidths=1.5)
        for (yy, xx), p in np.ndenumerate(pmap.to_numpy(float)):
            if np.isfinite(p):
                ax.text(ix[xx], iy[yy], f"{100 * p:.0f}", ha="center", va="center", fontsize=7)
        if "controllable_fraction" in sub.columns:
            cmap = sub.pivot_table(index=y, columns=x, values="controllable_fraction")
            cmap = cmap.reindex(index=vmap.index, columns=vmap.columns)
            for (yy, xx), c in np.ndenumerate(cmap.to_numpy(float)):
                if np.isfinite(c) and c < 1:
                    # Hatched: some of the cell's runs have J Lambda_eff of rank < 3.
                    ax.add_patch(
                        plt.Rectangle((ix[xx] - 0.5, iy[yy] - 0.5), 1, 1, fill=False,
                                      hatch="xx" if c == 0 else "//", edgecolor="0.2", lw=0)
                    )  # fmt: skip
        ax.set_xticks(ix, [f"{v:g}" for v in xs], rotation=90, fontsize=7)
        ax.set_yticks(iy, [f"{v:g}" for v in ys], fontsize=7)
        ax.set_title(name)
        ax.set_xlabel(x)
    axes[0][0].set_ylabel(y)
    fig.colorbar(mesh, ax=axes[0].tolist(), label="smallest bound margin [rad]", extend="both")
    fig.suptitle(
        "Smallest margin to the prescribed bound; black: zero-margin contour; "
        "labels: % of runs keeping it; hatched: uncontrollable runs (xx: all, //: some)",
        fontsize=10,
    )
    return fig


def probability_figure(prob: pd.DataFrame, x: str, *, variant_col: str = "variant"):
    """Probability that the bound holds against one severity column, Wilson 95 % band.

    Parameters
    ----------
    prob : DataFrame
        From :func:`~ftcblocks.campaigns.stats.bound_probability` grouped by variant and
        ``x``.
    x : str
        Severity column.
    variant_col : str, optional
        One line per value of this column.
    """
    fig, ax = plt.subplots(figsize=(6, 3.6))
    for name, sub in prob.groupby(variant_col, sort=False):
        sub = sub.sort_values(x)
        line = ax.plot(sub[x], sub["p"], marker="o", label=name)[0]
        ax.fill_between(sub[x], sub["p_lo"], sub["p_hi"], color=line.get_color(), alpha=0.2)
    ax.set_xlabel(x)
    ax.set_ylabel("P(bound held)")
    ax.set_ylim(-0.02, 1.02)
    ax.legend()
    ax.grid(alpha=0.3)
    ax.set_title("Probability of keeping the bound (Wilson 95 % interval)")
    return fig


def envelope_figure(
    traj: pd.DataFrame, *, quantiles: Sequence[float] = (0.05, 0.5, 0.95), variant_col="variant"
):
    """Quantile envelopes of e(t) per axis against the prescribed band.

    The quantiles at each time are over the runs still going then (a run stopped by a
    bound loss leaves the envelope from its stop on).

    Parameters
    ----------
    traj : DataFrame
        Retained trajectories with ``time``, ``e[i]``, ``bound_lo[i]``, ``bound_hi[i]``.
    quantiles : sequence of float, optional
        Low, middle and high quantiles drawn.
    variant_col : str, optional
        One row of panels per value.
    """
    need = [f"{b}[{i}]" for b in ("e", "bound_lo", "bound_hi") for i in range(3)]
    missing = [c for c in need if c not in traj.columns]
    if missing:
        raise ValueError(f"the trajectories lack {missing}; retain signals e, bound_lo, bound_hi")
    variants = list(dict.fromkeys(traj[variant_col]))
    fig, axes = plt.subplots(
        len(variants), 3, figsize=(12, 2.6 * len(variants)), squeeze=False, sharex=True
    )
    qlo, qmid, qhi = quantiles
    for r, name in enumerate(variants):
        sub = traj[traj[variant_col] == name]
        for i in range(3):
            ax = axes[r][i]
            wide = sub.pivot_table(index="time", columns="run", values=f"e[{i}]", dropna=False)
            t = wide.index.to_numpy()
            vals = wide.to_numpy(float)
            with np.errstate(all="ignore"), _quiet():
                lo, mid, hi = (
                    np.nanquantile(vals, q, axis=1, method="inverted_cdf") for q in (qlo, qmid, qhi)
                )
            ax.fill_between(t, lo, hi, alpha=0.35, label=f"e, {qlo:g}–{qhi:g} quantiles")
            ax.plot(t, mid, lw=1, label="median")
            band = sub.groupby("time")[[f"bound_lo[{i}]", f"bound_hi[{i}]"]].median()
            ax.plot(band.index, band.iloc[:, 0], "k--", lw=0.8, label="prescribed band")
            ax.plot(band.index, band.iloc[:, 1], "k--", lw=0.8)
            ax.set_title(f"{name}: {_AXIS_NAMES[i]}", fontsize=9)
            if r == len(variants) - 1:
                ax.set_xlabel("t [s]")
            # Diverging runs would squash the band: show it, with some room.
            edge = float(np.nanmax(np.abs(band.to_numpy())))
            ax.set_ylim(-1.5 * edge, 1.5 * edge)
        axes[r][0].set_ylabel("e [rad]")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    return fig


class _quiet:
    """Silence numpy's all-NaN-slice warnings (times at which every run had stopped)."""

    def __enter__(self):
        import warnings

        self._cm = warnings.catch_warnings()
        self._cm.__enter__()
        warnings.simplefilter("ignore", RuntimeWarning)

    def __exit__(self, *exc):
        return self._cm.__exit__(*exc)


def worst_cases_figure(
    campaign: Campaign, table: pd.DataFrame, *, k: int | None = None, output_step=None
):
    """The worst runs per variant re-run at full resolution: e(t) against the band.

    Parameters
    ----------
    campaign : Campaign
        The campaign (its draws are reproduced from the seed).
    table : DataFrame
        Its run table.
    k : int, optional
        Runs per variant (the retention's ``worst_k`` if omitted).
    output_step : float, optional
        Output spacing of the re-runs [s] (every step if omitted).
    """
    if k is not None:
        from dataclasses import replace

        campaign = campaign.with_(retention=replace(campaign.retention, worst_k=int(k)))
    worst = worst_runs(table, campaign)
    metric = campaign.retention.worst_metric
    fig, axes = plt.subplots(
        len(worst), 3, figsize=(12, 2.6 * max(1, len(worst))), squeeze=False, sharex=True
    )
    for r, (name, runs) in enumerate(worst.items()):
        if not runs:
            continue
        res = rerun(
            campaign, name, runs, output_step=output_step, signals=["e", "bound_lo", "bound_hi"]
        )
        for i in range(3):
            ax = axes[r][i]
            for b, run in enumerate(runs):
                value = table.loc[(table["variant"] == name) & (table["run"] == run), metric]
                ax.plot(
                    res.time,
                    res.output(f"e[{i}]")[:, b],
                    lw=0.9,
                    label=f"run {run} ({metric} {float(value.iloc[0]):.3g})",
                )
            with _quiet():  # the band is the runs' common one; stopped runs are NaN
                for edge in ("bound_lo", "bound_hi"):
                    band = np.nanmedian(res.output(f"{edge}[{i}]"), axis=1)
                    ax.plot(res.time, band, "k--", lw=0.8)
            ax.set_title(f"{name}: {_AXIS_NAMES[i]}", fontsize=9)
        axes[r][0].set_ylabel("e [rad]")
        axes[r][0].legend(fontsize=6)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(f"Worst runs by {metric}, re-run at full resolution", fontsize=10)
    fig.tight_layout()
    return fig
