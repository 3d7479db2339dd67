"""The Markdown report of the paper reproduction (``report.md``).

Tables are rendered from the DataFrames of :mod:`ftcblocks.studies.paper_tables`; each is
preceded by the definitions of its metrics and followed by a paragraph on where it differs
from the paper and why.  The paragraphs quote computed numbers, never hard-coded ones,
except the paper's.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .paper_metrics import STUDY_DEFINITIONS

__all__ = ["markdown_table", "render_report"]


def _fmt(value) -> str:
    if value is None:
        return "—"
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(value)
    if isinstance(value, (float, np.floating)):
        if math.isnan(value):
            return "—"
        if math.isinf(value):
            return "not converged" if value > 0 else "-inf"
        return f"{value:.4g}"
    return str(value).replace("|", "/")


def markdown_table(frame: pd.DataFrame) -> str:
    """A GitHub-flavoured Markdown table of ``frame`` (4 significant digits, — for NaN).

    Parameters
    ----------
    frame : DataFrame
        Table to render.
    """
    head = "| " + " | ".join(map(str, frame.columns)) + " |"
    rule = "|" + "|".join("---" for _ in frame.columns) + "|"
    body = ["| " + " | ".join(_fmt(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join([head, rule, *body])


def _defs(*keys: str) -> str:
    return "\n".join(f"- **{k}**: {STUDY_DEFINITIONS[k]}" for k in keys)


def _range(values) -> str:
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return "—"
    return f"{v.min():.3g}–{v.max():.3g}"


def _between(t: pd.DataFrame) -> int:
    lo = np.minimum(t["ours_whole_rad"], t["ours_window_rad"])
    hi = np.maximum(t["ours_whole_rad"], t["ours_window_rad"])
    return int(np.sum((t["paper_rad"] >= lo) & (t["paper_rad"] <= hi)))


def _rmse_text(t: pd.DataFrame) -> str:
    return (
        "The paper does not state over which window its Table 1 RMSE is taken (docs: "
        "*The model*, interpretation 12). "
        "With an initial roll error of −1.3 rad, an RMSE over the whole run cannot be below "
        "about 0.1 rad, so the paper's values (≈ 0.01–0.04 rad) must come from a "
        "post-transient window or another definition. Our whole-run RMSE is "
        f"{_range(t['ratio_whole'])} times the paper's; over the stated window [T/2, T] it "
        f"is {_range(t['ratio_window'])} times; the paper's value lies between the two on "
        f"{_between(t)} of {len(t)} rows. The window was fixed before the runs (the "
        "second half of the run) and not adjusted to approach the paper's numbers."
    )


def _tracking_text(t: pd.DataFrame) -> str:
    red = t[t["controller"] == "reduction %"]
    return (
        "The paper gives no convergence criterion; ours is a fixed absolute tolerance on e₁ "
        "(see the definition). Convergence times depend strongly on that tolerance, so "
        "the ratio to the paper's times says more about the criterion than about the "
        f"controller. Our ratios are {_range(t.loc[t['controller'] != 'reduction %', 'ratio'])}; "
        f"the PPB-vs-without reduction is {_range(red['ours'])} % against the paper's "
        f"{_range(red['paper'])} %. Both loops use the same gains Λ₁ = 0.6 I, Λ₂ = 10 I, "
        "ν = 0.5, which the paper does not give (docs: *The model*, interpretation 8)."
    )


def _faster(t: pd.DataFrame, column: str) -> str:
    ilo = t.loc[t["observer"] == "ILO", column].to_numpy(float)
    tlo = t.loc[t["observer"] == "TLO", column].to_numpy(float)
    n = int(np.sum(ilo < tlo))
    return f"the ILO is faster on {n} of 3 axes"


def _observer_conv_text(t: pd.DataFrame) -> str:
    mean = t[(t["observer"] == "reduction %") & (t["axis"] == "mean")].iloc[0]
    return (
        'The paper\'s "on average 94.1 % faster" is the roll figure alone: its per-axis '
        "reductions are 94.1 / 57.1 / 90.8 %, mean "
        f"{mean['paper']:.1f} % (docs: *The model*, interpretation 12). "
        "With the primary criterion (ρ = 0.20) "
        f"{_faster(t, 'ours')} (mean reduction {_fmt(mean['ours'])} %); with ρ = 0.10 "
        f"{_faster(t, 'ours_rho010')} (mean reduction {_fmt(mean['ours_rho010'])} %). "
        'Both thresholds were fixed before the runs. Which observer is "faster" thus '
        "depends on whether the threshold lies above or below the TLO's steady bias "
        "(17.6 % of d_l): above it, both settle within a few tenths of a second; below it, "
        "the TLO meets the threshold only where |d_l| happens to be small, so its "
        '"convergence time" measures the bias, not the transient (— in the reduction '
        "rows: the TLO did not converge within the run). The paper does not state its "
        "criterion, so neither column can be matched to its numbers directly. d_l also "
        "contains the chattering commanded thrust (true sgn term), which neither observer "
        "can follow; that sets a floor on |d_l − d̂|."
    )


def _accuracy_text(t: pd.DataFrame) -> str:
    ilo, tlo = t[t["observer"] == "ILO"], t[t["observer"] == "TLO"]
    return (
        "The paper reports no bias; the theory (docs: *The model*, *Learning observers*) "
        "predicts that for slowly "
        "varying d_l the estimate settles at 1/(1 + q(1 − l₁)/(l₂ + l₃)) of it: 8.0 % "
        "short for the ILO and 17.6 % for the TLO. Our measured biases are "
        f"{_range(ilo['ours_bias_pct'])} % (ILO) and {_range(tlo['ours_bias_pct'])} % (TLO), "
        f"{_range(t['ratio'])} times the theory. The theory is a DC gain while d_l varies "
        "(the 1 and 0.5 rad/s disturbance, the reference's 1.5 rad/s, the thrust chatter) "
        "and the least-squares gain keeps only the in-phase part, so an exact match is not "
        "expected. Estimation RMSE over the whole run: ILO "
        f"{_range(ilo['error_rmse'])}, TLO {_range(tlo['error_rmse'])} rad/s²; the ILO's is "
        f"smaller on {int(np.sum(ilo['error_rmse'].to_numpy() < tlo['error_rmse'].to_numpy()))}"
        " of 3 axes."
    )


def _effort_text(t: pd.DataFrame) -> str:
    ppb = t[t["controller"] == "PPB"]
    return (
        "The paper reports neither thrust magnitude nor control energy. The sgn robust term "
        "makes the commanded thrust chatter at the sample rate in the sampled-data model "
        "(docs: *The model*, interpretation 11), which dominates max |u| and the energy. "
        "The PPB bound held in "
        f"{int(ppb['bound_held'].sum())} of {len(ppb)} PPB runs of this variant; the "
        "smallest margin is reported per axis (the distance from e₁ to the nearer edge)."
    )


def render_report(
    *,
    tables: dict[str, pd.DataFrame],
    figures: dict[str, str],
    settings: dict,
    runtime_s: float,
    variant_notes: dict[str, str],
) -> str:
    """The whole ``report.md`` text.

    Parameters
    ----------
    tables : dict
        Table name → DataFrame (names of :func:`ftcblocks.studies.reproduce.run`).
    figures : dict
        Figure name → file name relative to the report.
    settings : dict
        Run settings to state at the top (engine, horizon, sample time, command).
    runtime_s : float
        Wall-clock time of the whole study [s].
    variant_notes : dict
        Variant name → one-line description.
    """
    out = ["# Reproduction of Chen et al., Actuators 2025, 14(9), 455 — Section 5", ""]
    out.append(
        "Sampled-data model (exact delays, true sgn, RK4 plant per step). "
        "Settings: " + ", ".join(f"{k} = `{v}`" for k, v in settings.items()) + "."
    )
    out.append(f"Study runtime: {runtime_s:.1f} s.")
    out.append("")
    out.append(
        "Every metric was defined before any run was looked at; no definition, window "
        "or threshold was tuned toward a paper number. *ratio* = ours / paper. "
        '"not converged" = the signal is above the tolerance at the last sample '
        "(or the run stopped)."
    )
    sections = [
        ("Table 1 — tracking RMSE (ILO)", "rmse", ("rmse_whole", "rmse_window"), _rmse_text),
        (
            "Tracking convergence times (ILO)",
            "tracking_convergence",
            ("tracking_convergence", "reduction"),
            _tracking_text,
        ),
        (
            "Observer convergence times (PPB loop)",
            "observer_convergence",
            ("observer_convergence", "reduction"),
            _observer_conv_text,
        ),
        (
            "Observer bias and accuracy (PPB loop)",
            "observer_accuracy",
            ("observer_bias", "observer_rmse"),
            _accuracy_text,
        ),
        (
            "Control effort and the bound",
            "effort_bound",
            ("max_abs_u", "control_energy", "bound_held", "min_margin"),
            _effort_text,
        ),
    ]
    for title, name, keys, text in sections:
        out += [
            "",
            f"## {title}",
            "",
            _defs(*keys),
            "",
            markdown_table(tables[name]),
            "",
            text(tables[name]),
        ]
    out += ["", "## Sensitivity: do the paper's claims survive each interpretation?", ""]
    out += [f"- **{k}**: {v}" for k, v in variant_notes.items()]
    out += [
        "",
        "Claims checked (per axis unless stated; *partly* lists the axes where it holds):",
        "",
    ]
    from .paper_tables import CLAIMS

    out += [f"- `{k}`: {v}" for k, v in CLAIMS.items()]
    out += [
        "",
        markdown_table(tables["claims"]),
        "",
        "Key numbers per variant (means over the three axes; ILO unless named):",
        "",
        markdown_table(tables["variants"]),
    ]
    if "as-printed" in variant_notes:
        out += [
            "",
            "With the faults as printed (Λ = diag(0.5, 0, 0, 0.3): thrusters 2 and 3 "
            "deliver nothing, rank(JΛ) = 2) the loop cannot produce the torque the law "
            "asks for, and the PPB run leaves its bound: the time and axis are in the "
            "`stopped` column and in the figure below. This is the reason the project's "
            "default reads the printed numbers as loss factors (docs: *The model*, "
            "interpretation 6).",
        ]
    out += ["", "## Figures", ""]
    out += [f"![{name}]({path})" for name, path in sorted(figures.items())]
    return "\n".join(out) + "\n"
