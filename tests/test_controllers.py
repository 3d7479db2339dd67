"""Tests of ftcblocks.blocks.controllers: the kernels against independent references, α̇₁ by
finite differences, the bound check, J⁺ per run, validation."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks.blocks.controllers import ControllerGains, backstepping_controller, ppb_controller
from ftcblocks.blocks.performance import PerformanceFunction
from ftcblocks.blocks.plant import DEFAULT_THRUSTER_MATRIX, PlantModel, attitude_f
from ftcblocks.blocks.sources import ReferenceSignal
from ftcblocks.errors import BoundViolationError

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
    from ftcblocks import simulate, simulate_batch
    from ftcblocks.paper import paper_loop

    loop = paper_loop(controller="backstepping")
    rng = np.random.default_rng(3)
    Js = np.stack([DEFAULT_THRUSTER_MATRIX + 0.05 * rng.normal(size=(3, 4)) for _ in range(3)], -1)
    res = simulate_batch(loop, 0.01, params_batch={"plant.J": Js}, signals=["u"], progress=False)
    for j in range(3):
        single = simulate(loop, 0.01, params={"plant.J": Js[..., j]}, signals=["u"])
        assert_allclose(res.outputs[:, :, j], np.asarray(single.outputs).T, rtol=1e-13, atol=0)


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


# ---- the control-affine law (exact model) and the saturation-aware compensator ----

FULL_INERTIA = np.array([[210.0, 12.0, -8.0], [12.0, 390.0, 15.0], [-8.0, 15.0, 195.0]])


def _random_inputs(rng, n=6):
    out = []
    for _ in range(n):
        t = rng.uniform(0.0, 3.0)
        chi1, chi2 = trajectory(t)
        out.append((t, controller_input(t, chi1, chi2 + 0.3 * rng.normal(size=3),
                                        rng.normal(size=3))))  # fmt: skip
    return out


@pytest.mark.parametrize("builder", [ppb_controller, backstepping_controller])
@pytest.mark.parametrize("robust", ["sgn", "tanh"])
def test_affine_law_with_the_papers_model_is_the_papers_law_bit_for_bit(builder, robust):
    """G = I, F = f: the control-affine kernel (reached with the compensator at ξ = 0 and no
    limit) gives exactly the paper's kernel's thrust."""
    gains = ControllerGains(robust=robust)
    paper = builder(gains=gains)
    affine = builder(gains=gains, model="paper", saturation="auxiliary")
    assert affine.nstates == 3 and paper.nstates == 0
    for t, inp in _random_inputs(np.random.default_rng(1)):
        assert np.array_equal(paper.output(t, [], inp), affine.output(t, np.zeros(3), inp))


@pytest.mark.parametrize("builder", [ppb_controller, backstepping_controller])
@pytest.mark.parametrize("omega0", [0.0, 0.10312])
def test_exact_law_gives_the_designed_acceleration_on_the_truth_plant(builder, omega0):
    """With d = d̂ the rigid body's χ̈₁ (truth kernel) under the exact-model thrust is the
    acceleration the paper's law designs, −ηz₁ + α̇₁ − Λ₂z₂ − νρ = J u_paper + f + d̂ (the
    paper's law cancels its own f), to rounding.  Full inertia tensor given as model.*."""
    from ftcblocks.blocks.rigid_body import rigid_body_accel

    params = {"model.inertia": FULL_INERTIA, "model.omega0": omega0}
    exact = builder(model="rigid-body")
    paper = builder()
    paper_params = {"model.omega0": omega0}
    for t, inp in _random_inputs(np.random.default_rng(2)):
        chi1, chi2, dhat = inp[0:3], inp[3:6], inp[6:9]
        u = exact.output(t, [], inp, params=params)
        u_paper = paper.output(t, [], inp, params=paper_params)
        designed = (DEFAULT_THRUSTER_MATRIX @ u_paper
                    + attitude_f(chi1, chi2, MODEL.k, omega0, MODEL.sigma) + dhat)  # fmt: skip
        acc = np.empty(3)
        inv = np.linalg.inv(FULL_INERTIA)
        rigid_body_accel(np.concatenate([chi1, chi2]), np.concatenate([u, dhat]), FULL_INERTIA,
                         inv, omega0, DEFAULT_THRUSTER_MATRIX, acc)  # fmt: skip
        assert_allclose(acc, designed, atol=1e-11 * max(1.0, np.abs(designed).max()), rtol=0)


