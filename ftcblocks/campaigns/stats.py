"""Statistics of a campaign's run table: how often the bound holds, metric quantiles, and
failure maps over a severity grid.

Runs whose status is ``'error'`` (they raised; nothing was simulated) are left out of every
probability and counted apart; runs stopped by a bound loss or a divergence count as not
holding the bound.

Every quantile (a median too) is one definition, :func:`sample_quantile`: the sample value
of the inverted empirical CDF, the smallest value :math:`x` with at least a fraction
:math:`q` of the values :math:`\\le x` (NumPy's ``method='inverted_cdf'``, Hyndman and
Fan's definition 1).  It is always one of the values (an infinite convergence time is a
well-defined quantile), and the median of an even count is the lower middle value, not
the mean of the two middle ones.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from scipy import stats as sps

__all__ = [
    "sample_quantile",
    "QUANTILE_DEFINITION",
    "wilson_interval",
    "bound_probability",
    "metric_quantiles",
    "failure_map",
    "metric_names",
    "ID_COLUMNS",
    "held_probability",
    "outcome_counts",
]

#: The quantile definition in words (written into reports).
QUANTILE_DEFINITION = (
    "sample quantile of the inverted empirical CDF: the smallest value x with at least a "
    "fraction q of the values <= x (numpy method='inverted_cdf'); a median of an even "
    "count is the lower middle value"
)


def sample_quantile(values, q):
    """Quantile(s) ``q`` of ``values``: the one definition campaigns use.

    Parameters
    ----------
    values : array_like
        The values (NaN left out; none left gives NaN).
    q : float or array_like
        Probabilities in [0, 1].

    Returns
    -------
    float or ndarray
        The smallest value x with at least a fraction q of the values <= x.
    """
    vals = np.asarray(values, dtype=float).ravel()
    vals = vals[~np.isnan(vals)]
    q = np.asarray(q, dtype=float)
    if not vals.size:
        return np.full(q.shape, np.nan) if q.ndim else np.nan
    out = np.quantile(vals, q, method="inverted_cdf")
    return float(out) if q.ndim == 0 else out


#: Run-table columns that identify a run or describe it in words.
ID_COLUMNS = ("variant", "run", "cell", "status", "outcome", "controllable", "message")

#: Columns that are metrics (the rest, besides ID_COLUMNS, are drawn parameter values).
_METRIC_PREFIXES = (
    "t_end",
    "bound_held",
    "loss_time",
    "loss_axis",
    "min_margin",
    "rmse_",
    "conv_time",
    "obs_",
    "max_abs_u",
    "control_energy",
    "thrust_integral",
    "sigma_min",
)


def wilson_interval(k: int, n: int, *, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k/n.

    Parameters
    ----------
    k : int
        Successes, 0 <= k <= n.
    n : int
        Trials, >= 1.
    confidence : float, optional
        Two-sided confidence level in (0, 1).
    """
    if not (isinstance(n, (int, np.integer)) and n >= 1):
        raise ValueError(f"n must be an integer >= 1; got {n!r}")
    if not (isinstance(k, (int, np.integer)) and 0 <= k <= n):
        raise ValueError(f"k must be an integer in [0, n = {n}]; got {k!r}")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must lie in (0, 1); got {confidence!r}")
    z = sps.norm.ppf(0.5 + confidence / 2)
    p = k / n
    denom = 1 + z**2 / n
    centre = (p + z**2 / (2 * n)) / denom
    half = z * np.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def metric_names(table: pd.DataFrame) -> list[str]:
    """The metric columns of a run table.

    Parameters
    ----------
    table : DataFrame
        A run table.
    """
    return [c for c in table.columns if c.startswith(_METRIC_PREFIXES)]


def _groups(table: pd.DataFrame, by: Sequence[str] | str):
    by = [by] if isinstance(by, str) else list(by)
    missing = [c for c in by if c not in table.columns]
    if missing:
        raise ValueError(f"no column(s) {missing} in the run table; columns: {list(table.columns)}")
    return by, table.groupby(by, sort=False) if by else [((), table)]


