"""Observer-gain study: exact stability, estimation accuracy and the paper's conditions.

One function per table, each returning a DataFrame, and :func:`run`, the writer behind
``ftcblocks observer-gains --out DIR``, which writes, for the paper's ILO and TLO gains
(Q = 16, l1 = 0.88, l2 = 9, l3 = 13 or 0, delay T = 0.02 s):

- ``spectrum.csv``, ``roots.csv``, ``roots.png``: spectral abscissa (rightmost root and
  neutral-chain limit ln abs(l1)/T), argument-principle verification;
- ``sampled_spectrum.csv``: spectral radius of the forward-Euler shift-register observer
  at h = T/N, including l1 = 1 (marginal continuous, unstable sampled);
- ``estimation_error.csv``, ``estimation_error.png``: exact abs(d̃/d)(jω), DC bias;
- ``conditions.csv``: the paper's sufficient conditions (29)-(31), searched over c1..c7, ζ;
- ``chart_<x>_<y>[_<obs>].csv/.png``: stability charts with the region where (29)-(31)
  can hold;
- ``decay.csv``, ``decay.png``: decay rate of simulated estimation errors vs abscissa;
- ``dc_gain.csv``: DC gain formula vs a long exact simulation;
- ``pade_convergence.csv``, ``pade_convergence.png``: Padé eigenvalues vs exact roots;
- ``report.md``: the key numbers.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pandas as pd

from .. import observer_analysis as oa

__all__ = [
    "run",
    "paper_observers",
    "spectral_results",
    "spectrum_table",
    "roots_table",
    "sampled_table",
    "estimation_table",
    "conditions_table",
    "chart_tables",
    "charts_summary",
    "decay_table",
    "dc_gain_table",
    "pade_table",
]

#: File names keep the paper's symbol T for the delay (``chart_q_T_ILO.csv``).
_FILE_SYMBOL = {"delay": "T"}

Gains = dict[str, float]


def _args(g: Gains) -> tuple[float, ...]:
    return tuple(g[k] for k in oa.GAIN_NAMES)


def _grids(n: int) -> dict[str, np.ndarray]:
    return {
        "l1": np.linspace(-1.2, 1.2, n),
        "l2": np.linspace(-20.0, 40.0, n),
        "l3": np.linspace(-30.0, 40.0, n),
        "q": np.linspace(0.5, 60.0, n),
        "delay": np.linspace(0.002, 0.2, n),
    }


def paper_observers() -> dict[str, Gains]:
    """The paper's ILO and TLO gains by name (``{'ILO': ..., 'TLO': ...}``)."""
    return {"ILO": dict(oa.PAPER_ILO), "TLO": dict(oa.PAPER_TLO)}


def spectral_results(observers: dict[str, Gains]) -> dict:
    """Exact spectral abscissa (with argument-principle verification) per observer.

    Parameters
    ----------
    observers : dict
        Name -> gains (keys :data:`~ftcblocks.observer_analysis.GAIN_NAMES`).
    """
    return {name: oa.spectral_abscissa(*_args(g)) for name, g in observers.items()}


