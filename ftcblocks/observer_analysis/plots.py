"""Plots of stability charts, roots and estimation-error frequency responses."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

from .spectrum import SpectralAbscissa

__all__ = [
    "plot_stability_chart",
    "plot_roots",
    "plot_estimation_error",
]


def plot_stability_chart(
    chart: pd.DataFrame,
    *,
    ax=None,
    marks: dict | None = None,
    vmin: float | None = None,
    vmax: float | None = None,
    title=None,
):
    """Draw a stability chart from :func:`.stability_chart`.

    Filled contours of the spectral abscissa, the exact boundary (abscissa = 0, black),
    and the region where the paper's conditions (29)-(31) can hold (hatched, red edge).

    Parameters
    ----------
    chart : pandas.DataFrame
        Output of :func:`.stability_chart`.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into; default a new figure.
    marks : dict of str to (float, float), optional
        Labelled points to mark, e.g. ``{"paper ILO": (0.88, 13)}``.
    vmin, vmax : float, optional
        Colour limits of the abscissa [1/s].
    title : str, optional
        Axes title.

    Returns
    -------
    matplotlib.axes.Axes
    """
    import matplotlib.pyplot as plt

    x, y = chart.attrs["x"], chart.attrs["y"]
    if ax is None:
        _, ax = plt.subplots(figsize=(5, 4))
    piv = chart.pivot(index=y, columns=x, values="abscissa")
    X, Y = np.meshgrid(piv.columns.to_numpy(), piv.index.to_numpy())
    Z = np.clip(
        piv.to_numpy(), vmin if vmin is not None else -np.inf, vmax if vmax is not None else np.inf
    )
    cs = ax.contourf(X, Y, Z, levels=20, cmap="viridis")
    ax.figure.colorbar(cs, ax=ax, label="spectral abscissa [1/s]")
    if np.nanmin(Z) < 0 < np.nanmax(Z):
        ax.contour(X, Y, Z, levels=[0.0], colors="k", linewidths=2)
    ax.plot([], [], "k-", lw=2, label="exact boundary (abscissa = 0)")
    if "conditions_margin" in chart:
        C = chart.pivot(index=y, columns=x, values="conditions_margin").to_numpy()
        if np.any(C > 0):
            ax.contourf(
                X, Y, (C > 0).astype(float), levels=[0.5, 1.5], colors="none", hatches=["//"]
            )
            ax.contour(X, Y, (C > 0).astype(float), levels=[0.5], colors="r", linewidths=1.5)
        ax.plot(
            [],
            [],
            "r-",
            label="(29)-(31) satisfiable" + ("" if np.any(C > 0) else " (nowhere here)"),
        )
    for label, (mx, my) in (marks or {}).items():
        ax.plot(mx, my, "*", ms=14, mec="w", label=label)
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_title(title or f"{y} vs {x}")
    ax.legend(fontsize=7, loc="best")
    return ax


def plot_roots(results: dict[str, SpectralAbscissa], *, ax=None, im_max: float | None = None):
    """Plot roots and the chain abscissa of several :class:`.SpectralAbscissa` results.

    Parameters
    ----------
    results : dict of str to SpectralAbscissa
        Label -> result.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into.
    im_max : float, optional
        Upper limit of the imaginary axis shown [rad/s].

    Returns
    -------
    matplotlib.axes.Axes
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4))
    for (label, res), mk in zip(results.items(), "ox^sv", strict=False):
        r = res.roots[res.roots.imag >= 0]
        (line,) = ax.plot(r.real, r.imag, mk, mfc="none", label=f"{label} roots")
        if math.isfinite(res.chain_abscissa):
            ax.axvline(
                res.chain_abscissa,
                color=line.get_color(),
                ls="--",
                label=f"{label} ln|l1|/T = {res.chain_abscissa:.3f}",
            )
    if im_max is not None:
        ax.set_ylim(0, im_max)
    ax.set_xlabel("Re s [1/s]")
    ax.set_ylabel("Im s [rad/s]")
    ax.legend(fontsize=7)
    return ax


def plot_estimation_error(frds: dict, *, ax=None, marks: ArrayLike = (0.5, 1.0, 1.5)):
    """Plot :math:`|\\tilde d/d|(j\\omega)` of several observers.

    Parameters
    ----------
    frds : dict of str to control.FrequencyResponseData
        Label -> output of :func:`.estimation_error_frd`.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into.
    marks : array_like, default (0.5, 1, 1.5)
        Frequencies [rad/s] to mark with vertical lines.

    Returns
    -------
    matplotlib.axes.Axes
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4))
    for label, frd in frds.items():
        w = np.asarray(frd.omega)
        mag = np.abs(np.asarray(frd.frdata)).reshape(-1)
        ax.loglog(w, mag, label=label)
    for wm in np.atleast_1d(marks):
        ax.axvline(wm, color="0.7", lw=0.8)
    ax.set_xlabel("frequency ω [rad/s]")
    ax.set_ylabel("|d̃/d|(jω)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return ax
