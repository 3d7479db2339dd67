"""Tests of the exact rigid-body plant against independent formulations."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from ftcblocks.blocks.plant import DEFAULT_THRUSTER_MATRIX, PlantModel, attitude_f
from ftcblocks.blocks.rigid_body import (
    RigidBodyModel,
    body_rate,
    dcm_321,
    rigid_body_plant,
    validate_inertia,
)
from ftcblocks.errors import SimulationDivergedError

# A tensor with products of inertia (positive definite, triangle inequalities hold).
FULL_INERTIA = np.array([[210.0, 12.0, -8.0], [12.0, 390.0, 15.0], [-8.0, 15.0, 205.0]])


def _dcm(chi1):
    C = np.empty((3, 3))
    dcm_321(*chi1, C)
    return C


def _euler_from_dcm(C):
    return np.array(
        [np.arctan2(C[1, 2], C[2, 2]), -np.arcsin(C[0, 2]), np.arctan2(C[0, 1], C[0, 0])]
    )


def _quat_mul(a, b):
    """Hamilton product, scalar first."""
    a0, av, b0, bv = a[0], a[1:], b[0], b[1:]
    return np.concatenate([[a0 * b0 - av @ bv], a0 * bv + b0 * av + np.cross(av, bv)])


def _quat_matrix(q):
    """Active rotation matrix of a unit quaternion (scalar first)."""
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _orbit_dcm(t, w0):
    """C_OI: the LVLH frame turns at -w0 about its y axis (O = I at t = 0)."""
    a = -w0 * t
    return np.array([[np.cos(a), 0, -np.sin(a)], [0, 1, 0], [np.sin(a), 0, np.cos(a)]])


def _quaternion_truth(model, chi1_0, chi2_0, ua, d, times):
    """Inertial quaternion + body rate, Euler's equations; Euler angles read off at the end."""
    I, Iinv, w0 = model.inertia, np.linalg.inv(model.inertia), model.omega0
    accel = model.J @ ua + d

    def rhs(t, s):
        q, w = s[:4], s[4:]
        C_BI = _quat_matrix(q).T
        n = (C_BI @ _orbit_dcm(t, w0).T)[:, 2]
        wdot = Iinv @ (-np.cross(w, I @ w) + 3 * w0**2 * np.cross(n, I @ n)) + accel
        return np.concatenate([0.5 * _quat_mul(q, np.concatenate([[0.0], w])), wdot])

    R0 = Rotation.from_matrix(_dcm(chi1_0).T)  # active = C_BI(0)^T with O = I at t = 0
    x, y, z, w = R0.as_quat()
    s0 = np.concatenate([[w, x, y, z], body_rate(chi1_0, chi2_0, w0)])
    sol = solve_ivp(rhs, (0, times[-1]), s0, t_eval=times, rtol=1e-12, atol=1e-12,
                    method="DOP853")  # fmt: skip
    out = []
    for t, s in zip(sol.t, sol.y.T, strict=True):
        C_BO = _quat_matrix(s[:4]).T @ _orbit_dcm(t, w0).T
        out.append(_euler_from_dcm(C_BO))
    return np.array(out)


def _plant_truth(model, chi1_0, chi2_0, ua, d, times):
    plant = rigid_body_plant(model)
    u = np.concatenate([ua, d])
    sol = solve_ivp(lambda t, x: plant._rhs(t, x, u), (0, times[-1]),
                    np.concatenate([chi1_0, chi2_0]), t_eval=times, rtol=1e-12, atol=1e-12,
                    method="DOP853")  # fmt: skip
    return sol.y.T


@pytest.mark.parametrize("inertia", [np.array([200.0, 400.0, 200.0]), FULL_INERTIA])
@pytest.mark.parametrize("omega0", [0.0, 0.10312])
def test_matches_quaternion_formulation(inertia, omega0):
    model = RigidBodyModel(inertia=inertia, omega0=omega0)
    chi1_0, chi2_0 = np.array([0.5, 0.15, 1.2]), np.array([0.5, 1.0, 0.7])
    ua, d = np.array([0.3, -0.2, 0.1, 0.4]), np.array([0.05, -0.1, 0.02])
    times = np.linspace(0, 1.0, 11)
    euler = _quaternion_truth(model, chi1_0, chi2_0, ua, d, times)
    states = _plant_truth(model, chi1_0, chi2_0, ua, d, times)
    # Both integrated at rtol 1e-12 over 1 s: agreement to 1e-7 rad (ψ wrapped by atan2).
    diff = np.angle(np.exp(1j * (states[:, :3] - euler)))
    assert_allclose(diff, 0.0, atol=1e-7)
    assert np.ptp(states[:, 0]) > 0.3  # a real motion, not a near-rest check


