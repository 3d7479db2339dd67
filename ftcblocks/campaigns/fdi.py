"""Scoring fault diagnosis in a campaign: per-run columns and the summary's ``fdi`` tables.

A run is scored when its loop has the diagnosis (outputs ``alarm``, ``isolated``,
``lambda_hat``, ``bias_hat``) and its fault is a :func:`~ftcblocks.fault_cases.fault_case`
(the truth is read from the run's ``fault.case_*`` parameters).  Definitions, per run:

- ``fdi_onset``: the fault's onset [s] (for an intermittent fault, the start of its first
  present window); NaN for a fault-free run or a fault after the run's end;
- ``fdi_detected_at``: first recorded time with the alarm on (NaN if never);
- ``fdi_delay``: detected_at − onset for an alarm at or after the onset;
- ``fdi_false_alarm``: 1 if the alarm came on before the onset (or in a fault-free run);
- ``fdi_missed``: 1 if a faulty run ended without an alarm after the onset;
- ``fdi_isolated``: the isolated set as a bit mask (thruster i ↔ 2ⁱ), and
  ``fdi_isolation_correct`` (1 if it equals the faulty set; NaN without an alarm);
- ``fdi_lambda_err``: max over the faulty thrusters of abs(λ̂ − λ) five seconds after the
  onset (λ = the case's severity for loss/intermittent, 0 for stuck; NaN for bias and
  drift, which leave λ = 1, or if the run ended earlier);
- ``fdi_free_hours``: fault-free armed flight time of the run [h]: from the detector's arming
  to the onset (or the run's end);
- ``fdi_peak_thrust``: max abs of the thrust sent to the thrusters (``u_alloc`` when the loop
  reconfigures, else ``u``);
- ``fdi_peak_thrust_post``: the same from the onset on (NaN for a fault-free run): the thrust
  the fault costs, where passive and reconfigured loops differ (both fly the same before).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ..blocks.diagnosis import garwood_upper
from ..blocks.faults import window_draw
from ..fault_cases import FAULT_KINDS, case_schedule, thruster_set

__all__ = ["FDI_SIGNALS", "FDI_COLUMNS", "fdi_signals", "fdi_run_metrics", "fdi_summary"]

#: Signal bases the scoring needs recorded.
FDI_SIGNALS = ("alarm", "isolated", "lambda_hat", "bias_hat", "u_alloc")

#: Per-run columns, in order.
FDI_COLUMNS = (
    "fdi_kind", "fdi_set", "fdi_onset", "fdi_detected_at", "fdi_delay", "fdi_false_alarm",
    "fdi_missed", "fdi_isolated", "fdi_isolation_correct", "fdi_lambda_err",
    "fdi_free_hours", "fdi_peak_thrust", "fdi_peak_thrust_post",
)  # fmt: skip

_LAMBDA_AFTER = 5.0


def fdi_signals(labels) -> list[str]:
    """The FDI signal bases a loop with these output labels produces.

    Parameters
    ----------
    labels : sequence of str
        The loop's output labels.
    """
    bases = {lab.split("[")[0] for lab in labels}
    return [s for s in FDI_SIGNALS if s in bases] if "alarm" in bases else []


def _block(labels, out, base):
    idx = [i for i, lab in enumerate(labels) if lab == base or lab.startswith(base + "[")]
    return out[:, idx]


def _true_onset(params: dict, sched: dict, faulty: tuple) -> float:
    kind = FAULT_KINDS[int(np.asarray(params["fault.case_kind"]).reshape(-1)[0])]
    onset = float(np.asarray(params["fault.case_onset"]).reshape(-1)[0])
    if kind != "intermittent":
        return onset
    first = math.inf
    for i in faulty:
        w, duty, seed = (sched[k][i] for k in ("intermittent_window", "intermittent_duty",
                                                "intermittent_seed"))  # fmt: skip
        if w <= 0:
            return onset
        for k in range(100000):
            if window_draw(int(seed), k) < duty:
                first = min(first, onset + k * w)
                break
    return first


def fdi_run_metrics(time, labels, outputs, params: dict, *, arm_time: float) -> dict:
    """The FDI columns of one run (see the module for the definitions).

    Parameters
    ----------
    time : ndarray, shape (nt,)
        Recorded times [s].
    labels : list of str
        Output labels.
    outputs : ndarray, shape (nt, ny)
        The run's outputs (NaN after a stop).
    params : dict
        The run's full parameter values (the ``fault.case_*`` keys are read).
    arm_time : float
        The detector's arming time [s].
    """
    row = dict.fromkeys(FDI_COLUMNS, np.nan)
    if "fault.case_kind" not in params:
        return row
    kind_code = int(np.asarray(params["fault.case_kind"]).reshape(-1)[0])
    mask = int(np.asarray(params["fault.case_thrusters"]).reshape(-1)[0]) if kind_code else 0
    faulty = thruster_set(mask)
    sched = case_schedule(params, m=len(_block(labels, outputs[:1], "lambda_hat")[0]))
    alarm = _block(labels, outputs, "alarm")[:, 0]
    ok = np.isfinite(alarm)
    t, alarm = time[ok], alarm[ok]
    out = outputs[ok]
    t_end = float(t[-1]) if t.size else 0.0
    onset = _true_onset(params, sched, faulty) if faulty else math.inf
    if onset > t_end:
        onset = math.inf
    row["fdi_kind"], row["fdi_set"] = float(kind_code), float(mask if faulty else 0)
    row["fdi_onset"] = onset if math.isfinite(onset) else np.nan
    on = np.flatnonzero(alarm > 0.5)
    detected = float(t[on[0]]) if on.size else np.nan
    row["fdi_detected_at"] = detected
    row["fdi_false_alarm"] = float(on.size > 0 and detected < onset)
    row["fdi_missed"] = float(math.isfinite(onset) and not (on.size and detected >= onset))
    if on.size and detected >= onset:
        row["fdi_delay"] = detected - onset
    row["fdi_free_hours"] = max(min(onset, t_end) - arm_time, 0.0) / 3600.0
    if on.size:
        iso = _block(labels, out, "isolated")[-1]
        row["fdi_isolated"] = float(sum(1 << i for i, v in enumerate(iso) if v > 0.5))
        row["fdi_isolation_correct"] = float(row["fdi_isolated"] == mask and bool(faulty))
    kind = FAULT_KINDS[kind_code]
    if faulty and kind in ("loss", "stuck", "intermittent") and math.isfinite(onset):
        k = np.searchsorted(t, onset + _LAMBDA_AFTER - 1e-9)
        if k < t.size:
            lam_hat = _block(labels, out, "lambda_hat")[k]
            truth = np.where(sched["stuck"] > 0, 0.0, sched["effectiveness"])
            row["fdi_lambda_err"] = float(max(abs(lam_hat[i] - truth[i]) for i in faulty))
    u = _block(labels, out, "u_alloc")
    if u.shape[1] == 0:
        u = _block(labels, out, "u")
    row["fdi_peak_thrust"] = float(np.max(np.abs(u))) if u.size else np.nan
    post = u[t >= onset] if math.isfinite(onset) else u[:0]
    row["fdi_peak_thrust_post"] = float(np.max(np.abs(post))) if post.size else np.nan
    return row


def _label(mask) -> str:
    if not np.isfinite(mask) or mask == 0:
        return "none"
    return "+".join(f"T{i + 1}" for i in thruster_set(mask))


def _quant(values, q=(0.05, 0.5, 0.95)) -> dict:
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if not v.size:
        return {f"q{p:g}": None for p in q} | {"n": 0}
    return {f"q{p:g}": float(np.quantile(v, p, method="inverted_cdf")) for p in q} | {
        "n": int(v.size)
    }


def _lower_fraction(x, y):
    """Fraction of the paired runs (both finite) where x < y; None without any."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    return float(np.mean(x[ok] < y[ok])) if ok.any() else None


