"""What a tuning study maximises, computed from a campaign's run table.

The objective is lexicographic:

1. maximise the one-sided lower confidence bound of P(held | controllable) — the
   probability that a run keeps its prescribed bound to the end, among the runs whose
   fault leaves the plant controllable (runs that raised are left out, and uncontrollable
   runs say nothing about a design);
2. among candidates with the same bound at the same number of runs, minimise a thrust
   measure: a quantile over the controllable runs of each run's peak commanded thrust
   (``'peak'``, the run table's ``max_abs_u``) or of its control energy (``'energy'``,
   ``control_energy``).

Optuna optimises one number, so the two are combined as ``bound - tie_break`` where
``tie_break`` lies in ``[0, half the smallest step of the bound at that run count)``: a
thrust difference can reorder candidates that hold the same number of runs, never two
that hold different numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pandas as pd
from scipy import stats as sps

from ..campaigns.stats import sample_quantile, wilson_interval

__all__ = [
    "INTERVALS",
    "THRUST_MEASURES",
    "Objective",
    "lower_bound",
    "bound_step",
    "table_statistics",
]

#: One-sided interval methods.
INTERVALS = ("wilson", "clopper-pearson")
#: Thrust measure → run-table column.
THRUST_MEASURES = {"peak": "max_abs_u", "energy": "control_energy"}


def lower_bound(k: int, n: int, *, confidence: float = 0.95, method: str = "wilson") -> float:
    """One-sided lower confidence bound of a binomial proportion k/n.

    Parameters
    ----------
    k : int
        Successes, 0 <= k <= n.
    n : int
        Trials (0 gives 0: no evidence).
    confidence : float, optional
        One-sided level in (0.5, 1): P(p >= bound) >= confidence.
    method : {'wilson', 'clopper-pearson'}, optional
        Wilson score bound (the lower end of the two-sided interval at level
        2·confidence − 1) or the exact Clopper–Pearson bound (beta quantile).
    """
    if method not in INTERVALS:
        raise ValueError(f"interval method must be one of {INTERVALS}; got {method!r}")
    if not 0.5 < confidence < 1:
        raise ValueError(f"confidence must be in (0.5, 1); got {confidence!r}")
    if n == 0:
        return 0.0
    if method == "wilson":
        return float(wilson_interval(int(k), int(n), confidence=2 * confidence - 1)[0])
    if k == 0:
        return 0.0
    return float(sps.beta.ppf(1 - confidence, k, n - k + 1))


@lru_cache(maxsize=256)
def bound_step(n: int, *, confidence: float = 0.95, method: str = "wilson") -> float:
    """Smallest change of :func:`lower_bound` between k and k + 1 held runs out of n.

    Parameters
    ----------
    n : int
        Runs.
    confidence : float, optional
        One-sided level.
    method : str, optional
        Interval method.
    """
    if n < 1:
        return 1.0
    b = np.array([lower_bound(k, n, confidence=confidence, method=method) for k in range(n + 1)])
    return float(np.min(np.diff(b)))


@dataclass(frozen=True)
class Objective:
    """How a run table is scored.

    Parameters
    ----------
    confidence : float, optional
        One-sided confidence of the lower bound.
    interval : {'wilson', 'clopper-pearson'}, optional
        Its method.
    thrust : {'peak', 'energy'}, optional
        Thrust measure.
    thrust_quantile : float, optional
        Quantile over the controllable runs of the per-run thrust measure.
    thrust_scale : float, optional
        Thrust at which the tie-break reaches half its range (thrust units, or units² s for
        ``'energy'``); only orders ties, never the bound.
    """

    confidence: float = 0.95
    interval: str = "wilson"
    thrust: str = "peak"
    thrust_quantile: float = 0.95
    thrust_scale: float = 100.0

    def __post_init__(self):
        lower_bound(0, 1, confidence=self.confidence, method=self.interval)
        if self.thrust not in THRUST_MEASURES:
            raise ValueError(
                f"[objective] thrust must be one of {list(THRUST_MEASURES)}; got {self.thrust!r}"
            )
        if not 0 < self.thrust_quantile <= 1:
            raise ValueError(
                f"[objective] thrust_quantile must be in (0, 1]; got {self.thrust_quantile!r}"
            )
        if not self.thrust_scale > 0:
            raise ValueError(f"[objective] thrust_scale must be > 0; got {self.thrust_scale!r}")

    def describe(self) -> str:
        """The objective in words (written into the report)."""
        return (
            f"maximise the one-sided {self.confidence:.0%} {self.interval} lower bound of "
            f"P(held | controllable); among equal bounds at equal run counts, minimise the "
            f"{self.thrust_quantile:g}-quantile over controllable runs of the per-run "
            f"{self.thrust} thrust ({THRUST_MEASURES[self.thrust]}) — lexicographic"
        )

    def value(self, stats: dict) -> float:
        """The number Optuna maximises: the bound minus a tie-break below half its step.

        Parameters
        ----------
        stats : dict
            From :func:`table_statistics`.
        """
        n = stats["n_controllable"]
        half = 0.5 * bound_step(n, confidence=self.confidence, method=self.interval)
        thrust = stats["thrust"]
        frac = 1.0 if not np.isfinite(thrust) else thrust / (thrust + self.thrust_scale)
        return float(stats["lower_bound"] - half * frac)


def table_statistics(table: pd.DataFrame, objective: Objective) -> dict:
    """Counts, probabilities, the lower bound and the thrust measure of a run table.

    Parameters
    ----------
    table : DataFrame
        A campaign run table with the ``status``, ``outcome`` and ``controllable`` columns.
    objective : Objective
        Interval and thrust definitions.

    Returns
    -------
    dict
        ``n`` (simulated runs), ``held``, ``p_held``, ``n_controllable``,
        ``held_controllable``, ``p_held_controllable``, ``lower_bound`` (of P(held |
        controllable)), ``lower_bound_held`` (of P(held)), ``thrust`` (the measure), and
        ``peak_thrust_max``.
    """
    missing = [c for c in ("status", "outcome", "controllable") if c not in table.columns]
    if missing:
        raise ValueError(
            f"the run table has no column(s) {missing}; tuning needs a campaign that records "
            "each run's outcome and controllability"
        )
    sim = table[table["status"] != "error"]
    held = sim["outcome"] == "held"
    ctrl = sim["controllable"].astype(bool)
    n, k = len(sim), int(held.sum())
    nc, kc = int(ctrl.sum()), int((held & ctrl).sum())
    col = THRUST_MEASURES[objective.thrust]
    values = sim.loc[ctrl, col].to_numpy(float) if col in sim else np.array([])
    values = values[np.isfinite(values)]
    if values.size:
        thrust = float(sample_quantile(values, objective.thrust_quantile))
    else:
        thrust = float("inf")
    peak = sim["max_abs_u"].to_numpy(float) if "max_abs_u" in sim else np.array([])
    peak = peak[np.isfinite(peak)]
    kw = dict(confidence=objective.confidence, method=objective.interval)
    return {
        "n": n,
        "held": k,
        "p_held": k / n if n else float("nan"),
        "n_controllable": nc,
        "held_controllable": kc,
        "p_held_controllable": kc / nc if nc else float("nan"),
        "lower_bound": lower_bound(kc, nc, **kw),
        "lower_bound_held": lower_bound(k, n, **kw),
        "thrust": thrust,
        "peak_thrust_max": float(peak.max()) if peak.size else float("nan"),
    }
