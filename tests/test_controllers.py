"""Tests of ftcblocks.controllers: the kernels against independent references, α̇₁ by
finite differences, the bound check, J⁺ per run, validation."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks.controllers import ControllerGains, backstepping_controller, ppb_controller
from ftcblocks.errors import BoundViolationError
from ftcblocks.performance import PerformanceFunction
from ftcblocks.plant import DEFAULT_THRUSTER_MATRIX, PlantModel, attitude_f
from ftcblocks.sources import ReferenceSignal

REF = ReferenceSignal.paper()
MODEL = PlantModel()


def trajectory(t):
    """A smooth attitude trajectory inside the paper's bound, and its rate."""
    e = np.array([-1.3 * np.exp(-0.3 * t), 0.05 * np.cos(2 * t), 0.6 * np.exp(-t) * np.cos(t)])
    e_dot = np.array(
        [0.39 * np.exp(-0.3 * t), -0.1 * np.sin(2 * t), -0.6 * np.exp(-t) * (np.cos(t) + np.sin(t))]
    )
    return REF.value(t) + e, REF.rate(t) + e_dot


def ppb_reference(t, chi1, chi2, pf, lam1):
    """z₁, η, α₁ of the docs' *The model* in closed form (numpy, independent of the kernels)."""
    e, e_dot = chi1 - REF.value(t), chi2 - REF.rate(t)
    phi = (pf.phi0 - pf.phi_inf) * np.exp(-pf.delta * t) + pf.phi_inf
    phi_dot = -pf.delta * (pf.phi0 - pf.phi_inf) * np.exp(-pf.delta * t)
    lo, up = pf.lower, pf.upper
    beta = e / phi
    z1 = 0.5 * np.log(up * beta + up * lo) - 0.5 * np.log(up * lo - lo * beta)
    eta = (lo + up) / (2 * phi * (beta + lo) * (up - beta))
    alpha1 = -lam1 / eta * z1 + REF.rate(t) + phi_dot / phi * e
    return z1, eta, alpha1, e_dot


def implied_alpha1_dot(u, t, chi1, chi2, dhat, z1, eta, alpha1, gains):
    """α̇₁ the law used, recovered from its thrust: J u = −ηz₁ − f − d̂ + α̇₁ − Λ₂z₂ − ν sgn z₂."""
    z2 = chi2 - alpha1
    f = attitude_f(chi1, chi2, MODEL.k, MODEL.omega0, MODEL.sigma)
    return (
        DEFAULT_THRUSTER_MATRIX @ u + eta * z1 + f + dhat + gains.lambda2 * z2
        + gains.nu * np.sign(z2)
    )  # fmt: skip


def controller_input(t, chi1, chi2, dhat):
    return np.concatenate([chi1, chi2, dhat, REF.value(t), REF.rate(t), REF.acceleration(t)])


@pytest.mark.parametrize("lower, upper", [(1.0, 1.0), (0.6, 0.9)])
@pytest.mark.parametrize("t", [0.1, 1.0, 4.0])
def test_ppb_alpha1_dot_matches_finite_difference(lower, upper, t):
    """The kernel's analytic α̇₁ equals the time derivative of α₁ along a trajectory."""
    pf = PerformanceFunction(phi0=2.9, phi_inf=0.1, delta=0.2, lower=lower, upper=upper)
    gains = ControllerGains(lambda1=[0.6, 0.8, 1.1])
    block = ppb_controller(pf, gains)
    dhat = np.array([0.3, -1.0, 2.0])
    chi1, chi2 = trajectory(t)
    u = block.output(t, [], controller_input(t, chi1, chi2, dhat))
    z1, eta, alpha1, _ = ppb_reference(t, chi1, chi2, pf, gains.lambda1)

    def alpha(tt):
        return ppb_reference(tt, *trajectory(tt), pf, gains.lambda1)[2]

    step = 1e-5
    fd = (alpha(t + step) - alpha(t - step)) / (2 * step)
    # Central difference truncation O(step²·α⃛) ≈ 1e-9 here; rtol 1e-6 leaves room.
    assert_allclose(
        implied_alpha1_dot(u, t, chi1, chi2, dhat, z1, eta, alpha1, gains), fd, rtol=1e-6, atol=1e-8
    )


def test_backstepping_law_against_closed_form():
    """No PPB: z₁ = e, η = 1, α₁ = −Λ₁e + ẏ_d, α̇₁ = −Λ₁ė + ÿ_d."""
    gains = ControllerGains(lambda1=0.6, lambda2=10.0, nu=0.5)
    block = backstepping_controller(gains)
    t = 1.2
    chi1, chi2 = trajectory(t)
    dhat = np.array([0.1, 0.2, -0.3])
    u = block.output(t, [], controller_input(t, chi1, chi2, dhat))
    e, e_dot = chi1 - REF.value(t), chi2 - REF.rate(t)
    alpha1 = -0.6 * e + REF.rate(t)
    alpha1_dot = -0.6 * e_dot + REF.acceleration(t)
    assert_allclose(
        implied_alpha1_dot(u, t, chi1, chi2, dhat, e, np.ones(3), alpha1, gains),
        alpha1_dot,
        rtol=1e-10,
        atol=1e-10,
    )


