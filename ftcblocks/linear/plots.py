"""Figures of the linear analysis: singular values of L, S, T; margins; snapshots."""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from .margins import frequency_grid, loop_response, sensitivity_response

__all__ = ["plot_singular_values", "plot_margins", "plot_snapshots"]


def plot_singular_values(
    sys, *, omega: np.ndarray | None = None, ax=None, title: str | None = None
):
    """Singular values of L, S = (I + L)⁻¹ and T = I − S versus frequency.

    Parameters
    ----------
    sys : LoopTransfers, DelayResponse, StateSpace or FrequencyResponseData
        The opened loop L.
    omega : ndarray, optional
        Frequencies [rad/s] (default :func:`~ftcblocks.linear.margins.frequency_grid`).
    ax : matplotlib Axes, optional
        Axes to draw on (a new figure if omitted).
    title : str, optional
        Axes title.

    Returns
    -------
    Axes
    """
    w = frequency_grid(n=1500) if omega is None else np.asarray(omega, float)
    Lw = loop_response(sys, w)
    S = sensitivity_response(sys, w)
    n = S.shape[0]
    T = np.eye(n)[:, :, None] - S
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 4))
    for data, label, color in ((Lw, "L", "C0"), (S, "S", "C1"), (T, "T", "C2")):
        sv = np.linalg.svd(data.transpose(2, 0, 1), compute_uv=False)
        with np.errstate(divide="ignore"):
            db = 20 * np.log10(sv)
        ax.semilogx(w, db[:, 0], color=color, label=f"σ(${label}$)")
        if n > 1:
            ax.semilogx(w, db[:, 1:], color=color, lw=0.8, alpha=0.6)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("frequency [rad/s]")
    ax.set_ylabel("singular values [dB]")
    ax.set_ylim(-80, 60)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    info = getattr(sys, "info", {}) or {}
    note = f"robust={info.get('robust')}, ε={info.get('epsilon')}"
    ax.set_title(f"{title} ({note})" if title else note)
    return ax


def plot_margins(
    table: pd.DataFrame,
    *,
    by: str | Sequence[str] = ("observer", "controller"),
    columns: Sequence[str] = ("phase_margin_deg", "delay_margin_s", "disk_margin"),
    fig=None,
):
    """Bar charts of margins per channel, one group per variant.

    Parameters
    ----------
    table : DataFrame
        Rows of :func:`~ftcblocks.linear.margins.margin_table`, with the ``by`` columns.
    by : str or sequence of str, optional
        Columns that identify a variant (joined as the legend label).
    columns : sequence of str, optional
        Margin columns to plot, one panel each.
    fig : matplotlib Figure, optional
        Figure to draw on.

    Returns
    -------
    Figure
    """
    by = [by] if isinstance(by, str) else [b for b in by if b in table.columns]
    fig = fig or plt.figure(figsize=(4 * len(columns), 3.6))
    axes = fig.subplots(1, len(columns))
    axes = np.atleast_1d(axes)
    groups = list(table.groupby(by, sort=False)) if by else [("all", table)]
    channels = list(dict.fromkeys(table["channel"]))
    width = 0.8 / max(1, len(groups))
    for ax, col in zip(axes, columns, strict=True):
        for g, (key, sub) in enumerate(groups):
            vals = [sub.loc[sub["channel"] == c, col].astype(float).min() for c in channels]
            label = " / ".join(map(str, key if isinstance(key, tuple) else (key,)))
            ax.bar(np.arange(len(channels)) + g * width, vals, width, label=label)
        ax.set_xticks(np.arange(len(channels)) + 0.4 - width / 2, channels, rotation=30)
        ax.set_title(col)
        ax.grid(True, axis="y", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_snapshots(
    table: pd.DataFrame,
    *,
    columns: Sequence[str] = ("phase_margin_deg", "delay_margin_s", "disk_margin"),
    fig=None,
):
    """Margins versus snapshot time, one line per channel.

    Parameters
    ----------
    table : DataFrame
        From :func:`~ftcblocks.linear.margins.snapshot_margins` (``time`` column).
    columns : sequence of str, optional
        Margin columns, one panel each.
    fig : matplotlib Figure, optional
        Figure to draw on.

    Returns
    -------
    Figure
    """
    fig = fig or plt.figure(figsize=(4 * len(columns), 3.4))
    axes = np.atleast_1d(fig.subplots(1, len(columns)))
    for ax, col in zip(axes, columns, strict=True):
        for ch, sub in table.groupby("channel", sort=False):
            ax.plot(sub["time"], sub[col].astype(float), "o-", label=ch)
        ax.set_xlabel("snapshot time [s]")
        ax.set_title(col)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return fig