def test_torque_free_conserves_energy_and_momentum():
    model = RigidBodyModel(inertia=FULL_INERTIA, omega0=0.0)
    plant = rigid_body_plant(model, timebase="sampled", h=1e-3, substeps=4)
    x = np.array([0.3, -0.2, 0.4, 0.6, -0.4, 0.8])
    u = np.zeros(7)

    def invariants(x):
        w = body_rate(x[:3], x[3:], 0.0)
        Iw = FULL_INERTIA @ w
        return 0.5 * w @ Iw, _dcm(x[:3]).T @ Iw  # energy, momentum in the (inertial) O frame

    E0, H0 = invariants(x)
    for _ in range(2000):  # 2 s, the body tumbles
        x = plant._rhs(0.0, x, u)
    E1, H1 = invariants(x)
    assert abs(E1 - E0) <= 1e-9 * E0
    assert_allclose(H1, H0, rtol=0, atol=1e-9 * np.linalg.norm(H0))
    assert abs(x[0] - 0.3) > 0.1  # it moved


def _accel(model, x):
    plant = rigid_body_plant(model)
    return plant._rhs(0.0, x, np.zeros(7))[3:]


@pytest.mark.parametrize("omega0", [0.0])
@pytest.mark.parametrize("chi", [[0.5, 0.15, 1.2, 0.5, 1.0, 0.7], [-0.3, 0.4, 2.0, -1.0, 0.2, 0.9]])
def test_paper_f_is_eulers_equations_in_body_rates(chi, omega0):
    """ω₀ = 0: the paper's f(χ₁, ω) is exactly the body angular acceleration, any attitude.

    The printed model takes the Euler rates for body rates (small-angle kinematics); the
    exact plant's body acceleration ω̇ = Ė χ₂ + E χ̈₁ must equal f evaluated at the body rate.
    """
    pm = PlantModel(inertia=(200.0, 400.0, 250.0), omega0=omega0, sigma=1.0)
    model = RigidBodyModel.from_plant_model(pm)
    x = np.asarray(chi, float)
    chi_ddot = _accel(model, x)
    step = 1e-6
    # ω̇ along the motion, by central differences of ω(χ₁(t), χ₂(t)).
    ahead = body_rate(x[:3] + step * x[3:], x[3:] + step * chi_ddot, omega0)
    behind = body_rate(x[:3] - step * x[3:], x[3:] - step * chi_ddot, omega0)
    w_dot = (ahead - behind) / (2 * step)
    w = body_rate(x[:3], x[3:], omega0)
    assert_allclose(w_dot, attitude_f(x[:3], w, pm.k, omega0, 1.0), atol=1e-8)
    # ... while f at the Euler rates misses the kinematic coupling (E ≠ I, Ė χ₂ ≠ 0).
    assert np.linalg.norm(chi_ddot - attitude_f(x[:3], x[3:], pm.k, omega0, 1.0)) > 0.1


def test_linear_orbit_terms_are_the_textbook_lvlh_equations():
    """With ω₀ > 0 the Jacobian at rest is the standard linearized LVLH attitude model."""
    inertia = np.array([300.0, 400.0, 200.0])
    Ix, Iy, Iz = inertia
    k1, k2, k3 = (Iy - Iz) / Ix, (Iz - Ix) / Iy, (Ix - Iy) / Iz
    w = 0.10312
    model = RigidBodyModel(inertia=inertia, omega0=w)
    step = 1e-6
    jac = np.array([(_accel(model, step * e) - _accel(model, -step * e)) / (2 * step)
                    for e in np.eye(6)]).T  # fmt: skip
    expected = np.zeros((3, 6))
    expected[0, 0], expected[0, 5] = -4 * k1 * w**2, (1 - k1) * w
    expected[1, 1] = 3 * k2 * w**2
    expected[2, 2], expected[2, 3] = k3 * w**2, -(1 + k3) * w
    assert_allclose(jac, expected, atol=1e-8)
    # The paper's printed f has (1 + k1) w on ψ̇ in f1 (and -2 k1 w² on φ): the model error.
    pm = PlantModel(inertia=inertia, omega0=w, sigma=1.0)
    fjac = np.array([(attitude_f(step * e[:3], step * e[3:], pm.k, w, 1.0)
                      - attitude_f(-step * e[:3], -step * e[3:], pm.k, w, 1.0)) / (2 * step)
                     for e in np.eye(6)]).T  # fmt: skip
    assert_allclose(fjac[0, [0, 5]], [-2 * k1 * w**2, (1 + k1) * w], atol=1e-8)