def bound_probability(
    table: pd.DataFrame, *, by: Sequence[str] | str = ("variant",), confidence: float = 0.95
) -> pd.DataFrame:
    """Probability that the bound holds per group, with its Wilson interval.

    Parameters
    ----------
    table : DataFrame
        A run table.
    by : str or sequence of str, optional
        Grouping columns (e.g. ``'variant'`` and the grid's keys).
    confidence : float, optional
        Confidence level of the interval.

    Returns
    -------
    DataFrame
        The ``by`` columns, then ``n`` (runs simulated), ``held``, ``p``, ``p_lo``,
        ``p_hi``, ``n_error`` (runs that raised, not in ``n``), and ``loss_time_median``.
    """
    by, groups = _groups(table, by)
    rows = []
    for key, sub in groups:
        key = key if isinstance(key, tuple) else (key,)
        sim = sub[sub["status"] != "error"]
        n, held = len(sim), int(sim["bound_held"].sum())
        lo, hi = wilson_interval(held, n, confidence=confidence) if n else (np.nan, np.nan)
        lost = sim["loss_time"].to_numpy(dtype=float)
        rows.append(
            {
                **dict(zip(by, key, strict=True)),
                "n": n,
                "held": held,
                "p": held / n if n else np.nan,
                "p_lo": lo,
                "p_hi": hi,
                "n_error": int(len(sub) - n),
                "loss_time_median": sample_quantile(lost, 0.5),
            }
        )
    return pd.DataFrame(rows)


def metric_quantiles(
    table: pd.DataFrame,
    *,
    q: Sequence[float] = (0.05, 0.5, 0.95),
    by: Sequence[str] | str = ("variant",),
    metrics: Sequence[str] | None = None,
) -> pd.DataFrame:
    """Quantiles of every metric per group (runs that raised left out).

    Quantiles are :func:`sample_quantile`'s (sample values, ``method='inverted_cdf'``), so
    that an infinite convergence time (never converged) is a well-defined quantile, not NaN.

    Parameters
    ----------
    table : DataFrame
        A run table.
    q : sequence of float, optional
        Probabilities in [0, 1].
    by : str or sequence of str, optional
        Grouping columns.
    metrics : sequence of str, optional
        Metric columns (all of :func:`metric_names` if omitted).

    Returns
    -------
    DataFrame
        Long format: the ``by`` columns, ``metric``, ``n`` (finite or infinite values
        used), then one column per quantile (``q0.05``, ...).
    """
    q = np.asarray(q, dtype=float)
    if q.ndim != 1 or np.any((q < 0) | (q > 1)):
        raise ValueError(f"q must be probabilities in [0, 1]; got {q}")
    metrics = metric_names(table) if metrics is None else list(metrics)
    by, groups = _groups(table, by)
    rows = []
    for key, sub in groups:
        key = key if isinstance(key, tuple) else (key,)
        sub = sub[sub["status"] != "error"]
        for m in metrics:
            vals = sub[m].to_numpy(dtype=float)
            vals = vals[~np.isnan(vals)]
            row = {**dict(zip(by, key, strict=True)), "metric": m, "n": int(vals.size)}
            qs = sample_quantile(vals, q)
            row.update({f"q{p:g}": float(v) for p, v in zip(q, qs, strict=True)})
            rows.append(row)
    return pd.DataFrame(rows)


def failure_map(
    table: pd.DataFrame,
    x: str,
    y: str,
    *,
    by: Sequence[str] | str = ("variant",),
    value: str = "min_margin",
    confidence: float = 0.95,
) -> pd.DataFrame:
    """Per cell of a 2-D severity grid: probability the bound holds and the worst margin.

    Parameters
    ----------
    table : DataFrame
        A run table.
    x, y : str
        The two grid columns (parameter keys, e.g. ``'fault.effectiveness[3]'``).
    by : str or sequence of str, optional
        Further grouping (one map per variant).
    value : str, optional
        Metric summarised by its smallest value per cell (``value_min``) and its median.
    confidence : float, optional
        Confidence level of the interval on ``p``.

    Returns
    -------
    DataFrame
        The ``by`` columns, ``x``, ``y``, then as :func:`bound_probability`, and
        ``value_min``, ``value_median``.
    """
    by = [by] if isinstance(by, str) else list(by)
    if value not in table.columns:
        raise ValueError(f"no metric {value!r} in the run table; metrics: {metric_names(table)}")
    prob = bound_probability(table, by=by + [x, y], confidence=confidence)
    sim = table[table["status"] != "error"]
    groups = sim.groupby(by + [x, y], sort=False)[value]
    agg = groups.agg(["min", lambda v: sample_quantile(v, 0.5)]).reset_index()
    agg.columns = [*by, x, y, "value_min", "value_median"]
    if "controllable" in sim.columns:
        frac = sim.groupby(by + [x, y], sort=False)["controllable"].mean()
        agg = agg.merge(frac.rename("controllable_fraction").reset_index(), on=by + [x, y])
    return prob.merge(agg, on=by + [x, y], how="left")


