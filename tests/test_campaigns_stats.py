"""Statistics of run tables (ftcblocks.campaigns.stats) against independent truths."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose
from scipy import stats

from ftcblocks.campaigns.stats import (
    bound_probability,
    failure_map,
    metric_names,
    metric_quantiles,
    sample_quantile,
    wilson_interval,
)


@pytest.mark.parametrize("k, n", [(0, 10), (3, 10), (10, 10), (47, 200), (1, 1)])
@pytest.mark.parametrize("conf", [0.9, 0.95])
def test_wilson_matches_scipy(k, n, conf):
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=conf, method="wilson")
    assert_allclose(wilson_interval(k, n, confidence=conf), (ci.low, ci.high), rtol=1e-12)


@pytest.mark.parametrize(
    "k, n, conf, match",
    [(1, 0, 0.95, "n must be"), (3, 2, 0.95, "k must be"), (1, 2, 1.0, "confidence")],
)
def test_wilson_rejects(k, n, conf, match):
    with pytest.raises(ValueError, match=match):
        wilson_interval(k, n, confidence=conf)


def _table():
    # Two variants on a 2 x 2 grid, 3 runs per cell; one run of A raised.
    rows = []
    rng = np.random.default_rng(0)
    for v in ("A", "B"):
        for x in (0.0, 1.0):
            for y in (0.3, 0.7):
                for r in range(3):
                    margin = (x + y - 0.6) + 0.01 * r + (0.1 if v == "B" else 0.0)
                    rows.append(
                        dict(
                            variant=v,
                            run=len(rows),
                            x=x,
                            y=y,
                            status="ok" if margin > 0 else "bound_violation",
                            message="",
                            bound_held=margin > 0,
                            loss_time=np.nan if margin > 0 else 2.0 + r,
                            min_margin=margin,
                            **{"conv_time[0]": np.inf if r == 2 else rng.uniform(1, 2)},
                        )
                    )
    table = pd.DataFrame(rows)
    table.loc[0, ["status", "bound_held", "min_margin"]] = ["error", False, np.nan]
    return table


def test_bound_probability_counts():
    table = _table()
    prob = bound_probability(table).set_index("variant")
    sim = table[table["status"] != "error"]
    for v in ("A", "B"):
        sub = sim[sim["variant"] == v]
        assert prob.loc[v, "n"] == len(sub)
        assert prob.loc[v, "held"] == int(sub["bound_held"].sum())
        lo, hi = wilson_interval(int(sub["bound_held"].sum()), len(sub))
        assert_allclose([prob.loc[v, "p_lo"], prob.loc[v, "p_hi"]], [lo, hi], rtol=1e-12)
    assert prob.loc["A", "n_error"] == 1 and prob.loc["B", "n_error"] == 0
    assert prob.loc["A", "n"] == 11


def test_quantiles_are_sample_values_and_handle_inf():
    table = _table()
    q = metric_quantiles(table, q=(0.0, 0.5, 1.0))
    row = q[(q["variant"] == "B") & (q["metric"] == "conv_time[0]")].iloc[0]
    vals = table[table["variant"] == "B"]["conv_time[0]"]
    assert row["q1"] == np.inf and row["q0"] == vals.min()
    assert row["q0.5"] in set(vals)
    assert set(metric_names(table)) == {"bound_held", "loss_time", "min_margin", "conv_time[0]"}


def test_failure_map_cells():
    table = _table()
    cells = failure_map(table, "x", "y")
    assert len(cells) == 8
    c = cells[(cells["variant"] == "A") & (cells["x"] == 0.0) & (cells["y"] == 0.3)].iloc[0]
    # Cell (0, 0.3) of A: margins -0.3 + 0.01 r, every run lost, one raised (left out).
    assert c["n"] == 2 and c["held"] == 0 and c["n_error"] == 1
    assert_allclose(c["value_min"], -0.29, rtol=1e-12)
    c = cells[(cells["variant"] == "B") & (cells["x"] == 1.0) & (cells["y"] == 0.7)].iloc[0]
    assert c["p"] == 1.0
    with pytest.raises(ValueError, match="no metric 'nope'"):
        failure_map(table, "x", "y", value="nope")
    with pytest.raises(ValueError, match=r"no column\(s\) \['z'\]"):
        failure_map(table, "x", "z")


def test_one_quantile_definition_for_the_median_and_the_quantile_table():
    """Before, loss_time_median was pandas' median (mean of the two middle values of an
    even count) and q0.5 the inverted-CDF sample value: two 'medians' (3.45 s, 2.93 s)."""
    lost = [2.9, 2.93, 3.97, 4.0]  # an even count, two clusters
    table = pd.DataFrame(
        dict(
            variant="A",
            run=range(6),
            status=["bound_violation"] * 4 + ["ok"] * 2,
            message="",
            bound_held=[False] * 4 + [True] * 2,
            loss_time=lost + [np.nan, np.nan],
            min_margin=[-1.0, -1.0, -1.0, -1.0, 1.0, 1.0],
        )
    )
    median = bound_probability(table)["loss_time_median"].iloc[0]
    q = metric_quantiles(table, metrics=["loss_time"])["q0.5"].iloc[0]
    # The lower middle value: the smallest x with at least half the values <= x.
    assert median == q == sample_quantile(lost, 0.5) == 2.93
    assert (
        failure_map(table.assign(x=0.0, y=0.0), "x", "y", value="loss_time")["value_median"].iloc[0]
        == 2.93
    )


@pytest.mark.parametrize("q", [0.0, 0.1, 0.25, 0.5, 0.75, 0.9, 1.0])
def test_sample_quantile_is_the_inverted_empirical_cdf(q):
    # Independent truth: the smallest sample x with #(values <= x) >= q n.
    vals = np.random.default_rng(3).normal(size=17)
    srt = np.sort(vals)
    k = max(int(np.ceil(q * vals.size)), 1)
    assert sample_quantile(vals, q) == srt[k - 1]
    assert np.isnan(sample_quantile([np.nan], q))
