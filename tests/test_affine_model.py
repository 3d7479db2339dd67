"""Tests of ftcblocks.blocks.affine_model: F and G against the truth plant's acceleration."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks.blocks.affine_model import affine_model
from ftcblocks.blocks.plant import DEFAULT_THRUSTER_MATRIX, attitude_f
from ftcblocks.blocks.rigid_body import rigid_body_accel

# A tensor with products of inertia (principal moments satisfy the triangle inequality).
FULL_INERTIA = np.array([[210.0, 12.0, -8.0], [12.0, 390.0, 15.0], [-8.0, 15.0, 195.0]])
STATES = [
    ([0.5, 0.15, 1.2], [0.5, 1.0, 0.7]),
    ([1.25, -0.6, -2.0], [-0.3, 0.8, -1.1]),
    ([-0.2, 1.2, 0.4], [2.0, -0.5, 0.3]),
]


def truth_accel(chi1, chi2, inertia, omega0, ua, d):
    x = np.concatenate([chi1, chi2]).astype(float)
    out = np.empty(3)
    I = np.asarray(inertia, float)
    rigid_body_accel(x, np.concatenate([ua, d]), I, np.linalg.inv(I), omega0,
                     DEFAULT_THRUSTER_MATRIX, out)  # fmt: skip
    return out


@pytest.mark.parametrize("chi1, chi2", STATES)
@pytest.mark.parametrize("inertia", [np.diag([200.0, 400.0, 200.0]), FULL_INERTIA])
@pytest.mark.parametrize("omega0", [0.0, 1.0312e-3, 1.0312e-1])
def test_F_and_G_are_the_truth_plants_acceleration(chi1, chi2, inertia, omega0):
    """G = ∂χ̈₁/∂d by central differences of the truth kernel, F = χ̈₁ at zero input, and
    χ̈₁ = F + G (J u_a + d) at a random input, all to 1e-8."""
    chi1, chi2 = np.array(chi1), np.array(chi2)
    F, G = affine_model(chi1, chi2, "rigid-body", inertia=inertia, omega0=omega0)
    zero_u = np.zeros(4)
    step = 1e-3  # χ̈₁ is affine in d: the central difference is exact up to rounding
    G_fd = np.empty((3, 3))
    for j in range(3):
        dp, dm = np.zeros(3), np.zeros(3)
        dp[j], dm[j] = step, -step
        plus = truth_accel(chi1, chi2, inertia, omega0, zero_u, dp)
        minus = truth_accel(chi1, chi2, inertia, omega0, zero_u, dm)
        G_fd[:, j] = (plus - minus) / (2 * step)
    assert_allclose(G, G_fd, atol=1e-8, rtol=0)
    assert_allclose(F, truth_accel(chi1, chi2, inertia, omega0, zero_u, np.zeros(3)),
                    atol=1e-8 * max(1.0, np.abs(F).max()), rtol=0)  # fmt: skip
    rng = np.random.default_rng(3)
    ua, d = rng.normal(size=4), rng.normal(size=3)
    assert_allclose(F + G @ (DEFAULT_THRUSTER_MATRIX @ ua + d),
                    truth_accel(chi1, chi2, inertia, omega0, ua, d), atol=1e-8, rtol=0)  # fmt: skip


def test_G_is_the_inverse_of_the_rate_map():
    """G = E⁻¹ with ω_r = E χ₂: E from its definition, independent of the kernel."""
    ph, th = 0.7, -0.4
    E = np.array([[1, 0, -np.sin(th)], [0, np.cos(ph), np.sin(ph) * np.cos(th)],
                  [0, -np.sin(ph), np.cos(ph) * np.cos(th)]])  # fmt: skip
    _, G = affine_model([ph, th, 0.3], [0.0, 0.0, 0.0], "rigid-body")
    assert_allclose(G @ E, np.eye(3), atol=1e-14)


@pytest.mark.parametrize("chi1, chi2", STATES)
def test_paper_model_is_f_with_identity_input_map(chi1, chi2):
    F, G = affine_model(chi1, chi2, "paper", k=[1.0, 0.0, -1.0], omega0=0.10312, sigma=-1.0)
    assert_allclose(F, attitude_f(chi1, chi2, [1.0, 0.0, -1.0], 0.10312, -1.0), rtol=0, atol=0)
    assert np.array_equal(G, np.eye(3))


def test_unknown_model_rejected():
    with pytest.raises(ValueError, match="model must be one of"):
        affine_model([0, 0, 0], [0, 0, 0], "quaternion")
