"""Tests of ftcblocks.controllers: α̇₁ against finite differences, the law, validation."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks.controllers import (
    ControllerGains,
    backstepping_controller,
    backstepping_virtual_control,
    ppb_controller,
    ppb_virtual_control,
    robust_term,
)
from ftcblocks.errors import BoundViolationError
from ftcblocks.performance import PerformanceFunction
from ftcblocks.plant import DEFAULT_THRUSTER_MATRIX, PlantModel, attitude_f
from ftcblocks.sources import ReferenceSignal

REF = ReferenceSignal.paper()


def trajectory(t):
    """A smooth attitude trajectory inside the paper's bound, and its rate."""
    e = np.array([-1.3 * np.exp(-0.3 * t), 0.05 * np.cos(2 * t), 0.6 * np.exp(-t) * np.cos(t)])
    e_dot = np.array(
        [0.39 * np.exp(-0.3 * t), -0.1 * np.sin(2 * t), -0.6 * np.exp(-t) * (np.cos(t) + np.sin(t))]
    )
    return REF.value(t) + e, REF.rate(t) + e_dot


@pytest.mark.parametrize("lower, upper", [(1.0, 1.0), (0.6, 0.9)])
@pytest.mark.parametrize("t", [0.1, 1.0, 4.0])
def test_ppb_alpha1_dot_matches_finite_difference(lower, upper, t):
    pf = PerformanceFunction(phi0=2.9, phi_inf=0.1, delta=0.2, lower=lower, upper=upper)
    lam1 = np.array([0.6, 0.8, 1.1])

    def alpha(tt):
        chi1, chi2 = trajectory(tt)
        return ppb_virtual_control(
            tt,
            chi1 - REF.value(tt),
            chi2 - REF.rate(tt),
            REF.rate(tt),
            REF.acceleration(tt),
            lam1,
            pf.phi0,
            pf.phi_inf,
            pf.delta,
            pf.lower,
            pf.upper,
        )

    step = 1e-5
    fd = (alpha(t + step)[2] - alpha(t - step)[2]) / (2 * step)
    # Central difference truncation O(step²·α⃛) ≈ 1e-9 here; rtol 1e-6 leaves room.
    assert_allclose(alpha(t)[3], fd, rtol=1e-6, atol=1e-8)


def test_backstepping_alpha1_dot_matches_finite_difference():
    lam1 = np.array([0.6, 0.6, 0.6])

    def alpha(tt):
        chi1, chi2 = trajectory(tt)
        return backstepping_virtual_control(
            chi1 - REF.value(tt), chi2 - REF.rate(tt), REF.rate(tt), REF.acceleration(tt), lam1
        )

    step = 1e-5
    fd = (alpha(1.2 + step)[2] - alpha(1.2 - step)[2]) / (2 * step)
    assert_allclose(alpha(1.2)[3], fd, rtol=1e-6, atol=1e-8)


def test_control_law_closes_the_z2_dynamics():
    """With d̂ = d_l, J u + f + d_l − α̇₁ = −ηz₁ − Λ₂z₂ − ν sgn z₂ (the law's design)."""
    gains = ControllerGains(lambda1=0.6, lambda2=10.0, nu=0.5)
    block = ppb_controller(PerformanceFunction(), gains, timebase="continuous")
    model = PlantModel()
    t = 0.8
    chi1, chi2 = trajectory(t)
    dhat = np.array([0.3, -1.0, 2.0])
    u_in = np.concatenate([chi1, chi2, dhat, REF.value(t), REF.rate(t), REF.acceleration(t)])
    u = block._out(t, [], u_in)
    pf = PerformanceFunction()
    z1, eta_, alpha1, alpha1_dot = ppb_virtual_control(
        t,
        chi1 - REF.value(t),
        chi2 - REF.rate(t),
        REF.rate(t),
        REF.acceleration(t),
        gains.lambda1,
        pf.phi0,
        pf.phi_inf,
        pf.delta,
        pf.lower,
        pf.upper,
    )
    z2 = chi2 - alpha1
    f = attitude_f(chi1, chi2, model.k, model.omega0, model.sigma)
    z2_dot = f + DEFAULT_THRUSTER_MATRIX @ u + dhat - alpha1_dot
    assert_allclose(z2_dot, -eta_ * z1 - 10.0 * z2 - 0.5 * np.sign(z2), rtol=1e-10, atol=1e-10)


def test_boundary_layer_tends_to_sign():
    z = np.array([-0.3, -1e-3, 2e-3, 0.5])
    assert_allclose(robust_term(z, "tanh", 1e-6), np.sign(z), atol=1e-12)
    assert_allclose(robust_term(z, "tanh", 0.05), np.tanh(z / 0.05))


def test_bound_violation_reports_time_axis_excess():
    block = ppb_controller(timebase="continuous")
    t = 2.0
    phi = 2.8 * np.exp(-0.4) + 0.1
    chi1 = REF.value(t) + np.array([0.0, phi + 0.01, 0.0])  # pitch beyond the upper edge
    u_in = np.concatenate([chi1, np.zeros(6), REF.value(t), REF.rate(t), REF.acceleration(t)])
    with pytest.raises(BoundViolationError, match="t = 2 s on axis 1") as info:
        block._out(t, [], u_in)
    assert info.value.axis == 1
    assert_allclose(info.value.excess, 0.01, rtol=1e-9)


def test_nan_mode_does_not_raise():
    block = ppb_controller(timebase="continuous", on_violation="nan")
    chi1 = REF.value(0.0) + np.array([3.0, 0, 0])
    u = block._out(
        0.0, [], np.concatenate([chi1, np.zeros(6), REF.value(0), REF.rate(0), REF.acceleration(0)])
    )
    assert np.isnan(u).any()


def test_batch_equals_single():
    block = backstepping_controller(timebase="continuous")
    rng = np.random.default_rng(3)
    U = rng.normal(size=(18, 4))
    batch = block.outfcn(0.5, np.zeros((0, 4)), U, block.params)
    for j in range(4):
        assert_allclose(batch[:, j], block._out(0.5, [], U[:, j]), rtol=1e-13)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(lambda1=np.array([[1.0, 0.1, 0], [0, 1, 0], [0, 0, 1]])), "diagonal"),
        (dict(lambda1=-0.6), "lambda1"),
        (dict(lambda2=[10, 0, 10]), "lambda2"),
        (dict(nu=0.0), "nu"),
        (dict(robust="sat"), "robust"),
        (dict(epsilon=-1), "epsilon"),
    ],
)
def test_bad_gains_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ControllerGains(**kwargs)


def test_bad_violation_mode_rejected():
    with pytest.raises(ValueError, match="on_violation"):
        ppb_controller(on_violation="ignore")
