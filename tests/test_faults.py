"""Tests of ftcblocks.faults: the lumped-disturbance identity and the schedules."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks.faults import ActuatorFault, actuator_fault, fault_fraction
from ftcblocks.plant import DEFAULT_THRUSTER_MATRIX, PlantModel, attitude_f, attitude_plant

RNG = np.random.default_rng(1)


@pytest.mark.parametrize("seed", range(5))
def test_lumped_disturbance_identity(seed):
    """χ̇₂ with the delivered thrust equals f + J u + d_l with the commanded one."""
    rng = np.random.default_rng(seed)
    fault = ActuatorFault(rng.uniform(0, 1, 4), rng.normal(size=4))
    block = actuator_fault(fault)
    plant = attitude_plant()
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
    assert_allclose(fault_fraction(t, np.array([onset]), np.array([ramp])), [expected])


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
    block = actuator_fault(ActuatorFault.healthy(4))
    lam = RNG.uniform(0, 1, (4, 5))
    params = dict(block.params)
    params["fault.effectiveness"] = lam
    u = RNG.normal(size=(4, 5))
    inp = np.concatenate([u, np.zeros((3, 5))])
    out = block.outfcn(0.0, np.zeros((0, 5)), inp, params)
    assert out.shape == (7, 5)
    assert_allclose(out[:4], lam * u, rtol=1e-14)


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
    """J(u_a − u) + d equals the spec's JΔu + J(Λ − I)u + d without saturation."""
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