def test_ppb_thrust_is_minimum_norm():
    """u = J⁺ a lies in the row space of J (the pseudo-inverse's minimum-norm solution)."""
    block = ppb_controller()
    t = 0.8
    chi1, chi2 = trajectory(t)
    u = block.output(t, [], controller_input(t, chi1, chi2, np.zeros(3)))
    J = DEFAULT_THRUSTER_MATRIX
    coeff, *_ = np.linalg.lstsq(J.T, u, rcond=None)
    assert_allclose(J.T @ coeff, u, atol=1e-12)


@pytest.mark.parametrize("eps", [1e-9, 0.05])
def test_boundary_layer(eps):
    """robust='tanh': the law's robust term is ν tanh(z₂/ε) (→ sgn as ε → 0)."""
    gains = ControllerGains(robust="tanh", epsilon=eps)
    sgn = backstepping_controller(ControllerGains())
    tanh = backstepping_controller(gains)
    t = 0.5
    chi1, chi2 = trajectory(t)
    inp = controller_input(t, chi1, chi2, np.zeros(3))
    z2 = chi2 - (-0.6 * (chi1 - REF.value(t)) + REF.rate(t))
    J = DEFAULT_THRUSTER_MATRIX
    diff = J @ (tanh.output(t, [], inp) - sgn.output(t, [], inp))
    assert_allclose(diff, -0.5 * (np.tanh(z2 / eps) - np.sign(z2)), atol=1e-12)


def test_bound_violation_reports_time_axis_excess():
    block = ppb_controller()
    t = 2.0
    phi = 2.8 * np.exp(-0.4) + 0.1
    chi1 = REF.value(t) + np.array([0.0, phi + 0.01, 0.0])  # pitch beyond the upper edge
    u_in = np.concatenate([chi1, np.zeros(6), REF.value(t), REF.rate(t), REF.acceleration(t)])
    with pytest.raises(BoundViolationError, match="t = 2 s on axis 1") as info:
        block.output(t, [], u_in)
    assert info.value.axis == 1
    assert_allclose(info.value.bound, phi, rtol=1e-12)
    assert_allclose(info.value.excess, 0.01, rtol=1e-9)


def test_on_violation_option_is_gone():
    """The bound loss is a status the engines record; the controller has no mode for it."""
    with pytest.raises(TypeError):
        ppb_controller(on_violation="nan")


def test_model_keys_fall_back_to_the_plant():
    """model.J reads plant.J unless given: a deliberate mismatch is one key."""
    block = ppb_controller()
    t = 0.8
    chi1, chi2 = trajectory(t)
    inp = controller_input(t, chi1, chi2, np.zeros(3))
    J2 = DEFAULT_THRUSTER_MATRIX * np.array([[1.0], [1.1], [0.9]])
    via_plant = block.output(t, [], inp, params={"plant.J": J2})
    via_model = block.output(t, [], inp, params={"plant.J": DEFAULT_THRUSTER_MATRIX, "model.J": J2})
    assert_allclose(via_plant, via_model, rtol=1e-14)
    # J⁺ is derived per packing: the thrust maps back through the J it was made for.
    default = block.output(t, [], inp)
    assert_allclose(J2 @ via_plant, DEFAULT_THRUSTER_MATRIX @ default, rtol=1e-12)


def test_batch_of_J_gives_each_run_its_own_pseudo_inverse():
    from ftcblocks.flatten import BatchedParams

    block = backstepping_controller()
    rng = np.random.default_rng(3)
    Js = [DEFAULT_THRUSTER_MATRIX + 0.05 * rng.normal(size=(3, 4)) for _ in range(4)]
    params = BatchedParams(dict(block.params), [{**block.params, "plant.J": J} for J in Js])
    U = np.stack([controller_input(0.5, *trajectory(0.5), rng.normal(size=3)) for _ in range(4)], 1)
    batch = block.outfcn(0.5, np.zeros((0, 4)), U, params)
    for j in range(4):
        single = block.output(0.5, [], U[:, j], params={"plant.J": Js[j]})
        assert_allclose(batch[:, j], single, rtol=1e-14)


@pytest.mark.parametrize(
    "key, value, match",
    [
        ("plant.J", np.ones((3, 4)), "plant.J has rank 1"),
        ("model.J", np.zeros((3, 4)), "model.J has rank 0"),
        ("controller.nu", -1.0, "controller.nu must be"),
        ("controller.lambda1", [[1, 0.1, 0], [0, 1, 0], [0, 0, 1]], "diagonal"),
        ("performance.phi0", [0.05, 3, 3], "performance.phi0 must be >= performance.phi_inf"),
        ("performance.lower", 1.5, r"scale factors must lie in \(0, 1\]"),
    ],
)
def test_bad_parameters_rejected_at_packing(key, value, match):
    block = ppb_controller()
    with pytest.raises(ValueError, match=match):
        block.output(0.0, [], controller_input(0.0, *trajectory(0.0), np.zeros(3)),
                     params={key: value})  # fmt: skip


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
