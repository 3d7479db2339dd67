"""Tests of ftcblocks.observers: steady bias, exact delays, Padé convergence, validation."""

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks.benches import observer_bench, observer_bench_initial_state
from ftcblocks.observers import LearningObserverGains, learning_observer, pade_realization
from ftcblocks.simulate import time_grid
from ftcblocks.sources import DisturbanceSignal


def run_bench(gains, disturbance, *, timebase, h=1e-3, pade_order=5, t_final=3.0):
    bench = observer_bench(gains, disturbance, timebase=timebase, h=h, pade_order=pade_order)
    grid = time_grid(t_final, h if timebase == "sampled" else 1e-3)
    kwargs = {}
    if timebase == "continuous":
        kwargs = dict(solve_ivp_method="RK45", solve_ivp_kwargs=dict(rtol=1e-8, atol=1e-10))
    return ct.input_output_response(bench, grid, 0, observer_bench_initial_state(bench), **kwargs)


@pytest.mark.parametrize(
    "gains, bias",
    [(LearningObserverGains.paper_ilo(), 0.080), (LearningObserverGains.paper_tlo(), 0.176)],
)
def test_constant_disturbance_bias(gains, bias):
    """d̂ → d_l / (1 + Q(1−l₁)/(l₂+l₃)): 8.0 % short for the ILO, 17.6 % for the TLO."""
    d = np.array([1.0, -2.0, 0.5])
    resp = run_bench(gains, DisturbanceSignal.constant(d), timebase="sampled")
    ratio = resp.outputs[3:6, -1] / d
    assert_allclose(1 - ratio, bias, atol=5e-4)  # the spec's one-decimal percentages
    assert_allclose(ratio, gains.steady_gain, rtol=1e-7)  # and the exact formula


def test_sampled_observer_obeys_learning_law_with_exact_delay():
    """The output satisfies d̂[k] = l₁d̂[k−N] + l₂χ̃[k] + l₃χ̃[k−N] with N = Tᵢ/h exactly."""
    gains = LearningObserverGains.paper_ilo()
    resp = run_bench(gains, DisturbanceSignal.paper(), timebase="sampled", t_final=0.2)
    dhat, chi2, chi2hat = resp.outputs[3:6], resp.outputs[6:9], resp.outputs[9:12]
    xt = chi2 - chi2hat
    N = 20
    k = np.arange(N, dhat.shape[1])
    expected = 0.88 * dhat[:, k - N] + 9.0 * xt[:, k] + 13.0 * xt[:, k - N]
    assert_allclose(dhat[:, k], expected, rtol=1e-12, atol=1e-12)
    # zero history: for k < N the delayed terms are zero
    assert_allclose(dhat[:, 1:N], 9.0 * xt[:, 1:N], rtol=1e-12, atol=1e-14)


def test_pade_observer_converges_to_sampled():
    """The continuous observer approaches the sampled one as the order rises and h falls."""
    gains, dist = LearningObserverGains.paper_ilo(), DisturbanceSignal.paper()
    t_final = 1.5
    grid = time_grid(t_final, 1e-3)
    ref = {}
    for h in (1e-3, 2.5e-4):
        r = run_bench(gains, dist, timebase="sampled", h=h, t_final=t_final)
        ref[h] = np.array([np.interp(grid, r.time, r.outputs[3 + i]) for i in range(3)])
    err = {}
    for n in (1, 5):
        dhat = run_bench(gains, dist, timebase="continuous", pade_order=n, t_final=t_final).outputs[
            3:6
        ]
        for h, ref_h in ref.items():
            err[n, h] = np.sqrt(np.mean((dhat - ref_h) ** 2) / np.mean(ref_h**2))
    assert err[5, 2.5e-4] < 0.5 * err[1, 2.5e-4]  # the order matters once h is small
    assert err[5, 2.5e-4] < 0.7 * err[5, 1e-3]  # and h matters once the order is high
    assert err[5, 2.5e-4] < 5e-3


@pytest.mark.parametrize("order", [1, 3, 5, 8])
def test_pade_realization_matches_control_pade(order):
    A, B, C, D = pade_realization(0.02, order)
    num, den = ct.pade(0.02, order)
    w = np.array([1.0, 30.0, 100.0])
    s = 1j * w
    ss_resp = np.array([C @ np.linalg.solve(si * np.eye(order) - A, B) + D for si in s])
    assert_allclose(ss_resp, np.polyval(num, s) / np.polyval(den, s), rtol=1e-9)
    assert_allclose(np.abs(ss_resp), 1.0, rtol=1e-9)  # all-pass like the delay itself


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(q=0), "q"),
        (dict(delay=0.0), "delay"),
        (dict(l2=[1, 2]), "shape"),
    ],
)
def test_bad_gains_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LearningObserverGains(**kwargs)


def test_delay_not_multiple_of_step_rejected():
    with pytest.raises(ValueError, match="whole multiple of the step h = 0.003"):
        learning_observer(timebase="sampled", h=3e-3)


def test_bad_pade_order_rejected():
    with pytest.raises(ValueError, match="pade_order"):
        learning_observer(timebase="continuous", pade_order=0)


def test_tlo_is_ilo_without_l3():
    tlo = LearningObserverGains.paper_tlo()
    assert_allclose(tlo.l3, 0)
    assert_allclose(tlo.l2, LearningObserverGains.paper_ilo().l2)
