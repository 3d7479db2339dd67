"""Tests of ftcblocks.blocks.plant against independent truths (the model page, scipy, algebra)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

from ftcblocks.blocks.plant import (
    DEFAULT_THRUSTER_MATRIX,
    LEO_OMEGA0,
    PAPER_OMEGA0,
    PlantModel,
    attitude_f,
    attitude_plant,
    thruster_pseudo_inverse,
    validate_thruster_matrix,
)
from ftcblocks.errors import SimulationDivergedError

X_REF = np.array([0.5, 0.15, 1.2, 0.5, 1.0, 0.7])


@pytest.mark.parametrize(
    "omega0, expected, atol",
    [
        # docs/model.rst gives three decimals, hence atol 5e-4; ω₀ = 0 is exact.
        (PAPER_OMEGA0, [0.748, 0.122, -0.481], 5e-4),
        (LEO_OMEGA0, [0.701, 0.001, -0.500], 5e-4),
        (0.0, [0.7, 0.0, -0.5], 1e-14),
    ],
)
def test_f_reference_values(omega0, expected, atol):
    model = PlantModel(omega0=omega0)
    f = attitude_f(X_REF[:3], X_REF[3:], model.k, model.omega0, model.sigma)
    assert_allclose(f, expected, atol=atol)


def test_f_vanishes_at_rest():
    model = PlantModel()
    assert_allclose(attitude_f(np.zeros(3), np.zeros(3), model.k, model.omega0, -1), 0, atol=1e-15)


def test_sigma_changes_only_last_term_of_f3():
    m_neg, m_pos = PlantModel(sigma=-1), PlantModel(sigma=1)
    f_neg = attitude_f(X_REF[:3], X_REF[3:], m_neg.k, m_neg.omega0, -1)
    f_pos = attitude_f(X_REF[:3], X_REF[3:], m_pos.k, m_pos.omega0, 1)
    ph, th = X_REF[0], X_REF[1]
    term = m_neg.k[2] * 1.5 * PAPER_OMEGA0**2 * np.sin(2 * th) * np.sin(ph)
    assert_allclose(f_pos - f_neg, [0, 0, 2 * term], atol=1e-15)


def test_f_batch_equals_columns():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(6, 7))
    model = PlantModel()
    batch = attitude_f(X[:3], X[3:], model.k, model.omega0, model.sigma)
    for j in range(7):
        assert_allclose(
            batch[:, j],
            attitude_f(X[:3, j], X[3:, j], model.k, model.omega0, model.sigma),
            rtol=1e-14,
        )


def test_pseudo_inverse_is_right_inverse():
    J = DEFAULT_THRUSTER_MATRIX
    Jp = thruster_pseudo_inverse(J)
    assert_allclose(J @ Jp, np.eye(3), atol=1e-12)
    assert_allclose(Jp, np.linalg.pinv(J), atol=1e-12)
    assert_allclose(J @ J.T, np.diag([1.7956, 1.9044, 0.3136]), atol=1e-12)
    assert_allclose(J @ np.ones(4), 0, atol=1e-12)  # null space [1, 1, 1, 1]


def test_six_thrusters_accepted():
    J6 = np.hstack([DEFAULT_THRUSTER_MATRIX, np.eye(3)[:, :2]])
    plant = attitude_plant(PlantModel(J=J6))
    assert plant.ninputs == 6 + 3
    assert_allclose(J6 @ thruster_pseudo_inverse(J6), np.eye(3), atol=1e-12)


@pytest.mark.parametrize(
    "J, match",
    [
        (np.abs(DEFAULT_THRUSTER_MATRIX), "rank 1"),  # the copy's magnitudes taken literally
        (DEFAULT_THRUSTER_MATRIX[:, :2], "3 x m"),
        (DEFAULT_THRUSTER_MATRIX.T, "3 x m"),
        (np.vstack([DEFAULT_THRUSTER_MATRIX[:2], DEFAULT_THRUSTER_MATRIX[0]]), "rank 2"),
    ],
)
def test_bad_thruster_matrix_rejected(J, match):
    with pytest.raises(ValueError, match=match):
        validate_thruster_matrix(J)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(sigma=0.5), "sigma"),
        (dict(omega0=-1e-3), "omega0"),
        (dict(inertia=(200, 0, 200)), "inertia"),
        (dict(inertia=(200, 400)), "shape"),
    ],
)
def test_bad_plant_model_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PlantModel(**kwargs)


@pytest.mark.parametrize("substeps", [1, 4])
def test_sampled_step_matches_scipy(substeps):
    """One sampled update equals the continuous plant integrated with held inputs."""
    model = PlantModel()
    h = 1e-2
    plant = attitude_plant(model, timebase="sampled", h=h, substeps=substeps)
    ua, d = np.array([1.0, -2.0, 0.5, 0.3]), np.array([0.1, 0.2, -0.3])
    x1 = plant._rhs(0.0, X_REF, np.concatenate([ua, d]))
    cont = attitude_plant(model, timebase="continuous")
    sol = solve_ivp(
        lambda t, x: cont._rhs(t, x, np.concatenate([ua, d])), (0, h), X_REF, rtol=1e-12, atol=1e-14
    )
    # RK4 local error is O(h^5): ~1e-10 per step here at h = 1e-2.
    assert_allclose(x1, sol.y[:, -1], atol=1e-9 / substeps**4 + 1e-13)


def test_plant_outputs_are_states():
    plant = attitude_plant()
    assert plant.output_labels == [f"chi1[{i}]" for i in range(3)] + [
        f"chi2[{i}]" for i in range(3)
    ]
    assert_allclose(plant._out(0.0, X_REF, np.zeros(7)), X_REF)


def test_divergence_stops_with_time_and_state():
    plant = attitude_plant(divergence_limit=10.0)
    x = X_REF.copy()
    x[4] = 11.0
    with pytest.raises(SimulationDivergedError, match="state 4 diverged at t = 1.5") as info:
        plant._rhs(1.5, x, np.zeros(7))
    assert info.value.time == 1.5 and info.value.axis == 4


def test_sampled_plant_needs_step():
    with pytest.raises(ValueError, match="sample time"):
        attitude_plant(timebase="sampled", h=None)
    with pytest.raises(ValueError, match="timebase"):
        attitude_plant(timebase="discrete")


def test_f_batch_of_parameters_equals_columns():
    """ω₀, σ and the inertia ratios may differ per run of a batch (the study's variants)."""
    rng = np.random.default_rng(4)
    X = rng.normal(size=(6, 3))
    omega0 = np.array([PAPER_OMEGA0, LEO_OMEGA0, 0.05])
    sigma = np.array([-1.0, 1.0, -1.0])
    k = np.stack([PlantModel().k, PlantModel(inertia=(300, 200, 100)).k, PlantModel().k], 1)
    batch = attitude_f(X[:3], X[3:], k, omega0, sigma)
    for j in range(3):
        single = attitude_f(X[:3, j], X[3:, j], k[:, j], omega0[j], sigma[j])
        assert_allclose(batch[:, j], single, rtol=1e-13, atol=1e-15)


def test_default_timebase_is_sampled():
    plant = attitude_plant()
    assert plant.dt == 1e-3


@pytest.mark.parametrize(
    "key, value, match",
    [
        ("plant.J", np.ones((3, 4)), "plant.J has rank 1"),
        ("plant.omega0", -1.0, "plant.omega0 must be a finite orbit rate"),
        ("plant.sigma", 0.5, "plant.sigma must be -1"),
        ("plant.J", np.eye(3, 5), r"plant.J must have shape \(3, 4\)"),
    ],
)
def test_bad_plant_parameters_rejected_before_any_step(key, value, match):
    """A bad value given at run time raises a ValueError naming its key, at packing time."""
    plant = attitude_plant()
    with pytest.raises(ValueError, match=match):
        plant.dynamics(0.0, X_REF, np.zeros(7), params={key: value})
