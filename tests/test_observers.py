"""Tests of ftcblocks.blocks.observers: steady bias, exact delays, Padé convergence, validation."""

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks.benches import observer_bench, observer_bench_initial_state
from ftcblocks.blocks.observers import LearningObserverGains, learning_observer, pade_realization
from ftcblocks.blocks.sources import DisturbanceSignal
from ftcblocks.engines.api import time_grid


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
    assert_allclose(1 - ratio, bias, atol=5e-4)  # the docs' one-decimal percentages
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


@pytest.mark.parametrize("l1", [1.2, -1.0, [0.5, 1.0, 0.5]])
def test_unstable_learning_gain_rejected(l1):
    """abs(l1) >= 1 makes the neutral chain d(t) = l1 d(t - T) + ... unstable."""
    with pytest.raises(ValueError, match=r"abs\(l1\) < 1"):
        LearningObserverGains(l1=l1)


def test_one_builder_per_timebase():
    from ftcblocks.blocks.observers import continuous_learning_observer, sampled_learning_observer

    s, c = sampled_learning_observer(h=1e-3), continuous_learning_observer(pade_order=3)
    assert s.dt == 1e-3 and s.nstates == 3 + 6 * 20
    assert c.dt == 0 and c.nstates == 3 + 6 * 3
    assert learning_observer().nstates == s.nstates  # the default: sampled, h = 1 ms
    with pytest.raises(ValueError, match="timebase"):
        learning_observer(timebase="discrete")


def numpy_observer_rhs(x, u, gains, n, A, B, C, D):
    """The continuous observer of *The model* with Padé delays, in numpy (independent reference)."""
    from ftcblocks.blocks.plant import DEFAULT_THRUSTER_MATRIX, PlantModel, attitude_f

    model = PlantModel()
    chi1, chi2, ucmd = u[:3], u[3:6], u[6:]
    chi2hat = x[:3]
    pd, px = x[3 : 3 + 3 * n].reshape(n, 3), x[3 + 3 * n :].reshape(n, 3)
    xt = chi2 - chi2hat
    # d̂ = l1 (C pd + D d̂) + l2 x̃ + l3 (C px + D x̃), solved for d̂
    dhat = (gains.l1 * (C @ pd) + gains.l2 * xt + gains.l3 * (C @ px + D * xt)) / (1 - gains.l1 * D)
    f = attitude_f(chi1, chi2, model.k, model.omega0, model.sigma)
    rate = f + DEFAULT_THRUSTER_MATRIX @ ucmd + gains.q * xt + dhat
    dpd, dpx = A @ pd + np.outer(B, dhat), A @ px + np.outer(B, xt)
    return dhat, np.concatenate([rate, dpd.ravel(), dpx.ravel()])


@pytest.mark.parametrize("order", [1, 4])
def test_continuous_kernel_against_numpy_reference(order):
    gains = LearningObserverGains.paper_ilo()
    block = learning_observer(gains, timebase="continuous", pade_order=order)
    A, B, C, D = pade_realization(gains.delay, order)
    rng = np.random.default_rng(order)
    x, u = rng.normal(size=block.nstates), rng.normal(size=10)
    dhat, rhs = numpy_observer_rhs(x, u, gains, order, A, B, C, D)
    assert_allclose(block.output(0.0, x, u)[:3], dhat, rtol=1e-12, atol=1e-12)
    assert_allclose(block.output(0.0, x, u)[3:], x[:3], rtol=0)
    assert_allclose(block.dynamics(0.0, x, u), rhs, rtol=1e-11, atol=1e-11)


def test_sampled_update_against_numpy_reference():
    """One sampled update: forward Euler on χ̂₂, registers shifted by one, newest first."""
    from ftcblocks.blocks.plant import DEFAULT_THRUSTER_MATRIX, PlantModel, attitude_f

    gains = LearningObserverGains.paper_ilo()
    block = learning_observer(gains, h=1e-3)
    N, model = 20, PlantModel()
    rng = np.random.default_rng(9)
    x, u = rng.normal(size=block.nstates), rng.normal(size=10)
    dh, xh = x[3 : 3 + 3 * N].reshape(N, 3), x[3 + 3 * N :].reshape(N, 3)
    xt = u[3:6] - x[:3]
    dhat = gains.l1 * dh[-1] + gains.l2 * xt + gains.l3 * xh[-1]
    f = attitude_f(u[:3], u[3:6], model.k, model.omega0, model.sigma)
    chi2hat = x[:3] + 1e-3 * (f + DEFAULT_THRUSTER_MATRIX @ u[6:] + gains.q * xt + dhat)
    expected = np.concatenate(
        [chi2hat, np.vstack([dhat, dh[:-1]]).ravel(), np.vstack([xt, xh[:-1]]).ravel()]
    )
    assert_allclose(block.dynamics(0.0, x, u), expected, rtol=1e-13, atol=1e-13)
    assert_allclose(block.output(0.0, x, u)[:3], dhat, rtol=1e-14)


def test_nominal_model_keys():
    """The observer reads model.J, falling back to plant.J, falling back to its own plant."""
    from ftcblocks.blocks.plant import DEFAULT_THRUSTER_MATRIX

    block = learning_observer()
    rng = np.random.default_rng(2)
    x, u = rng.normal(size=block.nstates), rng.normal(size=10)
    J2 = 1.1 * DEFAULT_THRUSTER_MATRIX
    base = block.dynamics(0.0, x, u)
    via_plant = block.dynamics(0.0, x, u, params={"plant.J": J2})
    via_model = block.dynamics(
        0.0, x, u, params={"model.J": J2, "plant.J": DEFAULT_THRUSTER_MATRIX}
    )
    assert_allclose(via_plant, via_model, rtol=1e-15)
    assert_allclose(via_plant[:3] - base[:3], 1e-3 * 0.1 * DEFAULT_THRUSTER_MATRIX @ u[6:],
                    rtol=1e-9)  # fmt: skip
    assert "observer.J" not in block.params and "plant.J" not in block.params


