"""Observer-gain study: exact stability, estimation accuracy and the paper's conditions.

``ftcblocks observer-gains --out DIR`` (or :func:`run`) writes, for the paper's ILO and TLO
gains (Q = 16, l1 = 0.88, l2 = 9, l3 = 13 or 0, T = 0.02 s):

- ``spectrum.csv``, ``roots.csv``, ``roots.png``: spectral abscissa (rightmost root and
  neutral-chain limit ln|l1|/T), argument-principle verification;
- ``sampled_spectrum.csv``: spectral radius of the forward-Euler shift-register observer
  at h = T/N, including l1 = 1 (marginal continuous, unstable sampled);
- ``estimation_error.csv``, ``estimation_error.png``: exact |d̃/d|(jω), DC bias;
- ``conditions.csv``: the paper's sufficient conditions (29)-(31), searched over c1..c7, ζ;
- ``chart_<x>_<y>[_<obs>].csv/.png``: stability charts with the region where (29)-(31)
  can hold;
- ``decay.csv``, ``decay.png``: decay rate of simulated estimation errors vs abscissa;
- ``dc_gain.csv``: DC gain formula vs a long exact simulation;
- ``pade_convergence.csv``, ``pade_convergence.png``: Padé eigenvalues vs exact roots;
- ``report.md``: the key numbers.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
import pandas as pd

from .. import observer_analysis as oa

__all__ = ["run", "add_parser", "main"]

_KEYS = ("q", "l1", "l2", "l3", "T")
_DEFAULT_OUT = "results/observer_gains/"


def _args(g: dict) -> tuple[float, ...]:
    return tuple(g[k] for k in _KEYS)


def _grids(n: int) -> dict[str, np.ndarray]:
    return {
        "l1": np.linspace(-1.2, 1.2, n),
        "l2": np.linspace(-20.0, 40.0, n),
        "l3": np.linspace(-30.0, 40.0, n),
        "q": np.linspace(0.5, 60.0, n),
        "T": np.linspace(0.002, 0.2, n),
    }


def _save_fig(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


def run(
    out_dir: str | Path = _DEFAULT_OUT,
    *,
    grid_size: int = 21,
    sampled_steps: tuple[int, ...] = (1, 2, 4, 10, 20, 50, 200),
    pade_orders: tuple[int, ...] = (1, 2, 3, 4, 6, 8, 10, 12),
    decay_t_final: float = 3.0,
    dc_t_final: float = 10.0,
    progress: bool | None = None,
    observers: dict[str, dict[str, float]] | None = None,
) -> dict:
    """Run the observer-gain study and write its tables, figures and report.

    Parameters
    ----------
    out_dir : str or Path, default "results/observer_gains/"
        Output folder (created).
    grid_size : int, default 21
        Points per axis of every stability chart (>= 3).
    sampled_steps : tuple of int, default (1, 2, 4, 10, 20, 50, 200)
        Values of N (h = T/N) for the sampled-data spectrum; N = 20 is h = 1 ms.
    pade_orders : tuple of int, default (1, 2, 3, 4, 6, 8, 10, 12)
        Padé orders for the convergence table.
    decay_t_final : float, default 3.0
        Length of the decay simulations [s].
    dc_t_final : float, default 10.0
        Length of the constant-disturbance simulations [s].
    progress : bool, optional
        Progress bars for the chart sweeps (default: only on a terminal).
    observers : dict, optional
        Name -> gains (keys q, l1, l2, l3, T); default the paper's ILO and TLO.

    Returns
    -------
    dict
        ``files`` (list of written paths), ``summary`` (key numbers) and ``elapsed`` [s].
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    if int(grid_size) != grid_size or grid_size < 3:
        raise ValueError(f"grid_size must be an integer >= 3; got {grid_size!r}")
    t_start = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    obs = observers or {"ILO": oa.PAPER_ILO, "TLO": oa.PAPER_TLO}
    files: list[Path] = []
    summary: dict = {}

    # --- exact spectrum ----------------------------------------------------------------
    spec_rows, root_rows, results = [], [], {}
    for name, g in obs.items():
        res = oa.spectral_abscissa(*_args(g))
        results[name] = res
        low = res.low_frequency_roots
        low_up = low[low.imag >= 0]
        spec_rows.append(
            {
                "observer": name,
                **g,
                "abscissa": res.abscissa,
                "chain_abscissa": res.chain_abscissa,
                "attained": res.attained,
                "rightmost_root_found": str(res.rightmost_root),
                "low_frequency_root": str(low_up[0]) if low_up.size else "",
                "n_roots_found": res.roots.size,
                "verify_margin": res.verified_margin,
                "roots_right_of_abscissa_plus_margin": res.roots_right_of_abscissa,
            }
        )
        resid = np.abs(oa.characteristic_function(res.roots, *_args(g)))
        for r, e in zip(res.roots, resid, strict=True):
            root_rows.append({"observer": name, "re": r.real, "im": r.imag, "abs_delta": e})
    spec = pd.DataFrame(spec_rows)
    files.append(out / "spectrum.csv")
    spec.to_csv(files[-1], index=False)
    files.append(out / "roots.csv")
    pd.DataFrame(root_rows).to_csv(files[-1], index=False)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    oa.plot_roots(results, ax=axes[0], im_max=2700)
    axes[0].set_title("roots of Δ(s) (upper half plane)")
    oa.plot_roots(results, ax=axes[1], im_max=60)
    axes[1].set_xlim(-20, 0)
    axes[1].set_title("zoom: low-frequency roots")
    files.append(_save_fig(fig, out / "roots.png"))
    summary["spectrum"] = spec

    # --- sampled data ------------------------------------------------------------------
    samp_rows = []
    cases = dict(obs)
    for name, g in obs.items():
        cases[f"{name} (l1=1)"] = dict(g, l1=1.0)
    for name, g in cases.items():
        cont = oa.spectral_abscissa(*_args(g), verify=False)
        for N in sampled_steps:
            sp = oa.sampled_spectrum(*_args(g), int(N))
            samp_rows.append(
                {
                    "observer": name,
                    "l1": g["l1"],
                    "N": int(N),
                    "h": sp.h,
                    "spectral_radius": sp.spectral_radius,
                    "stable": sp.stable,
                    "equivalent_rate": sp.equivalent_rate,
                    "dominant_root": str(sp.dominant_root),
                    "dominant_frequency": sp.dominant_frequency,
                    "nyquist_frequency": sp.nyquist_frequency,
                    "continuous_abscissa": cont.abscissa,
                }
            )
    samp = pd.DataFrame(samp_rows)
    files.append(out / "sampled_spectrum.csv")
    samp.to_csv(files[-1], index=False)
    summary["sampled"] = samp

    # --- estimation transfer -----------------------------------------------------------
    est = oa.estimation_error_table((0.0, 0.5, 1.0, 1.5), observers=obs)
    est["dc_bias_formula"] = est["observer"].map(
        {n: oa.estimation_bias(g["q"], g["l1"], g["l2"], g["l3"]) for n, g in obs.items()}
    )
    files.append(out / "estimation_error.csv")
    est.to_csv(files[-1], index=False)
    w = np.logspace(-2, math.log10(3000), 600)
    frds = {n: oa.estimation_error_frd(*_args(g), w, name=n) for n, g in obs.items()}
    fig, ax = plt.subplots(figsize=(6.5, 4))
    oa.plot_estimation_error(frds, ax=ax)
    ax.set_title("exact estimation error |d̃/d|(jω); marks at 0.5, 1, 1.5 rad/s")
    files.append(_save_fig(fig, out / "estimation_error.png"))
    summary["estimation"] = est

    # --- sufficient conditions ---------------------------------------------------------
    cond_rows = []
    example = {"q": 16.0, "l1": 0.3, "l2": 1.0, "l3": 0.5}
    cond_cases = {n: {k: g[k] for k in ("q", "l1", "l2", "l3")} for n, g in obs.items()}
    cond_cases["example small gains"] = example
    for name, g in cond_cases.items():
        for variant in ("printed", "derived"):
            cr = oa.check_sufficient_conditions(g["q"], g["l1"], g["l2"], g["l3"], variant=variant)
            cond_rows.append(
                {
                    "case": name,
                    **g,
                    "variant": variant,
                    "feasible": cr.feasible,
                    "best_min_k": cr.margin,
                    "k1": cr.k[0],
                    "k2": cr.k[1],
                    "k3": cr.k[2],
                    "reduced_best_k1": cr.reduced_margin,
                    "necessary_violations": "; ".join(cr.necessary_violations),
                    **{f"best_{k}": v for k, v in cr.constants.items()},
                }
            )
    cond = pd.DataFrame(cond_rows)
    files.append(out / "conditions.csv")
    cond.to_csv(files[-1], index=False)
    summary["conditions"] = cond

    # --- stability charts --------------------------------------------------------------
    grids = _grids(int(grid_size))
    ilo = obs.get("ILO", oa.PAPER_ILO)
    tlo = obs.get("TLO", dict(ilo, l3=0.0))
    # The zoom shows where (29)-(31) can hold at all (|l3| < 1, l2^2 < q): invisible at the
    # scale of the paper's gains.
    zoom = {
        "l2": np.linspace(-4.0, 4.0, int(grid_size)),
        "l3": np.linspace(-1.0, 1.0, int(grid_size)),
    }
    chart_specs = [
        ("l1", "l3", {"ILO": ilo}, grids, ""),
        ("l2", "l3", {"ILO": ilo}, grids, ""),
        ("l1", "l2", {"ILO": ilo, "TLO": tlo}, grids, ""),
        ("q", "T", {"ILO": ilo, "TLO": tlo}, grids, ""),
        ("l2", "l3", {"ILO": ilo}, zoom, "_zoom"),
    ]
    chart_summary = []
    for x, y, bases, grid, tag in chart_specs:
        fig, axes = plt.subplots(1, len(bases), figsize=(5.6 * len(bases), 4.4), squeeze=False)
        for ax, (bname, base) in zip(axes[0], bases.items(), strict=True):
            df = oa.stability_chart(x, grid[x], y, grid[y], base=base, progress=progress)
            suffix = tag + (f"_{bname}" if len(bases) > 1 else "")
            files.append(out / f"chart_{x}_{y}{suffix}.csv")
            df.to_csv(files[-1], index=False)
            marks = {f"paper {bname}": (base[x], base[y])}
            if y == "l3":
                marks["paper TLO (l3 = 0)"] = (base[x], 0.0)
            finite = df["abscissa"][np.isfinite(df["abscissa"])]
            oa.plot_stability_chart(
                df,
                ax=ax,
                marks=marks,
                vmin=max(finite.min(), -80),
                vmax=min(finite.max(), 40),
                title=f"{bname}: {y} vs {x} (others at paper values)",
            )
            chart_summary.append(
                {
                    "chart": f"{x}-{y}{tag}",
                    "base": bname,
                    "points": len(df),
                    "stable_fraction": df["stable"].mean(),
                    "conditions_fraction": df["conditions_feasible"].mean(),
                    "conditions_and_unstable": int(
                        (df["conditions_feasible"] & ~df["stable"]).sum()
                    ),
                }
            )
        files.append(_save_fig(fig, out / f"chart_{x}_{y}{tag}.png"))
    charts = pd.DataFrame(chart_summary)
    files.append(out / "charts_summary.csv")
    charts.to_csv(files[-1], index=False)
    summary["charts"] = charts

    # --- time domain: decay rate -------------------------------------------------------
    T = ilo["T"]
    decay_cases = dict(obs)
    decay_cases["l1=0.5"] = dict(ilo, l1=0.5)
    decay_cases["l1=0.95"] = dict(ilo, l1=0.95)
    same_T = {n: g for n, g in decay_cases.items() if g["T"] == T}
    names = list(same_T)
    gq, g1, g2, g3 = (np.array([same_T[n][k] for n in names]) for k in ("q", "l1", "l2", "l3"))
    sim = oa.simulate_error_dynamics(gq, g1, g2, g3, T, t_final=decay_t_final, N=20)
    decay_rows = []
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for j, n in enumerate(names):
        ab = oa.spectral_abscissa(*_args(same_T[n]), verify=False).abscissa
        fit = oa.fit_decay_rate(sim.t, sim.dtilde[:, j], t_min=0.5, t_max=2.0)
        decay_rows.append(
            {
                "case": n,
                "abscissa": ab,
                "fitted_rate": fit,
                "rel_diff": (fit - ab) / abs(ab),
                "window": "[0.5, 2.0] s",
                "signal": "envelope of |d̃|, e(0)=1, zero history, h=T/20",
            }
        )
        (line,) = ax.semilogy(sim.t, np.abs(sim.dtilde[:, j]) + 1e-300, lw=0.8, label=n)
        ax.semilogy(
            sim.t,
            np.abs(sim.dtilde[0, j]) * np.exp(ab * sim.t),
            "--",
            color=line.get_color(),
            lw=0.8,
        )
    ax.set_ylim(1e-14, 1e2)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|d̃(t)| (homogeneous, e(0) = 1)")
    ax.set_title("estimation error vs exp(abscissa·t) (dashed)")
    ax.legend(fontsize=7)
    files.append(_save_fig(fig, out / "decay.png"))
    decay = pd.DataFrame(decay_rows)
    files.append(out / "decay.csv")
    decay.to_csv(files[-1], index=False)
    summary["decay"] = decay

    # --- DC gain against a long simulation ----------------------------------------------
    dsim = oa.simulate_error_dynamics(gq, g1, g2, g3, T, t_final=dc_t_final, N=20, e0=0.0, d=1.0)
    dc = pd.DataFrame(
        {
            "case": names,
            "dc_gain_formula": [
                oa.estimation_dc_gain(*(same_T[n][k] for k in ("q", "l1", "l2", "l3")))
                for n in names
            ],
            "dhat_final_simulated": dsim.dhat[-1],
            "t_final": dc_t_final,
        }
    )
    dc["bias_formula"] = 1 - dc["dc_gain_formula"]
    dc["abs_diff"] = np.abs(dc["dc_gain_formula"] - dc["dhat_final_simulated"])
    files.append(out / "dc_gain.csv")
    dc.to_csv(files[-1], index=False)
    summary["dc"] = dc

    # --- Padé convergence ---------------------------------------------------------------
    pade_tabs = []
    for name, g in obs.items():
        tab = oa.pade_convergence(*_args(g), orders=pade_orders, exact=results[name])
        tab.insert(0, "observer", name)
        tab["exact_abscissa"] = results[name].abscissa
        pade_tabs.append(tab)
    pade = pd.concat(pade_tabs, ignore_index=True)
    pade_out = pade.assign(target=pade["target"].astype(str), nearest=pade["nearest"].astype(str))
    files.append(out / "pade_convergence.csv")
    pade_out.to_csv(files[-1], index=False)
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for (name, tgt), grp in pade.groupby(["observer", pade["target"].astype(str)], sort=False):
        ax.semilogy(grp["order"], grp["error"], "o-", label=f"{name} {tgt}")
    ax.set_xlabel("Padé order n")
    ax.set_ylabel("|nearest Padé eigenvalue − exact root| [1/s]")
    ax.set_title("Padé error system: convergence to the exact roots")
    ax.legend(fontsize=6)
    ax.grid(True, which="both", alpha=0.3)
    files.append(_save_fig(fig, out / "pade_convergence.png"))
    summary["pade"] = pade

    elapsed = time.perf_counter() - t_start
    files.append(out / "report.md")
    files[-1].write_text(
        _report(spec, samp, est, cond, charts, decay, dc, pade, elapsed), encoding="utf-8"
    )
    return {"files": files, "summary": summary, "elapsed": elapsed}


