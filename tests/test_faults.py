"""Tests of ftcblocks.blocks.faults: the lumped-disturbance identity, schedules, fault kinds."""

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks.blocks.faults import ActuatorFault, actuator_fault, fault_fraction_value, window_draw
from ftcblocks.blocks.plant import DEFAULT_THRUSTER_MATRIX, PlantModel, attitude_f, attitude_plant

RNG = np.random.default_rng(1)


@pytest.mark.parametrize("seed", range(5))
def test_lumped_disturbance_identity(seed):
    """χ̇₂ with the delivered thrust equals f + J u + d_l with the commanded one."""
    rng = np.random.default_rng(seed)
    fault = ActuatorFault(rng.uniform(0, 1, 4), rng.normal(size=4))
    block = actuator_fault(fault)
    plant = attitude_plant(timebase="continuous")
    model = PlantModel()
    x = rng.normal(size=6)
    u, d = rng.normal(size=4), rng.normal(size=3)
    out = block._out(0.0, np.zeros(0), np.concatenate([u, d]))
    ua, d_l = out[:4], out[4:]
    chi2_dot = plant._rhs(0.0, x, np.concatenate([ua, d]))[3:]
    f = attitude_f(x[:3], x[3:], model.k, model.omega0, model.sigma)
    assert_allclose(chi2_dot, f + DEFAULT_THRUSTER_MATRIX @ u + d_l, atol=1e-12)
    assert_allclose(ua, fault.effectiveness * u + fault.bias, atol=1e-14)


@pytest.mark.parametrize(
    "t, onset, ramp, expected",
    [
        (0.0, 0.0, 0.0, 1.0),  # constant fault from t = 0
        (0.99, 1.0, 0.0, 0.0),  # before an abrupt onset
        (1.0, 1.0, 0.0, 1.0),  # abrupt step at onset
        (1.5, 1.0, 2.0, 0.25),  # incipient: a quarter of the way
        (5.0, 1.0, 2.0, 1.0),  # incipient, complete
    ],
)
def test_fault_fraction(t, onset, ramp, expected):
    assert fault_fraction_value(t, onset, ramp) == pytest.approx(expected, abs=1e-15)


def test_ramp_effectiveness_through_block():
    fault = ActuatorFault([0.5, 1, 1, 1], [2.0, 0, 0, 0], onset=[1.0, 0, 0, 0], ramp=[2.0, 0, 0, 0])
    block = actuator_fault(fault)
    u = np.array([4.0, 1, 1, 1])
    inp = np.concatenate([u, np.zeros(3)])
    assert_allclose(block._out(0.5, [], inp)[0], 4.0)  # not yet started
    assert_allclose(block._out(2.0, [], inp)[0], 0.75 * 4.0 + 1.0)  # half-way
    assert_allclose(block._out(9.0, [], inp)[0], 0.5 * 4.0 + 2.0)


def test_outage():
    fault = ActuatorFault.healthy(4).with_outage(2, onset=3.0)
    block = actuator_fault(fault)
    inp = np.concatenate([np.ones(4), np.zeros(3)])
    assert_allclose(block._out(2.9, [], inp)[:4], 1.0)
    assert_allclose(block._out(3.0, [], inp)[:4], [1, 1, 0, 1])


def test_batch_of_fault_magnitudes():
    """Effectiveness given per run (m, B) gives each run its own delivered thrust."""
    from ftcblocks import simulate_batch
    from ftcblocks.paper import paper_loop

    loop = paper_loop()
    lam = RNG.uniform(0, 1, (4, 5))
    res = simulate_batch(loop, 0.01, params_batch={"fault.effectiveness": lam},
                         signals=["u", "ua"], progress=False)  # fmt: skip
    u, ua = res.output("u[0]"), res.output("ua[0]")
    bias = np.asarray(loop.params["fault.bias"])[0]
    # Thruster 1 delivers lambda_1 * u_1 + bias_1 in every run, each with its own lambda_1.
    assert_allclose(ua, lam[0][None, :] * u + bias, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(effectiveness=[1.2, 1, 1, 1], bias=0), r"\[0, 1\]"),
        (dict(effectiveness=[1, 1, 1, 1], bias=[0, 0]), "bias"),
        (dict(effectiveness=[1, 1, 1, 1], bias=0, onset=-1), "onset"),
        (dict(effectiveness=[1, 1, 1, 1], bias=0, ramp=[0, 0, -1, 0]), "ramp"),
    ],
)
def test_bad_fault_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ActuatorFault(**kwargs)


