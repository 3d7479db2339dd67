"""Tests of ftcblocks.observer_analysis.transfer: DC gain, bias and frequency responses.

Tolerances are stated at each assertion. Independent truths: hand-computed fractions,
simulations (exact-delay simulator and the observer block of ftcblocks.blocks.observers).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from _observer_analysis_cases import GAIN_SETS, ILO
from numpy.testing import assert_allclose

from ftcblocks import observer_analysis as oa


def test_paper_biases_8_0_and_17_6_percent():
    ilo = oa.estimation_bias(16, 0.88, 9, 13)
    tlo = oa.estimation_bias(16, 0.88, 9, 0)
    # Hand computation: q(1-l1) = 1.92; bias = 1.92 / (1.92 + l2 + l3).
    assert_allclose([ilo, tlo], [1.92 / 23.92, 1.92 / 10.92], rtol=1e-12)
    assert (round(100 * ilo, 1), round(100 * tlo, 1)) == (8.0, 17.6)


@pytest.mark.parametrize("name", ["ILO", "TLO", "l2 negative"])
def test_dc_gain_matches_long_simulation(name):
    q, l1, l2, l3, T = GAIN_SETS[name]
    sim = oa.simulate_error_dynamics(q, l1, l2, l3, T, t_final=12.0, N=10, e0=0.0, d=1.0)
    # l2 negative decays slowest (rightmost root about -2/s): 12 s leaves < 1e-9.
    assert_allclose(sim.dhat[-1], oa.estimation_dc_gain(q, l1, l2, l3), atol=1e-8)
    fr = oa.estimation_frd(q, l1, l2, l3, T, [0.0])
    assert_allclose(np.asarray(fr.frdata).reshape(-1)[0].real, sim.dhat[-1], atol=1e-8)


def test_frequency_response_matches_sinusoidal_simulation():
    q, l1, l2, l3, T = ILO
    l3s = np.array([l3, 0.0])
    for w in (0.5, 1.0, 1.5):
        period = 2 * math.pi / w
        sim = oa.simulate_error_dynamics(
            q, l1, l2, l3s, T, t_final=4.0 + period, N=20, e0=0.0, d=lambda t, w=w: math.sin(w * t)
        )
        sel = sim.t >= 4.0
        basis = np.c_[np.sin(w * sim.t[sel]), np.cos(w * sim.t[sel])]
        coef = np.linalg.lstsq(basis, sim.dtilde[sel], rcond=None)[0]
        amp = np.hypot(coef[0], coef[1])
        table = oa.estimation_error_table([w])
        # Tolerance 1e-4 relative: FOH integration error O(h^2) at h = 1 ms, transient < 1e-10.
        assert_allclose(amp, table["error_gain"].to_numpy(), rtol=1e-4)


def test_estimation_table_values_and_ordering():
    tab = oa.estimation_error_table((0.0, 0.5, 1.0, 1.5))
    ilo = tab[tab.observer == "ILO"]["error_gain"].to_numpy()
    tlo = tab[tab.observer == "TLO"]["error_gain"].to_numpy()
    assert_allclose(ilo[0], 1.92 / 23.92, rtol=1e-12)
    assert_allclose(tlo[0], 1.92 / 10.92, rtol=1e-12)
    assert np.all(ilo < tlo)
    frd = oa.estimation_error_frd(*ILO, [0.5, 1.0, 1.5])
    assert_allclose(np.abs(np.asarray(frd.frdata)).reshape(-1), ilo[1:], rtol=1e-12)


@pytest.mark.parametrize("timebase", ["sampled", "continuous"])
@pytest.mark.parametrize("which", ["ILO", "TLO"])
def test_dc_gain_against_observer_block(which, timebase):
    obs_mod = pytest.importorskip("ftcblocks.blocks.observers")
    import control as ct

    from ftcblocks.blocks.plant import PlantModel

    gains = obs_mod.LearningObserverGains()
    if which == "TLO":
        gains = gains.traditional()
    block = obs_mod.learning_observer(gains, timebase=timebase, h=1e-3)
    model = PlantModel()
    J = np.asarray(model.J)
    d = np.array([1.0, -0.5, 2.0])
    # chi1 = chi2 = 0 (so f = 0 and the true chi2 stays 0) with J u = -d means d_l = d.
    u = np.linalg.pinv(J) @ (-d)
    t = np.arange(0, 3.0 + 1e-12, 1e-3) if timebase == "sampled" else np.linspace(0, 3.0, 301)
    U = np.concatenate([np.zeros(6), u])[:, None] * np.ones(t.size)
    x0 = obs_mod.observer_initial_state(block, np.zeros(3))
    # Tight solver tolerances: with solve_ivp's defaults (rtol 1e-3) the Padé block's d̂
    # settles about 2 % off the DC gain (observed), an integration error, not a model one.
    resp = ct.input_output_response(block, t, U, x0, solve_ivp_kwargs={"rtol": 1e-9, "atol": 1e-12})
    dhat = resp.outputs[:3, -1]
    expect = oa.estimation_dc_gain(16.0, 0.88, 9.0, 13.0 if which == "ILO" else 0.0) * d
    # Tolerance 1e-4 absolute: after 3 s the slowest mode (about -5.8/s sampled) leaves < 1e-7.
    assert_allclose(dhat, expect, atol=1e-4)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: oa.estimation_error_frd(*ILO, [-1.0]), "omega must be"),
    ],
)
def test_bad_input_raises_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_one_owner_of_the_gains_and_the_dc_gain():
    from ftcblocks.blocks.observers import LearningObserverGains
    from ftcblocks.studies.paper_metrics import theory_bias

    for gains, table in (
        (LearningObserverGains.paper_ilo(), oa.PAPER_ILO),
        (LearningObserverGains.paper_tlo(), oa.PAPER_TLO),
    ):
        # The analysis dicts are the observer's gains, with the observer's name for T_i.
        assert table == {
            "q": gains.q[0],
            "l1": gains.l1[0],
            "l2": gains.l2[0],
            "l3": gains.l3[0],
            "delay": gains.delay,
        }
        args = (table["q"], table["l1"], table["l2"], table["l3"])
        assert_allclose(oa.estimation_dc_gain(*args), gains.steady_gain[0], rtol=1e-15)
        assert_allclose(theory_bias(*args), 1 - gains.steady_gain[0], rtol=1e-15)


def test_dc_gain_of_an_unstable_gain_set_is_still_the_formula():
    # abs(l1) >= 1 is refused by LearningObserverGains, not by the analysis of gain sets.
    q, l1, l2, l3 = 16.0, 1.2, 9.0, 13.0
    assert_allclose(oa.estimation_dc_gain(q, l1, l2, l3), 1 / (1 + q * (1 - l1) / (l2 + l3)))
