"""Tests of ftcblocks.observer_analysis.timedomain: error simulation and decay-rate fit.

Tolerances are stated at each assertion. Independent truths: the spectral abscissa and the
chain limit ln|l1|/T.
"""

from __future__ import annotations

import math

import pytest
from _observer_analysis_cases import GAIN_SETS, ILO
from numpy.testing import assert_allclose

from ftcblocks import observer_analysis as oa


def test_growth_for_l1_above_one_matches_chain_in_simulation():
    q, l1, l2, l3, T = 16.0, 1.05, 9.0, 13.0, 0.02
    sim = oa.simulate_error_dynamics(q, l1, l2, l3, T, t_final=3.0, N=20)
    rate = oa.fit_decay_rate(sim.t, sim.dtilde, t_min=1.0, t_max=3.0)
    # Tolerance 5 %: the envelope carries the O(1/k^2) drift of the chain members.
    assert_allclose(rate, math.log(l1) / T, rtol=0.05)


@pytest.mark.parametrize("name", ["ILO", "TLO", "slow delay"])
def test_decay_rate_matches_spectral_abscissa(name):
    q, l1, l2, l3, T = GAIN_SETS[name]
    res = oa.spectral_abscissa(q, l1, l2, l3, T, verify=False)
    sim = oa.simulate_error_dynamics(
        q, l1, l2, l3, T, t_final=40 * T + 25 / abs(res.abscissa), N=20
    )
    t_min = 25 * T
    rate = oa.fit_decay_rate(sim.t, sim.dtilde, t_min=t_min, t_max=t_min + 12 / abs(res.abscissa))
    # Tolerance 5 %: the chain members approach ln|l1|/T as 1/k^2, so the envelope slope
    # converges slowly; 5 % separates it from the next root (ILO: -9.62, TLO: -13.3).
    assert_allclose(rate, res.abscissa, rtol=0.05)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: oa.simulate_error_dynamics(*ILO, t_final=1.0, N=3.5), "must be an integer"),
    ],
)
def test_bad_input_raises_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call()