def test_fault_thruster_count_must_match_J():
    with pytest.raises(ValueError, match="4 columns"):
        actuator_fault(ActuatorFault.healthy(3), J=DEFAULT_THRUSTER_MATRIX)


def test_lumped_disturbance_matches_spec_formula():
    """J(u_a − u) + d equals the model's JΔu + J(Λ − I)u + d without saturation."""
    rng = np.random.default_rng(7)
    lam, bias = rng.uniform(0, 1, 4), rng.normal(size=4)
    u, d = rng.normal(size=4), rng.normal(size=3)
    J = DEFAULT_THRUSTER_MATRIX
    out = actuator_fault(ActuatorFault(lam, bias))._out(0.0, [], np.concatenate([u, d]))
    assert_allclose(out[4:], J @ bias + J @ ((lam - 1) * u) + d, atol=1e-12)


def test_saturation_limits_thrust_and_enters_d_l():
    block = actuator_fault(ActuatorFault([0.5, 1, 1, 1], [1.0, 0, 0, 0]), limit=2.0)
    u, d = np.array([5.0, -3.0, 1.0, 0.0]), np.zeros(3)
    out = block._out(0.0, [], np.concatenate([u, d]))
    assert_allclose(out[:4], [0.5 * 2.0 + 1.0, -2.0, 1.0, 0.0])
    assert_allclose(out[4:], DEFAULT_THRUSTER_MATRIX @ (out[:4] - u), atol=1e-12)
    with pytest.raises(ValueError, match="limit must be > 0"):
        actuator_fault(limit=0.0)


# --- the fault kinds, each against a hand-computed thrust ------------------------------

H = 0.1


def run_block(block, u_seq, x0=None):
    """Delivered thrust of a sampled fault block driven by a command sequence (python-control)."""
    m = u_seq.shape[0]
    t = np.arange(u_seq.shape[1]) * H
    U = np.concatenate([u_seq, np.zeros((3, t.size))])
    resp = ct.input_output_response(block, t, U, 0 if x0 is None else x0)
    return t, resp.outputs[:m]


def test_stuck_thruster_freezes_at_its_onset_value():
    """Lock-in-place: from the first sample at/after onset the delivered thrust is frozen."""
    fault = ActuatorFault([0.5, 1, 1, 1], [1.0, 0, 0, 0]).with_stuck(0, onset=0.25)
    block = actuator_fault(fault, h=H)
    assert block.nstates == 8
    u0 = np.array([1.0, 2.0, 3.0, 10.0, 20.0, 30.0])  # thruster 0's command at t = 0, 0.1, ...
    u_seq = np.vstack([u0, np.ones((3, 6))])
    t, ua = run_block(block, u_seq)
    # Healthy before the onset (shared by the thruster's faults); t = 0.3 is the first
    # sample >= 0.25: 0.5·10 + 1 = 6, then held whatever the command.
    assert_allclose(ua[0], [1.0, 2.0, 3.0, 6.0, 6.0, 6.0], rtol=0, atol=1e-15)
    assert_allclose(ua[1:], 1.0)


def test_drift_is_a_bias_growing_after_onset():
    fault = ActuatorFault(np.ones(4), [0.5, 0, 0, 0], onset=[1.0, 0, 0, 0], drift=[0.2, 0, 0, -0.1])
    block = actuator_fault(fault)
    inp = np.concatenate([np.full(4, 2.0), np.zeros(3)])
    assert_allclose(block.output(0.5, [], inp)[:4], [2.0, 2.0, 2.0, 2.0 - 0.05])
    # thruster 0: 2 + 0.5 + 0.2·(3 − 1) = 2.9; thruster 3 (onset 0): 2 − 0.1·3 = 1.7
    assert_allclose(block.output(3.0, [], inp)[:4], [2.9, 2.0, 2.0, 1.7], atol=1e-14)


def splitmix_draw(seed: int, k: int) -> float:
    """Reference of the intermittent draw, in Python integers (mod 2**64)."""
    mask = (1 << 64) - 1
    z = (seed * 0x9E3779B97F4A7C15 + (k + 1) * 0xBF58476D1CE4E5B9) & mask
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & mask
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask
    z ^= z >> 31
    return (z >> 11) / 2.0**53