def test_numpy_helpers_call_the_same_law():
    from ftcblocks.blocks.observers import learning_law

    rng = np.random.default_rng(0)
    a, b, c = rng.normal(size=(3, 3, 5))
    l1, l2, l3 = np.array([0.88, 0.5, 0.1]), np.full(3, 9.0), np.full(3, 13.0)
    assert_allclose(learning_law(a, b, c, l1, l2, l3),
                    l1[:, None] * a + l2[:, None] * b + l3[:, None] * c, rtol=1e-15)  # fmt: skip


# ---- the observers in control-affine form ----


def _observer_case(rng, obs):
    chi1 = np.array([0.5, 0.15, 1.2]) + 0.3 * rng.normal(size=3)
    chi2, u = rng.normal(size=3), 3 * rng.normal(size=4)
    x = rng.normal(size=obs.nstates)
    return x, np.concatenate([chi1, chi2, u])


@pytest.mark.parametrize("timebase", ["sampled", "continuous"])
@pytest.mark.parametrize(
    "gains", [LearningObserverGains.paper_ilo(), LearningObserverGains.paper_tlo()]
)
def test_affine_observer_with_the_papers_model_is_the_papers_bit_for_bit(timebase, gains):
    """G = I, F = f and no limit: the control-affine kernels give exactly the paper's
    outputs and state updates (sampled registers, continuous Padé states)."""
    paper = learning_observer(gains, timebase=timebase)
    affine = learning_observer(gains, timebase=timebase, saturated_input=True)
    rng = np.random.default_rng(7)
    for _ in range(5):
        x, inp = _observer_case(rng, paper)
        assert np.array_equal(paper.output(0.0, x, inp), affine.output(0.0, x, inp))
        assert np.array_equal(paper.dynamics(0.0, x, inp), affine.dynamics(0.0, x, inp))


def test_rigid_body_observer_state_equation_and_learning_law():
    """Continuous, rigid-body model: χ̂̇₂ = F + G (J sat(u) + d̂) + Q χ̃₂ and
    d̂ = [l₁ C p_d + l₂ ε + l₃ (C p_x + D ε)]/(1 − l₁ D), ε = G⁻¹ χ̃₂ (numpy reference)."""
    from ftcblocks.blocks.affine_model import affine_model
    from ftcblocks.blocks.plant import DEFAULT_THRUSTER_MATRIX as J

    gains = LearningObserverGains.paper_ilo()
    inertia = np.array([[210.0, 12.0, -8.0], [12.0, 390.0, 15.0], [-8.0, 15.0, 195.0]])
    obs = learning_observer(gains, timebase="continuous", model="rigid-body",
                            saturated_input=True)  # fmt: skip
    limit = np.array([1.0, 2.0, np.inf, 0.5])
    params = {"model.inertia": inertia, "fault.thrust_limit": limit}
    A, B, C, D = pade_realization(gains.delay, 5)
    rng = np.random.default_rng(8)
    for _ in range(3):
        x, inp = _observer_case(rng, obs)
        chi1, chi2, u = inp[:3], inp[3:6], inp[6:]
        F, G = affine_model(chi1, chi2, "rigid-body", inertia=inertia)
        eps = np.linalg.solve(G, chi2 - x[:3])
        pd, px = x[3:18].reshape(5, 3), x[18:33].reshape(5, 3)
        dhat = (gains.l1 * (C @ pd) + gains.l2 * eps + gains.l3 * (C @ px + D * eps)) / (
            1 - gains.l1 * D
        )
        rate = F + G @ (J @ np.clip(u, -limit, limit) + dhat) + gains.q * (chi2 - x[:3])
        y = obs.output(0.0, x, inp, params=params)
        dx = obs.dynamics(0.0, x, inp, params=params)
        assert_allclose(y[:3], dhat, rtol=1e-12, atol=1e-12)
        assert_allclose(dx[:3], rate, rtol=1e-12, atol=1e-10)
        assert_allclose(dx[18:33].reshape(5, 3), A @ px + np.outer(B, eps), rtol=1e-12,
                        atol=1e-10)  # fmt: skip


def test_sampled_rigid_body_observer_registers_hold_the_body_frame_error():
    """Sampled, rigid-body model: the newest χ̃₂-register entry is ε = G⁻¹ χ̃₂."""
    from ftcblocks.blocks.affine_model import affine_model

    obs = learning_observer(model="rigid-body")
    rng = np.random.default_rng(9)
    x, inp = _observer_case(rng, obs)
    _, G = affine_model(inp[:3], inp[3:6], "rigid-body")
    N = (obs.nstates - 3) // 6
    xn = obs.dynamics(0.0, x, inp)
    assert_allclose(xn[3 + 3 * N : 6 + 3 * N], np.linalg.solve(G, inp[3:6] - x[:3]), rtol=1e-12)
    assert_allclose(xn[3:6], obs.output(0.0, x, inp)[:3], rtol=0, atol=0)


def test_unknown_observer_model_rejected():
    with pytest.raises(ValueError, match="model must be one of"):
        learning_observer(model="quaternion")
