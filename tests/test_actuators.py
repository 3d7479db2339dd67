"""Tests of the actuator blocks against closed forms."""

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

from ftcblocks.blocks.actuators import (
    actuator_lag,
    delay_steps,
    rate_limiter,
    saturation,
    transport_delay,
)

H = 1e-3


def _run(sys, U, x0=None, t0=0.0):
    """Drive a sampled block with input columns U (n, K); return outputs (n, K)."""
    x = np.zeros(sys.nstates) if x0 is None else x0
    out = []
    for k in range(U.shape[1]):
        t = t0 + k * H
        out.append(sys.output(t, x, U[:, k]))
        x = sys.dynamics(t, x, U[:, k]) if sys.nstates else x
    return np.array(out).T


def test_lag_step_response_is_exact():
    tau = np.array([0.01, 0.02, 0.05, 0.1])
    lag = actuator_lag(tau, h=H)
    K = 300
    y = _run(lag, np.ones((4, K)))
    t = np.arange(K) * H
    # ZOH step exactly discretised: y(t_k) = 1 − exp(−t_k/τ), to rounding.
    assert_allclose(y, 1 - np.exp(-t[None, :] / tau[:, None]), atol=1e-12)


def test_continuous_lag_matches_closed_form():
    lag = actuator_lag(0.05, n=1, timebase="continuous")
    sol = solve_ivp(lambda t, x: lag.dynamics(t, x, [np.sin(3 * t)]), (0, 1), [0.0],
                    rtol=1e-10, atol=1e-12, dense_output=True)  # fmt: skip
    t = np.linspace(0, 1, 11)
    tau, w = 0.05, 3.0
    # τẏ + y = sin ωt from rest.
    exact = (np.sin(w * t) - w * tau * np.cos(w * t) + w * tau * np.exp(-t / tau)) / (
        1 + (w * tau) ** 2
    )
    assert_allclose(sol.sol(t)[0], exact, atol=1e-8)


def test_rate_limit_slope_and_tracking():
    lim = rate_limiter([2.0, 5.0, 1.0, 100.0], h=H)
    K = 1000
    y = _run(lim, np.ones((4, K)))
    t = np.arange(1, K + 1) * H
    expected = np.minimum(np.array([2.0, 5.0, 1.0, 100.0])[:, None] * t, 1.0)
    assert_allclose(y, expected, atol=1e-12)
    # Slow inputs pass unchanged.
    slow = 0.5 * np.sin(np.arange(K) * H)[None, :].repeat(4, 0)
    assert_allclose(_run(lim, slow)[:, 1:], slow[:, 1:], atol=1e-12)


def test_saturation_clips_and_fits_either_timebase():
    sat = saturation([-1, -2, 0, -0.5], [1, 2, 3, 0.5])
    assert sat.dt is None and sat.nstates == 0
    y = sat.output(0.0, [], np.array([5.0, -5.0, 1.5, 0.1]))
    assert_allclose(y, [1.0, -2.0, 1.5, 0.1])
    with pytest.raises(ValueError, match="lower < upper"):
        saturation(1.0, 1.0)


def test_sampled_delay_is_a_shifted_input():
    steps = [0, 1, 7, 20]
    delay = transport_delay(steps=steps, h=H)
    K = 100
    rng = np.random.default_rng(0)
    U = rng.normal(size=(4, K))
    y = _run(delay, U)
    for i, N in enumerate(steps):
        assert_allclose(y[i, N:], U[i, : K - N], atol=0)
        assert_allclose(y[i, :N], 0.0, atol=0)  # zero history


def test_delay_seconds_must_be_whole_samples():
    assert list(delay_steps([0.0, 0.002, 0.005], H, 3)) == [0, 2, 5]
    with pytest.raises(ValueError, match="whole multiple of the step"):
        transport_delay(0.0015, h=H)
    with pytest.raises(ValueError, match="exactly one"):
        transport_delay(0.002, steps=2)
    with pytest.raises(ValueError, match="integers"):
        transport_delay(steps=[1.5, 0, 0, 0])


def test_continuous_delay_is_the_pade_approximant():
    T, q = 0.02, 5
    block = transport_delay([T, 0.0], n=2, timebase="continuous", pade_order=q)
    lin = block.linearize(np.zeros(block.nstates), np.zeros(2))
    num, den = ct.pade(T, q)
    pade = ct.tf(num, den)
    w = np.logspace(0, 3, 20)
    resp = ct.frequency_response(lin, w)
    assert_allclose(resp.complex[0, 0], pade(1j * w), rtol=1e-8)
    assert_allclose(resp.complex[1, 1], 1.0, atol=1e-12)  # zero delay passes through
    assert_allclose(resp.complex[0, 1], 0.0, atol=1e-12)
    # and it approximates e^{-jωT} well below 1/T
    low = w < 100
    assert_allclose(pade(1j * w[low]), np.exp(-1j * w[low] * T), atol=1e-6)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: actuator_lag(-0.1), "tau"),
        (lambda: actuator_lag(0.1, timebase="sampled", h=None), "sample time"),
        (lambda: rate_limiter(0.0), "rate"),
        (lambda: transport_delay(-0.001), "delay"),
    ],
)
def test_bad_arguments_rejected(make, match):
    with pytest.raises(ValueError, match=match):
        make()


@pytest.mark.slow
def test_lag_parameters_vary_per_run_in_a_batch():
    """A run of a batch equals the same run alone (the kernel gets its own parameters)."""
    from ftcblocks.engines.api import simulate_batch
    from ftcblocks.paper import paper_loop

    loop = paper_loop().insert(actuator_lag(0.02), "u", to="fault")
    taus = [np.full(4, 0.01), np.full(4, 0.05)]
    # one dict per run
    both = simulate_batch(loop, 0.03, params_batch=[{"lag.tau": tau} for tau in taus])
    alone = simulate_batch(loop, 0.03, params_batch=[{"lag.tau": taus[1]}])
    col = list(both.output_labels).index("u_lag[0]")
    assert_allclose(both.outputs[:, col, 1], alone.outputs[:, col, 0], atol=1e-14)
    assert np.abs(both.outputs[:, col, 0] - both.outputs[:, col, 1]).max() > 1e-3


@pytest.mark.slow
def test_saturation_and_rate_limit_in_the_loop(engine):
    from ftcblocks.engines.api import simulate, trajectory_frame
    from ftcblocks.paper import paper_loop

    loop = (
        paper_loop()
        .insert(rate_limiter(2000.0), "u", to="fault")
        .insert(saturation(-8.0, 8.0), "u_rate_limit")
    )
    frame = trajectory_frame(simulate(loop, 0.05, engine=engine))
    u = frame[[f"u[{i}]" for i in range(4)]].to_numpy()
    limited = frame[[f"u_rate_limit[{i}]" for i in range(4)]].to_numpy()
    sat = frame[[f"u_rate_limit_saturation[{i}]" for i in range(4)]].to_numpy()
    assert np.abs(u).max() > 8.0  # the command does exceed the limit early on
    assert_allclose(sat, np.clip(limited, -8.0, 8.0), atol=1e-12)
    assert np.all(np.abs(np.diff(limited, axis=0)) <= 2000.0 * H + 1e-9)