def _need(table: pd.DataFrame, columns: Sequence[str]) -> None:
    missing = [c for c in columns if c not in table.columns]
    if missing:
        raise ValueError(
            f"the run table has no column(s) {missing}: it was written before outcome classes "
            "existed; run the campaign again into a new folder to get them"
        )


def held_probability(
    table: pd.DataFrame, *, by: Sequence[str] | str = ("variant",), confidence: float = 0.95
) -> pd.DataFrame:
    """P(held) and P(held | controllable) per group, each with its Wilson interval.

    ``held`` is the outcome class ``'held'`` (:mod:`ftcblocks.outcomes`: the bound kept to
    the horizon, no tumble); ``controllable`` the rank test on J·Λ_eff.  Runs that raised
    (outcome ``'error'``) are left out of both.  P(held | controllable) is what a controller
    can be asked for: the uncontrollable runs fail whatever it does.

    Parameters
    ----------
    table : DataFrame
        A run table with the ``outcome`` and ``controllable`` columns.
    by : str or sequence of str, optional
        Grouping columns.
    confidence : float, optional
        Confidence level of the intervals.

    Returns
    -------
    DataFrame
        The ``by`` columns, then ``n`` (runs simulated), ``held``, ``p_held``,
        ``p_held_lo``, ``p_held_hi``, ``n_controllable``, ``held_controllable``,
        ``p_held_controllable``, ``p_held_controllable_lo``, ``p_held_controllable_hi``
        (NaN where no run of the group is controllable), ``n_error``.
    """
    _need(table, ("outcome", "controllable"))
    by, groups = _groups(table, by)
    rows = []

    def prop(k, n):
        lo, hi = wilson_interval(k, n, confidence=confidence) if n else (np.nan, np.nan)
        return (k / n if n else np.nan), lo, hi

    for key, sub in groups:
        key = key if isinstance(key, tuple) else (key,)
        sim = sub[sub["outcome"] != "error"]
        held = sim["outcome"] == "held"
        ctrl = sim["controllable"].astype(bool)
        n, k = len(sim), int(held.sum())
        nc, kc = int(ctrl.sum()), int((held & ctrl).sum())
        p, lo, hi = prop(k, n)
        pc, lc, hc = prop(kc, nc)
        rows.append(
            {
                **dict(zip(by, key, strict=True)),
                "n": n,
                "held": k,
                "p_held": p,
                "p_held_lo": lo,
                "p_held_hi": hi,
                "n_controllable": nc,
                "held_controllable": kc,
                "p_held_controllable": pc,
                "p_held_controllable_lo": lc,
                "p_held_controllable_hi": hc,
                "n_error": int(len(sub) - n),
            }
        )
    return pd.DataFrame(rows)


def outcome_counts(table: pd.DataFrame, *, by: Sequence[str] | str = ("variant",)) -> pd.DataFrame:
    """How many runs of each group fell in each outcome class (one column per class).

    Parameters
    ----------
    table : DataFrame
        A run table with the ``outcome`` column.
    by : str or sequence of str, optional
        Grouping columns.
    """
    from ..outcomes import OUTCOMES

    _need(table, ("outcome",))
    by = [by] if isinstance(by, str) else list(by)
    counts = table.groupby(by + ["outcome"], sort=False).size().unstack(fill_value=0)
    for name in OUTCOMES:
        if name not in counts.columns:
            counts[name] = 0
    return counts[list(OUTCOMES)].reset_index()
