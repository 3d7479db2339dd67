"""Figures of the paper reproduction, in the paper's styles (its Figs. 1–9) plus thrust.

Each function takes trajectory frames (:func:`~ftcblocks.simulate.trajectory_frame`) and
returns a matplotlib Figure; :func:`save` writes it.  Nothing here computes a metric.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ..metrics import signal_block

__all__ = [
    "observer_estimate_figure",
    "observer_error_figure",
    "tracking_error_figure",
    "thrust_figure",
    "bound_loss_figure",
    "save",
    "ANGLE_NAMES",
]

#: Axis labels of e₁ (roll φ, pitch θ, yaw ψ).
ANGLE_NAMES = (r"roll $\phi$", r"pitch $\theta$", r"yaw $\psi$")
_DL = r"$d_{l%d}$"
_ACC = r"[rad/s$^2$]"


def _new(figsize=(7.0, 3.4)) -> tuple[Figure, plt.Axes]:
    fig, ax = plt.subplots(figsize=figsize, layout="constrained")
    ax.grid(True, alpha=0.3)
    return fig, ax


def observer_estimate_figure(
    ilo: pd.DataFrame, tlo: pd.DataFrame, axis: int, *, title: str | None = None
) -> Figure:
    """Paper Figs. 1–3: true d_l (black solid), ILO d̂ (red dashed), TLO d̂ (blue dash-dot).

    Parameters
    ----------
    ilo, tlo : DataFrame
        Trajectories of the loops with the ILO and with the TLO.
    axis : int
        0, 1 or 2 (d_l1, d_l2, d_l3).
    title : str, optional
        Figure title (default names the figure as in the paper).
    """
    fig, ax = _new()
    ax.plot(ilo["time"], ilo[f"d_l[{axis}]"], "k-", lw=0.8, label=r"true $d_l$")
    ax.plot(ilo["time"], ilo[f"dhat[{axis}]"], "r--", lw=1.0, label="ILO")
    ax.plot(tlo["time"], tlo[f"dhat[{axis}]"], "b-.", lw=1.0, label="TLO")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"{_DL % (axis + 1)} and estimates {_ACC}")
    ax.set_title(title or f"Fig. {axis + 1}: observer performance for {_DL % (axis + 1)}")
    ax.legend(loc="best", fontsize=8)
    return fig


def observer_error_figure(
    ilo: pd.DataFrame,
    tlo: pd.DataFrame,
    axis: int,
    *,
    zoom_until: float = 1.0,
    title: str | None = None,
) -> Figure:
    """Paper Figs. 4–6: estimation error d_l − d̂, ILO (red dash-dot), TLO (blue dashed).

    Parameters
    ----------
    ilo, tlo : DataFrame
        Trajectories of the loops with the ILO and with the TLO.
    axis : int
        0, 1 or 2.
    zoom_until : float, optional
        End [s] of the right-hand panel, which shows the transient.
    title : str, optional
        Figure title.
    """
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.4), layout="constrained", width_ratios=(2, 1))
    for ax, until in zip(axes, (None, zoom_until), strict=True):
        for frame, style, label in ((ilo, "r-.", "ILO"), (tlo, "b--", "TLO")):
            part = frame if until is None else frame[frame["time"] <= until]
            ax.plot(
                part["time"],
                part[f"d_l[{axis}]"] - part[f"dhat[{axis}]"],
                style,
                lw=0.9,
                label=label,
            )
        ax.axhline(0, color="k", lw=0.5)
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("time [s]")
    axes[0].set_ylabel(f"{_DL % (axis + 1)} $-\\hat d$ {_ACC}")
    axes[1].set_title(f"transient, first {zoom_until:g} s", fontsize=9)
    axes[0].set_title(title or f"Fig. {axis + 4}: estimation error for {_DL % (axis + 1)}")
    axes[0].legend(loc="best", fontsize=8)
    return fig


def tracking_error_figure(
    ppb: pd.DataFrame,
    without: pd.DataFrame,
    axis: int,
    *,
    zoom: float = 0.15,
    title: str | None = None,
) -> Figure:
    """Paper Figs. 7–9: tracking error with and without PPB, and the prescribed ±bound.

    Parameters
    ----------
    ppb, without : DataFrame
        Trajectories of the PPB loop and of the loop without PPB.
    axis : int
        0 roll, 1 pitch, 2 yaw.
    zoom : float, optional
        Half-height [rad] of the lower, zoomed panel (the steady part is invisible at the
        scale of the initial bound).
    title : str, optional
        Figure title.
    """
    fig, axes = plt.subplots(
        2, 1, figsize=(7.0, 5.0), sharex=True, layout="constrained", height_ratios=(3, 2)
    )
    for ax in axes:
        ax.plot(ppb["time"], ppb[f"bound_hi[{axis}]"], "k:", lw=1.0, label="±bound")
        ax.plot(ppb["time"], ppb[f"bound_lo[{axis}]"], "k:", lw=1.0)
        ax.plot(ppb["time"], ppb[f"e[{axis}]"], "r-", lw=1.0, label="PPB")
        ax.plot(without["time"], without[f"e[{axis}]"], "b--", lw=1.0, label="without PPB")
        ax.grid(True, alpha=0.3)
        ax.set_ylabel(f"$e_{{{axis + 1}}}$ [rad]")
    axes[1].set_ylim(-zoom, zoom)
    axes[1].set_title(f"zoom: ±{zoom:g} rad", fontsize=9)
    axes[1].set_xlabel("time [s]")
    axes[0].legend(loc="best", fontsize=8)
    axes[0].set_title(title or f"Fig. {axis + 7}: tracking error of {ANGLE_NAMES[axis]}")
    return fig


def thrust_figure(frame: pd.DataFrame, *, title: str | None = None) -> Figure:
    """Commanded thrust u (black) and delivered thrust u_a = Λu + Δu (orange), per thruster.

    Parameters
    ----------
    frame : DataFrame
        Trajectory of one loop.
    title : str, optional
        Figure title.
    """
    u, ua = signal_block(frame, "u"), signal_block(frame, "ua")
    m = u.shape[0]
    fig, axes = plt.subplots(m, 1, figsize=(7.0, 1.6 * m + 0.8), sharex=True, layout="constrained")
    t = frame["time"].to_numpy()
    for i, ax in enumerate(np.atleast_1d(axes)):
        ax.plot(t, u[i], "k-", lw=0.5, label="commanded $u$")
        ax.plot(t, ua[i], color="tab:orange", lw=0.5, alpha=0.8, label="delivered $u_a$")
        ax.set_ylabel(f"thruster {i + 1}\n[thrust unit]", fontsize=8)
        ax.grid(True, alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", fontsize=8, ncol=2)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(
        title
        or "Commanded $u$ and delivered $u_a = \\Lambda u + \\Delta u$ "
        "(ILO, PPB); where they coincide the thruster is healthy",
        fontsize=10,
    )
    return fig


def bound_loss_figure(
    frame: pd.DataFrame, *, t_loss: float | None, axis_lost: int | None, title: str | None = None
) -> Figure:
    """Tracking errors and the bound of a run that left it, up to the loss.

    Parameters
    ----------
    frame : DataFrame
        Truncated trajectory (``simulate(..., on_violation='truncate')``).
    t_loss : float or None
        Time the bound was lost [s] (None: the run kept it).
    axis_lost : int or None
        Axis that left the bound first.
    title : str, optional
        Figure title.
    """
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 6.0), sharex=True, layout="constrained")
    t = frame["time"]
    for i, ax in enumerate(axes):
        ax.plot(t, frame[f"bound_hi[{i}]"], "k:", lw=1.0, label="±bound")
        ax.plot(t, frame[f"bound_lo[{i}]"], "k:", lw=1.0)
        ax.plot(t, frame[f"e[{i}]"], "r-", lw=1.0, label="$e_1$ (PPB)")
        ax.set_ylabel(f"{ANGLE_NAMES[i]}\n[rad]", fontsize=9)
        ax.grid(True, alpha=0.3)
        if t_loss is not None:
            ax.axvline(
                t_loss,
                color="m",
                lw=1.0,
                label=f"bound lost, t = {t_loss:.3f} s" if i == 0 else None,
            )
    if axis_lost is not None and axis_lost < 3:
        axes[axis_lost].set_facecolor("#fff3f3")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(
        title or "As-printed faults: tracking error up to the loss of the bound", fontsize=10
    )
    return fig


def save(fig: Figure, path: str | Path, *, dpi: int = 100) -> Path:
    """Write ``fig`` as PNG and close it.

    Parameters
    ----------
    fig : Figure
        Figure to write.
    path : str or Path
        Destination (``.png``).
    dpi : int, optional
        Resolution.
    """
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ValueError(f"figures are written as PNG; got path {str(path)!r}")
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