def test_thrust_enters_as_angular_acceleration_at_rest():
    model = RigidBodyModel(inertia=FULL_INERTIA, omega0=0.0)
    plant = rigid_body_plant(model)
    ua, d = np.array([1.0, 0.5, -0.2, 0.3]), np.array([0.1, 0.0, -0.1])
    dx = plant._rhs(0.0, np.zeros(6), np.concatenate([ua, d]))
    assert_allclose(dx[3:], DEFAULT_THRUSTER_MATRIX @ ua + d, atol=1e-14)


@pytest.mark.parametrize(
    "inertia, match",
    [
        ([[200, 10, 0], [0, 400, 0], [0, 0, 200]], "symmetric"),
        ([[200, 0, 0], [0, -1, 0], [0, 0, 200]], "positive definite"),
        ([100, 100, 300], "triangle inequality"),
        (np.ones((2, 2)), "3 x 3"),
        ([200, np.nan, 200], "finite"),
    ],
)
def test_bad_inertia_rejected(inertia, match):
    with pytest.raises(ValueError, match=match):
        validate_inertia(inertia)
    with pytest.raises(ValueError, match=match):
        RigidBodyModel(inertia=inertia)


def test_bad_inertia_parameter_rejected_at_run_time():
    plant = rigid_body_plant()
    with pytest.raises(ValueError, match="triangle"):
        plant.dynamics(0.0, np.zeros(6), np.zeros(7), params={"plant.inertia": [100, 100, 300]})


def test_gimbal_lock_is_reported_not_nan():
    plant = rigid_body_plant(timebase="sampled", h=1e-3)
    x = np.array([0.0, np.pi / 2, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(SimulationDivergedError, match="state 1"):
        plant._rhs(0.0, x, np.zeros(7))


def test_paper_loop_accepts_the_rigid_body():
    from ftcblocks.engines.api import simulate
    from ftcblocks.paper import paper_loop

    loop = paper_loop(plant="rigid-body")
    assert loop.info.labels["plant"] == "rigid-body"
    assert loop.info.blocks["plant"].kernel.derivative is None  # sampled by default
    resp = simulate(loop, 0.2)
    assert np.all(np.isfinite(resp.outputs))


def test_sampled_plant_is_rk4_of_the_continuous_one():
    """Sampled = RK4 over each step with inputs held: matches solve_ivp of the continuous."""
    model = RigidBodyModel(inertia=FULL_INERTIA, omega0=0.10312)
    chi1_0, chi2_0 = np.array([0.5, 0.15, 1.2]), np.array([0.5, 1.0, 0.7])
    ua, d = np.array([0.3, -0.2, 0.1, 0.4]), np.array([0.05, -0.1, 0.02])
    exact = _plant_truth(model, chi1_0, chi2_0, ua, d, np.array([0.0, 0.5]))[-1]
    errors = []
    for substeps in (1, 2):
        sampled = rigid_body_plant(model, timebase="sampled", h=1e-3, substeps=substeps)
        x = np.concatenate([chi1_0, chi2_0])
        for _ in range(500):
            x = sampled.dynamics(0.0, x, np.concatenate([ua, d]))
        errors.append(np.abs(x - exact).max())
    # RK4 at h = 1 ms over 0.5 s is accurate to ~1e-13 here (the reference's own level);
    # a wrong stage or a stale temporary shows as an error orders of magnitude larger.
    assert max(errors) < 1e-10


@pytest.mark.parametrize("attitude, stable", [([0.1, 0.05, 0.06], True), (None, False)])
def test_rigid_body_loop_trims_and_linearizes(attitude, stable):
    """The linear tools take the rigid-body loop.  At a small-angle reference it is stable;
    at the paper's reference (φ_d = 1.8 rad, where E(χ₁) turns the pitch and yaw commands by
    ~100° from what the paper's model assumes) the linearized loop is unstable."""
    from ftcblocks.linear import loop_transfers, trim_loop
    from ftcblocks.paper import paper_loop
    from ftcblocks.studies.paper_linear import steady_scenario

    sc = steady_scenario("paper", attitude=attitude)
    loop = paper_loop(sc, plant="rigid-body", timebase="continuous", robust="tanh")
    op = trim_loop(loop)
    # At rest at the reference: the thrusters hold gravity gradient and d.
    plant_state = op.x[loop.state_slices()["plant"]]
    assert_allclose(plant_state[3:], 0.0, atol=1e-8)
    lt = loop_transfers(loop, "u", op, to="fault")
    assert (np.max(np.real(lt.closed_loop_poles())) < 0) == stable


def test_simulate_command_selects_the_rigid_body(tmp_path):
    from ftcblocks.cli import main

    assert main(["simulate", "--plant", "rigid-body", "--t-final", "0.05", "--out",
                 str(tmp_path)]) == 0  # fmt: skip
    import json

    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["run"]["plant"] == "rigid-body"