def spectrum_table(observers: dict[str, Gains], results: dict) -> pd.DataFrame:
    """One row per observer: abscissa, chain limit ln abs(l1)/T, verification.

    Parameters
    ----------
    observers : dict
        Name -> gains.
    results : dict
        Name -> :class:`~ftcblocks.observer_analysis.SpectralAbscissa`
        (:func:`spectral_results`).
    """
    rows = []
    for name, g in observers.items():
        res = results[name]
        low = res.low_frequency_roots
        low_up = low[low.imag >= 0]
        rows.append(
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
    return pd.DataFrame(rows)


def roots_table(observers: dict[str, Gains], results: dict) -> pd.DataFrame:
    """Every root found, with the residual abs(Δ(s)).

    Parameters
    ----------
    observers : dict
        Name -> gains.
    results : dict
        Name -> spectral result (:func:`spectral_results`).
    """
    rows = []
    for name, g in observers.items():
        roots = results[name].roots
        resid = np.abs(oa.characteristic_function(roots, *_args(g)))
        for r, e in zip(roots, resid, strict=True):
            rows.append({"observer": name, "re": r.real, "im": r.imag, "abs_delta": e})
    return pd.DataFrame(rows)


def sampled_table(observers: dict[str, Gains], sampled_steps: tuple[int, ...]) -> pd.DataFrame:
    """Spectral radius of the forward-Euler shift-register observer at h = T/N.

    Each observer is also run with l1 = 1 (marginal continuous, unstable sampled).

    Parameters
    ----------
    observers : dict
        Name -> gains.
    sampled_steps : tuple of int
        Values of N.
    """
    cases = dict(observers)
    for name, g in observers.items():
        cases[f"{name} (l1=1)"] = dict(g, l1=1.0)
    rows = []
    for name, g in cases.items():
        cont = oa.spectral_abscissa(*_args(g), verify=False)
        for N in sampled_steps:
            sp = oa.sampled_spectrum(*_args(g), int(N))
            rows.append(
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
    return pd.DataFrame(rows)


def estimation_table(observers: dict[str, Gains]) -> pd.DataFrame:
    """Exact abs(d̃/d) at 0, 0.5, 1, 1.5 rad/s and the DC bias formula.

    Parameters
    ----------
    observers : dict
        Name -> gains.
    """
    est = oa.estimation_error_table((0.0, 0.5, 1.0, 1.5), observers=observers)
    est["dc_bias_formula"] = est["observer"].map(
        {n: oa.estimation_bias(g["q"], g["l1"], g["l2"], g["l3"]) for n, g in observers.items()}
    )
    return est


def conditions_table(observers: dict[str, Gains]) -> pd.DataFrame:
    """The paper's sufficient conditions (29)-(31), printed and derived, per observer.

    Parameters
    ----------
    observers : dict
        Name -> gains (an example with small gains is added).
    """
    cases = {n: {k: g[k] for k in ("q", "l1", "l2", "l3")} for n, g in observers.items()}
    cases["example small gains"] = {"q": 16.0, "l1": 0.3, "l2": 1.0, "l3": 0.5}
    rows = []
    for name, g in cases.items():
        for variant in ("printed", "derived"):
            cr = oa.check_sufficient_conditions(g["q"], g["l1"], g["l2"], g["l3"], variant=variant)
            rows.append(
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
    return pd.DataFrame(rows)


def _ilo_tlo(observers: dict[str, Gains]) -> tuple[Gains, Gains]:
    ilo = observers.get("ILO", oa.PAPER_ILO)
    return ilo, observers.get("TLO", dict(ilo, l3=0.0))


def chart_tables(
    observers: dict[str, Gains], grid_size: int, *, progress: bool | None = None
) -> list[tuple[str, str, str, dict[str, pd.DataFrame]]]:
    """The stability charts: ``(x, y, tag, {base name: chart DataFrame})`` per chart.

    Parameters
    ----------
    observers : dict
        Name -> gains (the ILO, and the TLO, are the bases).
    grid_size : int
        Points per axis (>= 3).
    progress : bool, optional
        Progress bars (default: only on a terminal).
    """
    if int(grid_size) != grid_size or grid_size < 3:
        raise ValueError(f"grid_size must be an integer >= 3; got {grid_size!r}")
    grids = _grids(int(grid_size))
    ilo, tlo = _ilo_tlo(observers)
    # The zoom shows where (29)-(31) can hold at all (|l3| < 1, l2^2 < q): invisible at the
    # scale of the paper's gains.
    zoom = {
        "l2": np.linspace(-4.0, 4.0, int(grid_size)),
        "l3": np.linspace(-1.0, 1.0, int(grid_size)),
    }
    specs = [
        ("l1", "l3", {"ILO": ilo}, grids, ""),
        ("l2", "l3", {"ILO": ilo}, grids, ""),
        ("l1", "l2", {"ILO": ilo, "TLO": tlo}, grids, ""),
        ("q", "delay", {"ILO": ilo, "TLO": tlo}, grids, ""),
        ("l2", "l3", {"ILO": ilo}, zoom, "_zoom"),
    ]
    out = []
    for x, y, bases, grid, tag in specs:
        charts = {
            bname: oa.stability_chart(x, grid[x], y, grid[y], base=base, progress=progress)
            for bname, base in bases.items()
        }
        out.append((x, y, tag, charts))
    return out


def charts_summary(charts: list) -> pd.DataFrame:
    """Stable and (29)-(31)-satisfiable fractions of each chart.

    Parameters
    ----------
    charts : list
        From :func:`chart_tables`.
    """
    rows = []
    for x, y, tag, tables in charts:
        for bname, df in tables.items():
            rows.append(
                {
                    "chart": f"{_FILE_SYMBOL.get(x, x)}-{_FILE_SYMBOL.get(y, y)}{tag}",
                    "base": bname,
                    "points": len(df),
                    "stable_fraction": df["stable"].mean(),
                    "conditions_fraction": df["conditions_feasible"].mean(),
                    "conditions_and_unstable": int(
                        (df["conditions_feasible"] & ~df["stable"]).sum()
                    ),
                }
            )
    return pd.DataFrame(rows)


def _decay_cases(observers: dict[str, Gains]) -> dict[str, Gains]:
    """The observers and two l1 variants of the ILO, all with the ILO's delay."""
    ilo, _ = _ilo_tlo(observers)
    cases = dict(observers)
    cases["l1=0.5"] = dict(ilo, l1=0.5)
    cases["l1=0.95"] = dict(ilo, l1=0.95)
    return {n: g for n, g in cases.items() if g["delay"] == ilo["delay"]}


def _simulate_cases(cases: dict[str, Gains], t_final: float, **kw):
    gq, g1, g2, g3 = (np.array([g[k] for g in cases.values()]) for k in ("q", "l1", "l2", "l3"))
    delay = next(iter(cases.values()))["delay"]
    return oa.simulate_error_dynamics(gq, g1, g2, g3, delay, t_final=t_final, N=20, **kw)


def decay_table(observers: dict[str, Gains], t_final: float = 3.0) -> pd.DataFrame:
    """Fitted decay rate of the simulated estimation error vs the spectral abscissa.

    Parameters
    ----------
    observers : dict
        Name -> gains.
    t_final : float, optional
        Simulation length [s].

    Returns
    -------
    DataFrame
        One row per case; ``attrs['simulation']`` holds the
        :class:`~ftcblocks.observer_analysis.ErrorSimulation` (for the figure).
    """
    cases = _decay_cases(observers)
    sim = _simulate_cases(cases, t_final)
    rows = []
    for j, (n, g) in enumerate(cases.items()):
        ab = oa.spectral_abscissa(*_args(g), verify=False).abscissa
        fit = oa.fit_decay_rate(sim.t, sim.dtilde[:, j], t_min=0.5, t_max=2.0)
        rows.append(
            {
                "case": n,
                "abscissa": ab,
                "fitted_rate": fit,
                "rel_diff": (fit - ab) / abs(ab),
                "window": "[0.5, 2.0] s",
                "signal": "envelope of |d̃|, e(0)=1, zero history, h=T/20",
            }
        )
    frame = pd.DataFrame(rows)
    frame.attrs["simulation"] = sim
    return frame


def dc_gain_table(observers: dict[str, Gains], t_final: float = 10.0) -> pd.DataFrame:
    """DC gain formula vs d̂ at the end of a long exact simulation with d_l = 1.

    Parameters
    ----------
    observers : dict
        Name -> gains.
    t_final : float, optional
        Simulation length [s].
    """
    cases = _decay_cases(observers)
    sim = _simulate_cases(cases, t_final, e0=0.0, d=1.0)
    dc = pd.DataFrame(
        {
            "case": list(cases),
            "dc_gain_formula": [
                oa.estimation_dc_gain(g["q"], g["l1"], g["l2"], g["l3"]) for g in cases.values()
            ],
            "dhat_final_simulated": sim.dhat[-1],
            "t_final": t_final,
        }
    )
    dc["bias_formula"] = 1 - dc["dc_gain_formula"]
    dc["abs_diff"] = np.abs(dc["dc_gain_formula"] - dc["dhat_final_simulated"])
    return dc


def pade_table(observers: dict[str, Gains], results: dict, orders: tuple[int, ...]) -> pd.DataFrame:
    """Padé error-system eigenvalues nearest to the exact roots, per order.

    Parameters
    ----------
    observers : dict
        Name -> gains.
    results : dict
        Name -> spectral result (:func:`spectral_results`).
    orders : tuple of int
        Padé orders.
    """
    tabs = []
    for name, g in observers.items():
        tab = oa.pade_convergence(*_args(g), orders=orders, exact=results[name])
        tab.insert(0, "observer", name)
        tab["exact_abscissa"] = results[name].abscissa
        tabs.append(tab)
    return pd.concat(tabs, ignore_index=True)


# --- figures -------------------------------------------------------------------------------


def _roots_figure(results: dict):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    oa.plot_roots(results, ax=axes[0], im_max=2700)
    axes[0].set_title("roots of Δ(s) (upper half plane)")
    oa.plot_roots(results, ax=axes[1], im_max=60)
    axes[1].set_xlim(-20, 0)
    axes[1].set_title("zoom: low-frequency roots")
    return fig


def _estimation_figure(observers: dict[str, Gains]):
    import matplotlib.pyplot as plt

    w = np.logspace(-2, math.log10(3000), 600)
    frds = {n: oa.estimation_error_frd(*_args(g), w, name=n) for n, g in observers.items()}
    fig, ax = plt.subplots(figsize=(6.5, 4))
    oa.plot_estimation_error(frds, ax=ax)
    ax.set_title("exact estimation error |d̃/d|(jω); marks at 0.5, 1, 1.5 rad/s")
    return fig


def _chart_figure(x: str, y: str, tables: dict[str, pd.DataFrame]):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(tables), figsize=(5.6 * len(tables), 4.4), squeeze=False)
    for ax, (bname, df) in zip(axes[0], tables.items(), strict=True):
        base = df.attrs["base"]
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
    return fig


def _decay_figure(decay: pd.DataFrame):
    import matplotlib.pyplot as plt

    sim = decay.attrs["simulation"]
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for j, row in enumerate(decay.itertuples()):
        (line,) = ax.semilogy(sim.t, np.abs(sim.dtilde[:, j]) + 1e-300, lw=0.8, label=row.case)
        ax.semilogy(
            sim.t,
            np.abs(sim.dtilde[0, j]) * np.exp(row.abscissa * sim.t),
            "--",
            color=line.get_color(),
            lw=0.8,
        )
    ax.set_ylim(1e-14, 1e2)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|d̃(t)| (homogeneous, e(0) = 1)")
    ax.set_title("estimation error vs exp(abscissa·t) (dashed)")
    ax.legend(fontsize=7)
    return fig


def _pade_figure(pade: pd.DataFrame):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4))
    for (name, tgt), grp in pade.groupby(["observer", pade["target"].astype(str)], sort=False):
        ax.semilogy(grp["order"], grp["error"], "o-", label=f"{name} {tgt}")
    ax.set_xlabel("Padé order n")
    ax.set_ylabel("|nearest Padé eigenvalue − exact root| [1/s]")
    ax.set_title("Padé error system: convergence to the exact roots")
    ax.legend(fontsize=6)
    ax.grid(True, which="both", alpha=0.3)
    return fig


