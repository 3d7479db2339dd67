"""Tests of ftcblocks.observer_analysis.conditions: the paper's sufficient conditions.

Tolerances are stated at each assertion. Independent truths: hand-computed values, the
reduced search vs the full search.
"""

from __future__ import annotations

import numpy as np
import pytest
from _observer_analysis_cases import GAIN_SETS
from numpy.testing import assert_allclose

from ftcblocks import observer_analysis as oa


def test_sufficient_conditions_hand_computed():
    # All constants 1: m1 = m2 = m3 = 4, a = 1 + 1 + 1/2 = 2.5.
    k = oa.sufficient_conditions(16, 0.2, 1.0, 0.3, np.ones(8))
    assert_allclose(k, [16 - 0.5 - 10.0, 1 - 10 * 0.04, 1 - 10 * 0.09], rtol=1e-12)
    kd = oa.sufficient_conditions(16, 0.2, 1.0, 0.3, np.ones(8), variant="derived")
    assert_allclose(kd[0], k[0] - 1, rtol=1e-12)


@pytest.mark.parametrize("variant", ["printed", "derived"])
@pytest.mark.parametrize("name", ["ILO", "TLO"])
def test_conditions_infeasible_at_paper_gains(name, variant):
    q, l1, l2, l3, _ = GAIN_SETS[name]
    cr = oa.check_sufficient_conditions(q, l1, l2, l3, variant=variant)
    assert not cr.feasible
    assert cr.reduced_margin < 0
    # The best k1 found is below lambda_min(Q) - l2^2 = 16 - 81, as the necessary bound says.
    assert cr.k[0] < 16 - 81
    if l3:
        assert cr.k[2] < 1 - 169
    assert any("l2^2 = 81" in v for v in cr.necessary_violations)


def test_conditions_feasible_for_small_gains_and_methods_agree():
    cr = oa.check_sufficient_conditions(16.0, 0.3, 1.0, 0.5)
    assert cr.feasible and cr.reduced_margin > 0
    k = oa.sufficient_conditions(16.0, 0.3, 1.0, 0.5, np.array(list(cr.constants.values())))
    assert k[0] > 0 and k[1] >= 0 and k[2] >= 0


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: oa.sufficient_conditions(16, 0.1, 1, 0.1, np.zeros(8)), "must all be > 0"),
        (lambda: oa.check_sufficient_conditions(16, 0.1, 1, 0.1, variant="x"), "variant"),
    ],
)
def test_bad_input_raises_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call()
