"""``ftcblocks margins``: stability margins of the paper's loop at its steady state.

For each observer (ILO, TLO) and controller (PPB, backstepping without PPB) the paper's
loop is made time-invariant (:func:`~ftcblocks.studies.paper_linear.steady_scenario`: y_d
and d frozen at t = 0, faults as in the scenario, φ = φ∞), trimmed, opened at the thrusters
(the commanded thrust ``u`` cut at the fault; the observer still reads ``u``) and its
loop-at-a-time and multiloop margins computed, with the Padé delay model of the continuous
design model, with the exact delay, and for the sampled-data loop as simulated (h = 1 ms).
The ILO/PPB loop is also compared across Padé orders.  The robust term is the boundary
layer tanh(z₂/ε) (sgn cannot be linearized).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import TYPE_CHECKING

from ..cli_options import finite_float, nonnegative_float

if TYPE_CHECKING:
    import pandas as pd

# The linear tools, pandas and matplotlib are imported by :func:`run`, so that
# ``ftcblocks margins --help`` imports nothing heavy.

__all__ = ["run", "add_parser", "VARIANTS"]

#: (observer, controller) variants of the study.
VARIANTS = (("ilo", "ppb"), ("tlo", "ppb"), ("ilo", "backstepping"), ("tlo", "backstepping"))

_SHOW = [
    "observer",
    "controller",
    "model",
    "channel",
    "gain_margin_db",
    "phase_margin_deg",
    "gain_crossover_rad_s",
    "delay_margin_s",
    "disk_margin",
    "disk_gain_margin_db",
    "disk_phase_margin_deg",
]


def run(
    out_dir: str | Path = "results/margins",
    *,
    scenario: str = "paper",
    signal: str = "u",
    to: str | None = "fault",
    skew: float = 0.0,
    epsilon: float | None = None,
    pade_orders: tuple[int, ...] = (1, 2, 3, 4, 6, 8),
    n_freq: int = 1500,
    h: float | None = 1e-3,
) -> dict:
    """Compute the margins table, figures and report of the paper's loop at steady state.

    Parameters
    ----------
    out_dir : str or Path
        Output folder (created): ``margins.csv``, ``pade_vs_exact.csv``,
        ``margins.png``, ``sigma_<observer>_<controller>.png``, ``report.md``.
    scenario : str
        Base scenario (made steady).
    signal : str
        Signal at which the loop is opened.
    to : str or None
        Destination cut (``'fault'``: the thrusters; None: every destination).
    skew : float
        Disk-margin skew σ.
    epsilon : float, optional
        Boundary-layer width ε (default: the scenario's).
    pade_orders : tuple of int
        Padé orders compared with the exact delay (ILO/PPB loop).
    n_freq : int
        Points of the frequency grid (1e-3 .. 1e4 rad/s; sampled: up to 0.999 π/h).
    h : float or None
        Sample time [s] of the sampled-data loop analysed beside the continuous one
        (:mod:`ftcblocks.linear.sampled`: the loop as simulated, delay z⁻ᴺ, ZOH); None skips it.

    Returns
    -------
    dict
        ``'margins'`` and ``'pade'`` DataFrames, ``'files'`` written, ``'wall_time_s'``.
    """
    from threadpoolctl import threadpool_limits

    # Every matrix here is small (4x4 mu bounds, solves of at most ~130 states): BLAS
    # threads only add synchronisation, and on shared cores they cost several times the
    # work itself.
    with threadpool_limits(limits=1, user_api="blas"):
        return _run(
            out_dir,
            scenario=scenario,
            signal=signal,
            to=to,
            skew=skew,
            epsilon=epsilon,
            pade_orders=pade_orders,
            n_freq=n_freq,
            h=h,
        )


def _run(out_dir, *, scenario, signal, to, skew, epsilon, pade_orders, n_freq, h) -> dict:
    start = time.perf_counter()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    from ..linear.delays import exact_delay_response
    from ..linear.margins import frequency_grid, margin_table, sampled_frequency_grid
    from ..linear.openings import loop_transfers
    from ..linear.plots import plot_margins, plot_singular_values
    from ..linear.trim import trim_loop
    from .paper_linear import steady_loop

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    omega = frequency_grid(n=n_freq)
    frames, files, ilo_ppb_exact, ilo_ppb_table = [], [], None, None
    for obs, ctrl in VARIANTS:
        loop = steady_loop(scenario, observer=obs, controller=ctrl, epsilon=epsilon)
        op = trim_loop(loop)
        lt = loop_transfers(loop, signal, op, to=to)
        exact = exact_delay_response(loop, signal, op, to=to, omega=omega)
        tables = [margin_table(sys, omega=omega, skew=skew) for sys in (lt, exact)]
        if h is not None:
            sampled = steady_loop(
                scenario, observer=obs, controller=ctrl, epsilon=epsilon, timebase="sampled", h=h
            )
            lt_s = loop_transfers(sampled, signal, trim_loop(sampled), to=to)
            grid = sampled_frequency_grid(h, n=n_freq)
            tables.append(margin_table(lt_s, omega=grid, skew=skew))
        for tab in tables:
            tab.insert(0, "controller", ctrl)
            tab.insert(0, "observer", obs)
            frames.append(tab)
        ax = plot_singular_values(
            exact, omega=omega, title=f"{obs.upper()} / {ctrl}, opened at {signal} (exact delay)"
        )
        path = out / f"sigma_{obs}_{ctrl}.png"
        ax.figure.savefig(path, dpi=110)
        plt.close(ax.figure)
        files.append(path)
        if (obs, ctrl) == ("ilo", "ppb"):
            ilo_ppb_exact, ilo_ppb_table = exact, tables[1]
    margins = pd.concat(frames, ignore_index=True)
    margins.to_csv(out / "margins.csv", index=False)
    files.append(out / "margins.csv")

    pade = [margin_table(ilo_ppb_exact.with_pade(n), omega=omega, skew=skew) for n in pade_orders]
    pade.append(ilo_ppb_table.drop(columns=["observer", "controller"]))  # computed above
    pade = pd.concat(pade, ignore_index=True)
    pade.insert(0, "controller", "ppb")
    pade.insert(0, "observer", "ilo")
    pade.to_csv(out / "pade_vs_exact.csv", index=False)
    files.append(out / "pade_vs_exact.csv")

    fig = plot_margins(margins[margins["model"] == "exact-delay"])
    fig.savefig(out / "margins.png", dpi=110)
    plt.close(fig)
    files.append(out / "margins.png")

    eps = margins["epsilon"].iloc[0]
    report = [
        "# Stability margins of the paper's loop at steady state",
        "",
        f"Scenario `{scenario}` made time-invariant: reference and disturbance frozen at "
        "t = 0, faults as in the scenario, performance function at phi_inf. Loop opened at "
        f"`{signal}`" + (f", cut at the `{to}` only" if to else "") + "; "
        "negative-feedback convention L = -d(returned)/d(injected). Robust term: "
        f"tanh(z2/eps) with eps = {eps} (sgn cannot be linearized). Disk-margin skew "
        f"sigma = {skew}. Frequency grid: {n_freq} points, 1e-3..1e4 rad/s.",
        "",
        "## Margins (per-channel loop-at-a-time; `multiloop` = simultaneous disk margin)",
        "",
        _markdown(margins[_SHOW]),
        "",
        "Models: `pade-<n>` the continuous design model, `exact-delay` the same with the "
        "observer's delay exact (LFT per frequency), `sampled h=<h>` the sampled-data loop as "
        "simulated (discrete time, delay z^-N, zero-order hold; margins on z = exp(j w h) up "
        "to Nyquist). A delay margin DM [s] is DM/h samples.",
        "",
        "## Exact delay vs Padé orders (ILO / PPB, LFT closed per frequency)",
        "",
        _markdown(pade[_SHOW]),
        "",
        f"Wall time: {time.perf_counter() - start:.1f} s.",
        "",
    ]
    (out / "report.md").write_text("\n".join(report))
    files.append(out / "report.md")
    return {
        "margins": margins,
        "pade": pade,
        "files": files,
        "wall_time_s": time.perf_counter() - start,
    }


def _markdown(frame: pd.DataFrame) -> str:
    """A pipe table of ``frame`` (floats to 4 significant digits)."""

    def cell(v):
        return f"{v:.4g}" if isinstance(v, float) else str(v)

    lines = [
        "| " + " | ".join(frame.columns) + " |",
        "|" + "|".join("---" for _ in frame.columns) + "|",
    ]
    lines += [
        "| " + " | ".join(cell(v) for v in row) + " |" for row in frame.itertuples(index=False)
    ]
    return "\n".join(lines)


def _main(args: argparse.Namespace) -> int:
    try:
        result = run(
            args.out, scenario=args.scenario, skew=args.skew, h=None if args.h == 0 else args.h
        )
    except RuntimeError as err:  # a trim that fails: reported by ftcblocks.cli.main
        raise ValueError(str(err)) from err
    print(f"wrote {len(result['files'])} files to {args.out} ({result['wall_time_s']:.1f} s)")
    return 0


def add_parser(subparsers) -> None:
    """Register ``margins`` on an argparse sub-parser collection.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        From ``ArgumentParser.add_subparsers``.
    """
    p = subparsers.add_parser(
        "margins",
        help="stability margins at steady state",
        description="Trim the paper's loop, open it at the thrusters "
        "and write the margins table, figures and report.md.",
    )
    p.add_argument("--out", default="results/margins/", help="output folder")
    p.add_argument("--scenario", default="paper", help="base scenario")
    p.add_argument("--skew", type=finite_float, default=0.0, help="disk-margin skew sigma")
    p.add_argument(
        "--h",
        type=nonnegative_float,
        default=1e-3,
        help="sample time [s] of the sampled-data analysis beside the continuous one (0: skip)",
    )
    p.set_defaults(func=_main)
