"""Tests of ftcblocks.observer_analysis.charts: stability charts.

Tolerances are stated at each assertion. Independent truths: the verified spectral abscissa
and the full condition search.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

from ftcblocks import observer_analysis as oa


def test_conditions_region_lies_inside_exact_stability_region():
    chart = oa.stability_chart(
        "l2",
        np.linspace(-4, 4, 9),
        "l3",
        np.linspace(-1, 1, 9),
        base=oa.PAPER_ILO,
        progress=False,
    )
    assert chart["conditions_feasible"].any()
    # A valid sufficient condition can only hold where the observer is exactly stable.
    assert chart.loc[chart["conditions_feasible"], "stable"].all()
    # Verdicts of the reduced grid and of the full search agree on a sample of points.
    for _, row in chart.iloc[::10].iterrows():
        cr = oa.check_sufficient_conditions(16.0, 0.88, row["l2"], row["l3"], maxiter=150)
        assert cr.feasible == bool(row["conditions_feasible"])


def test_stability_chart_agrees_with_verified_abscissa():
    chart = oa.stability_chart(
        "l1",
        np.linspace(-1.1, 1.1, 5),
        "l3",
        np.linspace(-30, 40, 5),
        progress=False,
        conditions=False,
    )
    assert isinstance(chart, pd.DataFrame) and len(chart) == 25
    for _, row in chart.iloc[::4].iterrows():
        res = oa.spectral_abscissa(16.0, row["l1"], 9.0, row["l3"], 0.02)
        assert res.roots_right_of_abscissa == 0
        assert_allclose(row["abscissa"], res.abscissa, atol=1e-8)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: oa.stability_chart("l1", [0.1], "l1", [0.2]), "two different names"),
    ],
)
def test_bad_input_raises_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call()