def _fmt(z: complex | str) -> str:
    z = complex(str(z).replace(" ", "")) if isinstance(z, str) else complex(z)
    return f"{z.real:.4f} {'+' if z.imag >= 0 else '-'} {abs(z.imag):.4f}j"


def _report(spec, samp, est, cond, charts, decay, dc, pade, elapsed) -> str:
    lines = [
        "# Observer-gain study (paper's gains)",
        "",
        "Per axis: Δ(s) = (s+q)(1 − l1 e^{−sT}) + l2 + l3 e^{−sT}; "
        "q = 16, l1 = 0.88, l2 = 9, T = 0.02 s; ILO l3 = 13, TLO l3 = 0.",
        "",
        "## Spectral abscissa (continuous, exact delays)",
        "",
        "| observer | abscissa [1/s] | ln|l1|/T | attained by a root | low-frequency root "
        "| rightmost root found | roots right of abscissa+margin (arg. principle) |",
        "|---|---|---|---|---|---|---|",
    ]
    for _, r in spec.iterrows():
        lines.append(
            f"| {r.observer} | {r.abscissa:.4f} | {r.chain_abscissa:.4f} | "
            f"{r.attained} | {_fmt(r.low_frequency_root)} | "
            f"{_fmt(r.rightmost_root_found)} | "
            f"{r.roots_right_of_abscissa_plus_margin} (margin {r.verify_margin}) |"
        )
    lines += [
        "",
        "## Sampled-data observer (forward Euler, shift registers, h = T/N)",
        "",
        "| case | N | h [s] | spectral radius | ln ρ / h [1/s] | dominant root "
        "| continuous abscissa |",
        "|---|---|---|---|---|---|---|",
    ]
    for _, r in samp.iterrows():
        lines.append(
            f"| {r.observer} | {r.N} | {r.h:.4g} | {r.spectral_radius:.7f} | "
            f"{r.equivalent_rate:.4f} | {_fmt(r.dominant_root)} | "
            f"{r.continuous_abscissa:.4f} |"
        )
    lines += [
        "",
        "## Estimation error |d̃/d|(jω) (exact, e^{−jωT})",
        "",
        "| observer | ω [rad/s] | abs(d̃/d) | dB |",
        "|---|---|---|---|",
    ]
    for _, r in est.iterrows():
        lines.append(f"| {r.observer} | {r.omega:g} | {r.error_gain:.5f} | {r.error_gain_db:.2f} |")
    lines += [
        "",
        "DC gain vs long exact simulation (constant d_l = 1):",
        "",
        "| case | formula | simulated d̂(t_end) | abs diff |",
        "|---|---|---|---|",
    ]
    for _, r in dc.iterrows():
        lines.append(
            f"| {r.case} | {r.dc_gain_formula:.6f} | {r.dhat_final_simulated:.6f} | "
            f"{r.abs_diff:.1e} |"
        )
    lines += [
        "",
        "## Paper's sufficient conditions (29)-(31)",
        "",
        "Search: differential evolution + Nelder-Mead over log10 of c1..c7, ζ in "
        "[1e-6, 1e6], maximizing min(k1, k2, k3); cross-check: reduced 2-parameter "
        "elimination (best k1 with k2, k3 >= 0).",
        "",
        "| case | variant | feasible | best min(k) | k1 | k2 | k3 | reduced best k1 "
        "| necessary conditions violated |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for _, r in cond.iterrows():
        lines.append(
            f"| {r.case} | {r.variant} | {r.feasible} | {r.best_min_k:.4g} | "
            f"{r.k1:.4g} | {r.k2:.4g} | {r.k3:.4g} | {r.reduced_best_k1:.4g} | "
            f"{r.necessary_violations} |"
        )
    lines += [
        "",
        "## Stability charts",
        "",
        "| chart | base | points | stable fraction | (29)-(31) satisfiable fraction "
        "| satisfiable but unstable |",
        "|---|---|---|---|---|---|",
    ]
    for _, r in charts.iterrows():
        lines.append(
            f"| {r.chart} | {r.base} | {r.points} | {r.stable_fraction:.3f} | "
            f"{r.conditions_fraction:.3f} | {r.conditions_and_unstable} |"
        )
    lines += [
        "",
        "## Decay of the estimation error vs spectral abscissa",
        "",
        "| case | abscissa | fitted rate | rel. diff |",
        "|---|---|---|---|",
    ]
    for _, r in decay.iterrows():
        lines.append(f"| {r.case} | {r.abscissa:.4f} | {r.fitted_rate:.4f} | {r.rel_diff:+.3f} |")
    lines.append(f"\n(fit: {decay['signal'].iloc[0]}, window {decay['window'].iloc[0]})")
    lines += [
        "",
        "## Padé error system: nearest eigenvalue to the exact roots",
        "",
        "| observer | order | exact root | nearest Padé eigenvalue | error | Padé abscissa |",
        "|---|---|---|---|---|---|",
    ]
    for _, r in pade.iterrows():
        lines.append(
            f"| {r.observer} | {r.order} | {_fmt(r.target)} | {_fmt(r.nearest)} | "
            f"{r.error:.2e} | {r.pade_abscissa:.4f} |"
        )
    lines += ["", f"Run time: {elapsed:.1f} s.", ""]
    return "\n".join(lines)


def main(args: argparse.Namespace) -> int:
    """Entry point of the ``observer-gains`` sub-command; returns the exit code."""
    res = run(args.out, grid_size=args.grid_size)
    print(
        f"observer-gains: wrote {len(res['files'])} files to {args.out} in {res['elapsed']:.1f} s"
    )
    return 0


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``observer-gains`` sub-command.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command registry of the ``ftcblocks`` parser.

    Returns
    -------
    argparse.ArgumentParser
        The sub-command's parser (``func`` set to :func:`main`).
    """
    p = subparsers.add_parser(
        "observer-gains",
        help="exact stability/accuracy analysis of the learning observers' gains",
        description=__doc__.splitlines()[0],
    )
    p.add_argument("--out", default=_DEFAULT_OUT, help=f"output folder (default {_DEFAULT_OUT})")
    p.add_argument(
        "--grid-size",
        type=int,
        default=21,
        help="points per axis of the stability charts (default 21)",
    )
    p.set_defaults(func=main)
    return p