def fdi_summary(table: pd.DataFrame, *, confidence: float = 0.95) -> dict:
    """The campaign's FDI tables, JSON-ready.

    Per variant and cell (fault kind × number of faulty thrusters): detection rate and
    delay quantiles, isolation rate, λ̂-error quantiles, P(held) and peak-thrust quantiles;
    per variant: false alarms per hour of fault-free flight with Garwood's one-sided upper
    bound, and the isolation confusion matrix (true set × isolated set, single and double
    faults).  ``paired``: passive against active on the same runs, per cell (P(held), the
    median peak thrust over the run and after the onset, and the fraction of the runs whose
    post-onset peak is lower in the second variant).

    Parameters
    ----------
    table : DataFrame
        The run table (with the FDI columns).
    confidence : float, optional
        One-sided level of the false-alarm bound.
    """
    sim = table[table["status"] != "error"].copy()
    for col in FDI_COLUMNS:  # a folder written before a column existed still summarises
        if col not in sim:
            sim[col] = np.nan
    sim["n_faulty"] = [len(thruster_set(s)) if np.isfinite(s) else 0 for s in sim["fdi_set"]]
    sim["kind"] = [FAULT_KINDS[int(k)] if np.isfinite(k) else "?" for k in sim["fdi_kind"]]
    out: dict = {"variants": {}, "definitions": __doc__}
    for variant, sub in sim.groupby("variant", sort=False):
        k = int(sub["fdi_false_alarm"].sum())
        hours = float(sub["fdi_free_hours"].sum())
        cells = []
        for (kind, nf), cell in sub.groupby(["kind", "n_faulty"], sort=True):
            faulty = cell[cell["fdi_onset"].notna()]
            cells.append(
                {
                    "kind": kind,
                    "n_faulty": int(nf),
                    "runs": int(len(cell)),
                    "detected": int((faulty["fdi_missed"] == 0).sum()),
                    "faulty_runs": int(len(faulty)),
                    "false_alarms": int(cell["fdi_false_alarm"].sum()),
                    "delay": _quant(faulty["fdi_delay"]),
                    "isolation_rate": float(faulty["fdi_isolation_correct"].fillna(0).mean())
                    if len(faulty)
                    else None,  # fmt: skip
                    "lambda_err": _quant(faulty["fdi_lambda_err"]),
                    "p_held": float(cell["bound_held"].mean()),
                    "peak_thrust": _quant(cell["fdi_peak_thrust"]),
                    "peak_thrust_post": _quant(cell["fdi_peak_thrust_post"]),
                }
            )
        faulty = sub[sub["fdi_onset"].notna() & (sub["n_faulty"] <= 2)]
        conf = pd.crosstab(
            faulty["fdi_set"].map(_label), faulty["fdi_isolated"].map(_label)
        ) if len(faulty) else pd.DataFrame()  # fmt: skip
        out["variants"][variant] = {
            "false_alarms": k,
            "fault_free_hours": hours,
            "false_alarms_per_hour": k / hours if hours else None,
            "false_alarms_per_hour_upper": garwood_upper(k, hours, confidence=confidence)
            if hours
            else None,  # fmt: skip
            "cells": cells,
            "confusion": {r: {c: int(v) for c, v in row.items()} for r, row in conf.iterrows()},
        }
    names = list(out["variants"])
    if len(names) == 2:
        a, b = (sim[sim["variant"] == n].set_index("run") for n in names)
        common = a.index.intersection(b.index)
        a, b = a.loc[common], b.loc[common]
        paired = []
        for (kind, nf), idx in a.groupby(["kind", "n_faulty"]).groups.items():
            paired.append(
                {
                    "kind": kind,
                    "n_faulty": int(nf),
                    "runs": int(len(idx)),
                    f"p_held[{names[0]}]": float(a.loc[idx, "bound_held"].mean()),
                    f"p_held[{names[1]}]": float(b.loc[idx, "bound_held"].mean()),
                    f"peak_thrust_median[{names[0]}]": float(
                        a.loc[idx, "fdi_peak_thrust"].median()),
                    f"peak_thrust_median[{names[1]}]": float(
                        b.loc[idx, "fdi_peak_thrust"].median()),
                    f"peak_thrust_post_median[{names[0]}]": float(
                        a.loc[idx, "fdi_peak_thrust_post"].median()),
                    f"peak_thrust_post_median[{names[1]}]": float(
                        b.loc[idx, "fdi_peak_thrust_post"].median()),
                    f"peak_thrust_post_lower[{names[1]}]": _lower_fraction(
                        b.loc[idx, "fdi_peak_thrust_post"], a.loc[idx, "fdi_peak_thrust_post"]),
                }
            )  # fmt: skip
        out["paired"] = paired
    return out