@pytest.mark.slow
def test_compensator_stays_at_zero_without_saturation_and_follows_the_excess():
    """ξ(0) = 0: with no limit (or one never reached) ξ stays exactly 0; with a limit that
    clips, the first (semi-implicit) step is h Δτ/(1 + h K_ξ), Δτ = J (sat(u) − u) (paper
    model, G = I)."""
    block = ppb_controller(saturation="auxiliary")
    t, inp = _random_inputs(np.random.default_rng(3), 1)[0]
    assert np.array_equal(block.dynamics(t, np.zeros(3), inp), np.zeros(3))
    u = block.output(t, np.zeros(3), inp)
    big = {"fault.thrust_limit": np.full(4, 2 * np.abs(u).max())}
    assert np.array_equal(block.dynamics(t, np.zeros(3), inp, params=big), np.zeros(3))
    limit = 0.5 * np.abs(u).max()
    excess = DEFAULT_THRUSTER_MATRIX @ (np.clip(u, -limit, limit) - u)
    xn = block.dynamics(t, np.zeros(3), inp, params={"fault.thrust_limit": limit})
    assert_allclose(xn, 1e-3 * excess / (1 + 1e-3 * 6.0), rtol=1e-13, atol=0)
    # Outside the ball: ξ⁺ (1 + h(K_ξ + s/‖ξ‖²)) = ξ + h Δτ with s from the law's own z₂.
    xi = np.array([0.2, -0.1, 0.3])
    u = block.output(t, xi, inp, params={"fault.thrust_limit": limit})
    excess = DEFAULT_THRUSTER_MATRIX @ (np.clip(u, -limit, limit) - u)
    cont = ppb_controller(saturation="auxiliary", timebase="continuous")
    rate = cont.dynamics(t, xi, inp, params={"fault.thrust_limit": limit})
    s_over = -(rate - excess + 6.0 * xi) / xi  # s/‖ξ‖², the same on every axis
    assert_allclose(s_over, s_over[0], rtol=1e-10)
    xn = block.dynamics(t, xi, inp, params={"fault.thrust_limit": limit})
    assert_allclose(xn * (1 + 1e-3 * (6.0 + s_over)), xi + 1e-3 * excess, rtol=1e-12)


def test_compensator_rate_is_the_auxiliary_system():
    """Continuous block, ‖ξ‖ ≥ ξ₀: ξ̇ = −K_ξ ξ − (|z₂ᵀΔτ| + ½|Δτ|²) ξ/‖ξ‖² + Δτ, with the law's
    own z₂ = χ₂ − α₁ (no-PPB law: α₁ = −Λ₁e + ẏ_d) and Δτ = G J (sat(u) − u), G = E⁻¹."""
    from ftcblocks.blocks.affine_model import affine_model

    block = backstepping_controller(model="rigid-body", saturation="auxiliary",
                                    timebase="continuous")  # fmt: skip
    t, inp = _random_inputs(np.random.default_rng(4), 1)[0]
    xi = np.array([0.3, -0.2, 0.1])
    u = block.output(t, xi, inp)
    limit = 0.4 * np.abs(u).max()
    params = {"fault.thrust_limit": limit, "controller.k_xi": [6.0, 7.0, 8.0]}
    u = block.output(t, xi, inp, params=params)
    _, G = affine_model(inp[0:3], inp[3:6], "rigid-body")
    dtau = G @ DEFAULT_THRUSTER_MATRIX @ (np.clip(u, -limit, limit) - u)
    z2 = inp[3:6] - (-0.6 * (inp[0:3] - inp[9:12]) + inp[12:15])
    expected = (-np.array([6.0, 7.0, 8.0]) * xi
                - (abs(z2 @ dtau) + 0.5 * dtau @ dtau) / (xi @ xi) * xi + dtau)  # fmt: skip
    assert_allclose(block.dynamics(t, xi, inp, params=params), expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, params, match",
    [
        (dict(model="quaternion"), {}, "model must be one of"),
        (dict(saturation="clip"), {}, "saturation must be one of"),
        (dict(saturation="auxiliary"), {"controller.k_xi": -1.0}, "controller.k_xi"),
        (dict(saturation="auxiliary"), {"controller.xi0": 0.0}, "controller.xi0"),
        (dict(saturation="auxiliary"), {"fault.thrust_limit": [1, 1, -1, 1]}, "thrust_limit"),
        (dict(model="rigid-body"), {"model.inertia": [[1, 0, 0], [0, 1, 0], [0, 0, 5]]},
         "triangle inequality"),
    ],
)  # fmt: skip
def test_bad_exact_model_settings_rejected(kwargs, params, match):
    with pytest.raises(ValueError, match=match):
        block = ppb_controller(**kwargs)
        t, inp = _random_inputs(np.random.default_rng(5), 1)[0]
        block.output(t, np.zeros(block.nstates), inp, params=params)