def _save_fig(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _save_csv(frame: pd.DataFrame, path: Path) -> Path:
    frame.to_csv(path, index=False)
    return path


def run(
    out_dir: str | Path,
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
        Name -> gains (keys q, l1, l2, l3, delay); default the paper's ILO and TLO.

    Returns
    -------
    dict
        ``files`` (list of written paths), ``summary`` (key numbers) and ``elapsed`` [s].
    """
    import matplotlib

    matplotlib.use("Agg", force=False)

    if int(grid_size) != grid_size or grid_size < 3:
        raise ValueError(f"grid_size must be an integer >= 3; got {grid_size!r}")
    t_start = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    obs = observers or paper_observers()
    results = spectral_results(obs)
    summary = {
        "spectrum": spectrum_table(obs, results),
        "sampled": sampled_table(obs, sampled_steps),
        "estimation": estimation_table(obs),
        "conditions": conditions_table(obs),
    }
    files = [
        _save_csv(summary["spectrum"], out / "spectrum.csv"),
        _save_csv(roots_table(obs, results), out / "roots.csv"),
        _save_fig(_roots_figure(results), out / "roots.png"),
        _save_csv(summary["sampled"], out / "sampled_spectrum.csv"),
        _save_csv(summary["estimation"], out / "estimation_error.csv"),
        _save_fig(_estimation_figure(obs), out / "estimation_error.png"),
        _save_csv(summary["conditions"], out / "conditions.csv"),
    ]
    charts = chart_tables(obs, int(grid_size), progress=progress)
    for x, y, tag, tables in charts:
        stem = f"chart_{_FILE_SYMBOL.get(x, x)}_{_FILE_SYMBOL.get(y, y)}{tag}"
        for bname, df in tables.items():
            suffix = f"_{bname}" if len(tables) > 1 else ""
            files.append(_save_csv(df, out / f"{stem}{suffix}.csv"))
        files.append(_save_fig(_chart_figure(x, y, tables), out / f"{stem}.png"))
    summary["charts"] = charts_summary(charts)
    files.append(_save_csv(summary["charts"], out / "charts_summary.csv"))
    summary["decay"] = decay_table(obs, decay_t_final)
    files.append(_save_fig(_decay_figure(summary["decay"]), out / "decay.png"))
    files.append(_save_csv(summary["decay"], out / "decay.csv"))
    summary["dc"] = dc_gain_table(obs, dc_t_final)
    files.append(_save_csv(summary["dc"], out / "dc_gain.csv"))
    pade = pade_table(obs, results, pade_orders)
    summary["pade"] = pade
    pade_out = pade.assign(target=pade["target"].astype(str), nearest=pade["nearest"].astype(str))
    files.append(_save_csv(pade_out, out / "pade_convergence.csv"))
    files.append(_save_fig(_pade_figure(pade), out / "pade_convergence.png"))

    elapsed = time.perf_counter() - t_start
    files.append(out / "report.md")
    files[-1].write_text(
        _report(
            *(summary[k] for k in ("spectrum", "sampled", "estimation", "conditions")),
            summary["charts"],
            summary["decay"],
            summary["dc"],
            pade,
            elapsed,
        ),
        encoding="utf-8",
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
