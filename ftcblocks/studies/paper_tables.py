"""Tables of the paper reproduction: the paper's numbers, ours, their ratio, the claims.

Each builder takes the per-run summaries of :func:`summarize` and returns a DataFrame whose
columns are stable (tests and the report rely on them).  The paper's values are those
reported in its Section 5; ``None`` where the paper reports nothing.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..blocks.observers import LearningObserverGains
from .paper_metrics import (
    OBSERVER_TOLERANCES,
    observer_summary,
    theory_bias,
    tracking_summary,
)
from .paper_runs import Case, RunResult

__all__ = [
    "AXES",
    "PAPER",
    "summarize",
    "rmse_table",
    "tracking_convergence_table",
    "observer_convergence_table",
    "observer_accuracy_table",
    "effort_bound_table",
    "claims_table",
    "variants_table",
    "CLAIMS",
]

#: Axis names of e₁ (roll, pitch, yaw) and of d_l.
AXES = ("roll", "pitch", "yaw")

#: Values reported in the paper's Section 5, per axis roll, pitch, yaw.
PAPER = {
    "rmse": {"ppb": (0.0094, 0.0152, 0.0081), "backstepping": (0.0213, 0.0387, 0.0195)},
    "tracking_convergence": {"ppb": (5.3, 5.8, 5.7), "backstepping": (7.0, 7.1, 7.2)},
    "observer_convergence": {"ilo": (0.3, 0.42, 0.49), "tlo": (5.1, 0.98, 5.3)},
    # The paper states "on average 94.1 % faster"; that is the roll figure (see *The model*).
    "observer_reduction_claimed_mean": 94.1,
}

CTRL_LABEL = {"ppb": "PPB", "backstepping": "without PPB"}

#: The paper's claims checked against every variant (column → statement).
CLAIMS = {
    "ppb_faster": "PPB converges faster than without PPB (tracking convergence, ILO)",
    "ppb_lower_rmse_whole": "PPB has lower RMSE than without PPB, whole run",
    "ppb_lower_rmse_window": "PPB has lower RMSE than without PPB, [T/2, T]",
    "ilo_faster": "ILO estimates faster than TLO (observer convergence rho = 0.20, PPB)",
    "ilo_faster_rho010": "ILO estimates faster than TLO (observer convergence rho = 0.10, PPB)",
    "ilo_more_accurate": "ILO estimates more accurately than TLO (RMSE of d_l - d_hat, PPB)",
    "bound_holds": "the prescribed bound holds (PPB with ILO and with TLO)",
}


def summarize(results: dict[Case, RunResult], t_final: float) -> dict[Case, dict]:
    """Tracking and observer metrics of every run.

    Parameters
    ----------
    results : dict
        Case → RunResult from :func:`~ftcblocks.studies.paper_runs.run_cases`.
    t_final : float
        Horizon the runs were asked for [s].
    """
    return {
        case: {
            "tracking": tracking_summary(r.frame, t_final=t_final, stopped=r.stopped),
            "observer": observer_summary(r.frame, t_final=t_final, stopped=r.stopped),
            "result": r,
        }
        for case, r in results.items()
    }


def _ratio(ours, paper):
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.asarray(ours, float) / np.asarray(paper, float)


def _reduction(a, b):
    # Percent reduction of a relative to b; inf/inf or nan gives nan.
    a, b = np.asarray(a, float), np.asarray(b, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = 100.0 * (1.0 - a / b)
    return np.where(np.isfinite(a) & np.isfinite(b), out, np.nan)


def _axis_rows(label_key: str, label: str, paper, ours, **extra) -> list[dict]:
    # One row per axis: the paper's value, ours, their ratio, and extra per-axis columns.
    return [
        {
            label_key: label,
            "axis": axis,
            "paper": paper[i],
            "ours": ours[i],
            "ratio": _ratio(ours[i], paper[i]),
            **{key: values[i] for key, values in extra.items()},
        }
        for i, axis in enumerate(AXES)
    ]


def _get(summaries, variant, observer, controller):
    return summaries[Case(variant, observer, controller)]


def rmse_table(summaries: dict, *, variant: str = "paper") -> pd.DataFrame:
    """Table 1: tracking RMSE per axis, PPB vs without PPB (ILO), whole run and [T/2, T].

    Parameters
    ----------
    summaries : dict
        From :func:`summarize`.
    variant : str, optional
        Which variant's runs.
    """
    rows = []
    for ctrl in ("ppb", "backstepping"):
        tr = _get(summaries, variant, "ilo", ctrl)["tracking"]
        paper = PAPER["rmse"][ctrl]
        for i, axis in enumerate(AXES):
            rows.append(
                dict(
                    controller=CTRL_LABEL[ctrl],
                    axis=axis,
                    paper_rad=paper[i],
                    ours_whole_rad=tr["rmse_whole"][i],
                    ratio_whole=_ratio(tr["rmse_whole"][i], paper[i]),
                    ours_window_rad=tr["rmse_window"][i],
                    ratio_window=_ratio(tr["rmse_window"][i], paper[i]),
                )
            )
    return pd.DataFrame(rows)


def tracking_convergence_table(summaries: dict, *, variant: str = "paper") -> pd.DataFrame:
    """Tracking convergence times per axis, PPB vs without PPB (ILO), and the reduction.

    Parameters
    ----------
    summaries : dict
        From :func:`summarize`.
    variant : str, optional
        Which variant's runs.
    """
    rows = []
    ours = {}
    for ctrl in ("ppb", "backstepping"):
        ours[ctrl] = _get(summaries, variant, "ilo", ctrl)["tracking"]["convergence"]
        paper = PAPER["tracking_convergence"][ctrl]
        rows += _axis_rows("controller", CTRL_LABEL[ctrl], paper, ours[ctrl])
    paper_red = _reduction(
        PAPER["tracking_convergence"]["ppb"], PAPER["tracking_convergence"]["backstepping"]
    )
    rows += _axis_rows(
        "controller", "reduction %", paper_red, _reduction(ours["ppb"], ours["backstepping"])
    )
    return pd.DataFrame(rows)


def observer_convergence_table(summaries: dict, *, variant: str = "paper") -> pd.DataFrame:
    """Observer convergence times per axis, ILO vs TLO (PPB loop), and the reduction.

    Parameters
    ----------
    summaries : dict
        From :func:`summarize`.
    variant : str, optional
        Which variant's runs.

    Notes
    -----
    Columns ``ours`` (rho = 0.20, primary) and ``ours_rho010`` (rho = 0.10); the
    ``reduction %`` rows compare ILO with TLO, the ``mean`` axis averages the three.
    """
    rho0, rho1 = OBSERVER_TOLERANCES
    rows, ours, ours1 = [], {}, {}
    for obs in ("ilo", "tlo"):
        conv = _get(summaries, variant, obs, "ppb")["observer"]["convergence"]
        ours[obs], ours1[obs] = conv[rho0], conv[rho1]
        paper = PAPER["observer_convergence"][obs]
        rows += _axis_rows("observer", obs.upper(), paper, ours[obs], ours_rho010=ours1[obs])
    paper_red = _reduction(
        PAPER["observer_convergence"]["ilo"], PAPER["observer_convergence"]["tlo"]
    )
    red, red1 = _reduction(ours["ilo"], ours["tlo"]), _reduction(ours1["ilo"], ours1["tlo"])
    rows += _axis_rows("observer", "reduction %", paper_red, red, ours_rho010=red1)
    rows.append(
        dict(
            observer="reduction %",
            axis="mean",
            paper=float(np.mean(paper_red)),
            ours=float(np.mean(red)),
            ratio=_ratio(np.mean(red), np.mean(paper_red)),
            ours_rho010=float(np.mean(red1)),
        )
    )
    return pd.DataFrame(rows)


def observer_accuracy_table(summaries: dict, *, variant: str = "paper") -> pd.DataFrame:
    """Observer bias (steady d̂/d_l gap) against theory, and estimation RMSE, ILO vs TLO.

    Parameters
    ----------
    summaries : dict
        From :func:`summarize`.
    variant : str, optional
        Which variant's runs.
    """
    gains = LearningObserverGains()
    rows = []
    for obs, g in (("ilo", gains), ("tlo", gains.traditional())):
        ob = _get(summaries, variant, obs, "ppb")["observer"]
        for i, axis in enumerate(AXES):
            theory = 100 * theory_bias(g.q[i], g.l1[i], g.l2[i], g.l3[i])
            rows.append(
                dict(
                    observer=obs.upper(),
                    axis=axis,
                    theory_bias_pct=theory,
                    ours_bias_pct=100 * ob["bias"][i],
                    ratio=_ratio(100 * ob["bias"][i], theory),
                    error_rmse=ob["rmse"][i],
                )
            )
    return pd.DataFrame(rows)


def _stop_text(result: RunResult) -> str:
    v = result.violation
    if v is None:
        return ""
    return (
        f"{type(v).__name__} at t = {v.time:.3f} s, axis {AXES[v.axis] if v.axis < 3 else v.axis}"
    )


def effort_bound_table(summaries: dict, *, variant: str = "paper") -> pd.DataFrame:
    """Control effort and the bound, for the four loops of one variant.

    Parameters
    ----------
    summaries : dict
        From :func:`summarize`.
    variant : str, optional
        Which variant's runs.
    """
    rows = []
    for case, s in summaries.items():
        if case.variant != variant:
            continue
        tr = s["tracking"]
        rows.append(
            dict(
                observer=case.observer.upper(),
                controller=CTRL_LABEL[case.controller],
                max_abs_u=tr["max_abs_u"],
                control_energy=tr["control_energy"],
                bound_held=tr["bound_held"],
                paper_bound=("holds (claimed)" if case.controller == "ppb" else "not enforced"),
                min_margin_roll=tr["min_margin"][0],
                min_margin_pitch=tr["min_margin"][1],
                min_margin_yaw=tr["min_margin"][2],
                t_end=tr["t_end"],
                stopped=_stop_text(s["result"]),
            )
        )
    return pd.DataFrame(rows)


def _axes_verdict(ok: np.ndarray) -> str:
    n = int(np.sum(ok))
    if n == 3:
        return "yes (3/3 axes)"
    if n == 0:
        return "no (0/3 axes)"
    return "partly (" + ", ".join(a for a, k in zip(AXES, ok, strict=True) if k) + ")"


def _compare(summaries, variant, first, second, values, *, full_run: bool) -> str:
    """Verdict of 'first run's value < second's' per axis.

    A stopped run has infinite convergence times (so a time comparison still means
    something) but no whole-run RMSE: with ``full_run`` a stopped run makes the claim n/a.
    """
    a, b = _get(summaries, variant, *first), _get(summaries, variant, *second)
    if full_run:
        for s in (a, b):
            if s["result"].stopped:
                return f"n/a: {s['result'].case.label} stopped ({_stop_text(s['result'])})"
    va, vb = values(a), values(b)
    # inf < inf is False: an axis on which neither run converged does not support the claim.
    verdict = _axes_verdict(np.asarray(va) < np.asarray(vb))
    stops = [
        f"{s['result'].case.label} stopped at {s['result'].violation.time:.3f} s"
        for s in (a, b)
        if s["result"].stopped
    ]
    return verdict if not stops else f"{verdict}; {'; '.join(stops)}"


def claims_table(summaries: dict, variants: tuple[str, ...]) -> pd.DataFrame:
    """Does each of the paper's claims (:data:`CLAIMS`) survive each variant?

    Parameters
    ----------
    summaries : dict
        From :func:`summarize`.
    variants : tuple of str
        Variants to tabulate (``'paper'`` first).
    """
    rho0, rho1 = OBSERVER_TOLERANCES
    ppb, without = ("ilo", "ppb"), ("ilo", "backstepping")
    ilo, tlo = ("ilo", "ppb"), ("tlo", "ppb")
    checks = {
        "ppb_faster": (ppb, without, lambda s: s["tracking"]["convergence"], False),
        "ppb_lower_rmse_whole": (ppb, without, lambda s: s["tracking"]["rmse_whole"], True),
        "ppb_lower_rmse_window": (ppb, without, lambda s: s["tracking"]["rmse_window"], True),
        "ilo_faster": (ilo, tlo, lambda s: s["observer"]["convergence"][rho0], False),
        "ilo_faster_rho010": (ilo, tlo, lambda s: s["observer"]["convergence"][rho1], False),
        "ilo_more_accurate": (ilo, tlo, lambda s: s["observer"]["rmse"], True),
    }
    rows = []
    for v in variants:
        row = {"variant": v}
        for key, (first, second, values, full_run) in checks.items():
            row[key] = _compare(summaries, v, first, second, values, full_run=full_run)
        lost = [_get(summaries, v, o, "ppb") for o in ("ilo", "tlo")]
        lost = [s["result"] for s in lost if not s["tracking"]["bound_held"]]
        row["bound_holds"] = (
            "yes (ILO and TLO)"
            if not lost
            else "no: "
            + "; ".join(f"{r.case.observer.upper()} {_stop_text(r) or 'margin <= 0'}" for r in lost)
        )
        rows.append(row)
    return pd.DataFrame(rows, columns=["variant", *CLAIMS])


def variants_table(summaries: dict, variants: tuple[str, ...]) -> pd.DataFrame:
    """Key numbers of every variant (means over the three axes), to read the claims by.

    Parameters
    ----------
    summaries : dict
        From :func:`summarize`.
    variants : tuple of str
        Variants to tabulate.
    """
    rho0 = OBSERVER_TOLERANCES[0]
    rows = []
    for v in variants:
        p, b = _get(summaries, v, "ilo", "ppb"), _get(summaries, v, "ilo", "backstepping")
        i, t = p, _get(summaries, v, "tlo", "ppb")
        rows.append(
            dict(
                variant=v,
                conv_ppb_s=float(np.mean(p["tracking"]["convergence"])),
                conv_without_s=float(np.mean(b["tracking"]["convergence"])),
                rmse_window_ppb=float(np.mean(p["tracking"]["rmse_window"])),
                rmse_window_without=float(np.mean(b["tracking"]["rmse_window"])),
                obs_conv_ilo_s=float(np.mean(i["observer"]["convergence"][rho0])),
                obs_conv_tlo_s=float(np.mean(t["observer"]["convergence"][rho0])),
                obs_rmse_ilo=float(np.mean(i["observer"]["rmse"])),
                obs_rmse_tlo=float(np.mean(t["observer"]["rmse"])),
                min_margin_ppb=float(np.min(p["tracking"]["min_margin"])),
                ppb_t_end_s=p["tracking"]["t_end"],
                ppb_stopped=_stop_text(p["result"]),
            )
        )
    return pd.DataFrame(rows)