@pytest.mark.parametrize("seed", [0, 7, 123456789])
def test_window_draw_is_splitmix(seed):
    for k in (0, 1, 2, 1000):
        assert window_draw(seed, k) == splitmix_draw(seed, k)


def test_intermittent_fault_follows_its_seeded_windows():
    W, duty, seed, onset = 0.5, 0.4, 11, 1.0
    fault = ActuatorFault(
        [0.2, 1, 1, 1], [1.0, 0, 0, 0], onset=[onset, 0, 0, 0],
        intermittent_window=[W, 0, 0, 0], intermittent_duty=[duty, 1, 1, 1],
        intermittent_seed=[seed, 0, 0, 0],
    )  # fmt: skip
    block = actuator_fault(fault)
    inp = np.concatenate([np.full(4, 3.0), np.zeros(3)])
    present = []
    for t in onset + W * (np.arange(40) + 0.3):
        k = int((t - onset) // W)
        on = splitmix_draw(seed, k) < duty
        present.append(on)
        expected = 0.2 * 3.0 + 1.0 if on else 3.0
        assert block.output(t, [], inp)[0] == pytest.approx(expected, abs=1e-14)
    assert 0 < sum(present) < 40  # both states occur
    assert block.output(0.9, [], inp)[0] == 3.0  # nothing before onset


def test_intermittent_duty_fraction():
    """Over many windows the fraction with the fault present approaches the duty."""
    draws = np.array([window_draw(5, k) for k in range(4000)])
    assert abs(np.mean(draws < 0.3) - 0.3) < 0.03  # 4 sigma of a binomial(4000, 0.3)


def test_fault_kinds_combine_on_one_thruster():
    """Effectiveness, bias ramp, drift and saturation together on thruster 1."""
    fault = ActuatorFault(
        [1, 0.6, 1, 1], [0, 1.0, 0, 0], onset=[0, 2.0, 0, 0], ramp=[0, 2.0, 0, 0],
        drift=[0, 0.5, 0, 0],
    )  # fmt: skip
    block = actuator_fault(fault, limit=[np.inf, 4.0, np.inf, np.inf])
    u = np.array([1.0, 10.0, 1.0, 1.0])
    out = block.output(3.0, [], np.concatenate([u, np.zeros(3)]))
    # ρ = 0.5: Λ = 1 − 0.4·0.5 = 0.8; sat(10) = 4; Δu = 1·0.5 + 0.5·1 = 1; the delivered
    # 0.8·4 + 1 = 4.2 is clipped to the limit 4 (a thruster never exceeds its maximum).
    assert_allclose(out[1], 4.0, atol=1e-14)
    below = block.output(3.0, [], np.concatenate([[1.0, 3.0, 1.0, 1.0], np.zeros(3)]))
    assert_allclose(below[1], 0.8 * 3.0 + 1.0, atol=1e-14)
    assert_allclose(out[4:], DEFAULT_THRUSTER_MATRIX @ (out[:4] - u), atol=1e-12)


def test_stuck_refused_without_its_states():
    fault = ActuatorFault.healthy(4).with_stuck(1, onset=1.0)
    with pytest.raises(ValueError, match="sampled timebase"):
        actuator_fault(fault, timebase="continuous")
    block = actuator_fault(ActuatorFault.healthy(4))  # static: no lock-in-place states
    with pytest.raises(ValueError, match="lock_in_place=True"):
        block.output(0.0, [], np.zeros(7), params={"fault.stuck": [0, 1, 0, 0]})
    stateful = actuator_fault(ActuatorFault.healthy(4), lock_in_place=True)
    assert stateful.nstates == 8


@pytest.mark.parametrize(
    "key, value, match",
    [
        ("fault.effectiveness", [1.2, 1, 1, 1], r"fault.effectiveness must lie in \[0, 1\]"),
        ("fault.intermittent_duty", [0.5, 2, 1, 1], "fault.intermittent_duty"),
        ("fault.intermittent_seed", [0.5, 0, 0, 0], "fault.intermittent_seed must be integers"),
        ("fault.stuck", [0.5, 0, 0, 0], "fault.stuck must be 0 or 1"),
        ("plant.J", np.zeros((3, 4)), "plant.J has rank 0"),
    ],
)
def test_bad_fault_parameters_rejected_at_packing(key, value, match):
    block = actuator_fault()
    with pytest.raises(ValueError, match=match):
        block.output(0.0, [], np.zeros(7), params={key: value})
