"""Tests of ftcblocks.blocks.performance: the transformation and its derivatives."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from ftcblocks.blocks.performance import (
    PerformanceFunction,
    decay_factors,
    eta,
    eta_inverse,
    eta_inverse_rate,
    inverse_transform,
    performance_function,
    phi_terms,
    phi_terms_of,
    transform,
)

scale = st.floats(min_value=0.05, max_value=1.0)
unit = st.floats(min_value=0.001, max_value=0.999)


@settings(max_examples=200, deadline=None)
@given(lower=scale, upper=scale, frac=unit)
def test_transform_inverts(lower, upper, frac):
    beta = -lower + frac * (lower + upper)  # strictly inside (−ϕ̲, ϕ̄)
    lo, up = np.array([lower]), np.array([upper])
    gamma = inverse_transform(np.array([beta]), lo, up)
    assert_allclose(transform(gamma, lo, up), [beta], rtol=1e-9, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(lower=scale, upper=scale, gamma=st.floats(min_value=-300, max_value=300))
def test_transform_bounded(lower, upper, gamma):
    value = transform(np.array([gamma]), np.array([lower]), np.array([upper]))[0]
    assert -lower <= value <= upper
    if abs(gamma) < 15:  # away from saturation in double precision the bound is strict
        assert -lower < value < upper


@pytest.mark.parametrize("lower, upper", [(1.0, 1.0), (0.3, 0.8), (1.0, 0.4)])
def test_transform_zero_and_symmetric_case(lower, upper):
    lo, up = np.full(3, lower), np.full(3, upper)
    assert_allclose(transform(np.zeros(3), lo, up), 0, atol=1e-15)
    if lower == upper == 1.0:
        g = np.array([-2.0, 0.3, 1.7])
        assert_allclose(transform(g, lo, up), np.tanh(g), rtol=1e-14)


@pytest.mark.parametrize("lower, upper", [(1.0, 1.0), (0.3, 0.8)])
def test_eta_is_derivative_of_gamma(lower, upper):
    """γ̇ = η(ė − eφ̇/φ): check η against a finite difference of M⁻¹(e/φ) in e."""
    lo, up = np.full(3, lower), np.full(3, upper)
    phi = np.array([2.0, 1.1, 0.5])
    e = np.array([0.3, -0.2, 0.1])
    step = 1e-6
    fd = (
        inverse_transform((e + step) / phi, lo, up) - inverse_transform((e - step) / phi, lo, up)
    ) / (2 * step)
    assert_allclose(eta(e / phi, phi, lo, up), fd, rtol=1e-7)
    assert_allclose(eta_inverse(e, phi, lo, up), 1 / eta(e / phi, phi, lo, up), rtol=1e-12)


def test_eta_inverse_rate_by_finite_difference():
    lo, up = np.array([0.3, 1.0, 0.7]), np.array([0.8, 1.0, 1.0])
    pf = PerformanceFunction(
        phi0=[2.9, 2.0, 1.5], phi_inf=0.1, delta=[0.2, 0.5, 1.0], lower=lo, upper=up
    )

    def e_of(t):
        return np.array([0.2 * np.cos(t), 0.1 * np.sin(2 * t), -0.05 * t])

    def edot_of(t):
        return np.array([-0.2 * np.sin(t), 0.2 * np.cos(2 * t), -0.05])

    t, step = 1.3, 1e-6
    h_of = lambda tt: eta_inverse(e_of(tt), pf(tt)[0], lo, up)  # noqa: E731
    fd = (h_of(t + step) - h_of(t - step)) / (2 * step)
    phi, phi_dot, _ = pf(t)
    assert_allclose(
        eta_inverse_rate(e_of(t), edot_of(t), phi, phi_dot, lo, up), fd, rtol=1e-7, atol=1e-10
    )


def test_performance_function_derivatives():
    pf = PerformanceFunction()
    phi, phi_dot, phi_ddot = pf(1.0)
    assert_allclose(phi, 2.8 * np.exp(-0.2) + 0.1)
    step = 1e-5
    assert_allclose((pf(1 + step)[0] - pf(1 - step)[0]) / (2 * step), phi_dot, rtol=1e-8)
    assert_allclose((pf(1 + step)[1] - pf(1 - step)[1]) / (2 * step), phi_ddot, rtol=1e-8)
    assert_allclose(performance_function(1e4, 2.9, 0.1, 0.2)[0], 0.1)


def test_band():
    pf = PerformanceFunction(lower=0.5, upper=1.0)
    lo, hi = pf.band([0.0, 100.0])
    assert_allclose(lo[:, 0], -1.45)
    assert_allclose(hi[:, 1], 0.1, rtol=1e-6)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(lower=1.5), r"\(0, 1\]"),
        (dict(upper=0.0), "upper"),
        (dict(phi0=0.05, phi_inf=0.1), "phi0 must be >= phi_inf"),
        (dict(delta=-0.1), "delta"),
        (dict(phi0=[1, 2]), "shape"),
    ],
)
def test_bad_performance_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PerformanceFunction(**kwargs)


def test_initial_error_outside_bound_rejected():
    pf = PerformanceFunction(phi0=1.0)
    pf.check_initial_error([0.5, -0.9, 0.0])
    with pytest.raises(ValueError, match="axis 0 is -1.3 rad, outside"):
        pf.check_initial_error([-1.3, 0.05, 0.6])


@pytest.mark.parametrize("t", [0.0, 0.4, 10.0])
def test_performance_function_closed_form(t):
    phi0, phi_inf, delta = (
        np.array([2.9, 2.0, 1.5]),
        np.array([0.1, 0.2, 0.3]),
        np.array([0.2, 0.5, 1.0]),
    )
    phi, phi_dot, phi_ddot = performance_function(t, phi0, phi_inf, delta)
    decay = (phi0 - phi_inf) * np.exp(-delta * t)
    assert_allclose(phi, decay + phi_inf, rtol=1e-15)
    assert_allclose(phi_dot, -delta * decay, rtol=1e-15)
    assert_allclose(phi_ddot, delta**2 * decay, rtol=1e-15)


def test_band_edges_are_the_scaled_bound():
    pf = PerformanceFunction(lower=[1.0, 0.5, 0.2], upper=[0.3, 1.0, 0.9])
    t = np.array([0.0, 1.0, 5.0])
    lo, hi = pf.band(t)
    phi = (pf.phi0[:, None] - pf.phi_inf[:, None]) * np.exp(-pf.delta[:, None] * t) + 0.1
    assert_allclose(lo, -pf.lower[:, None] * phi, rtol=1e-15)
    assert_allclose(hi, pf.upper[:, None] * phi, rtol=1e-15)


def test_params_use_the_one_bound_namespace():
    assert set(PerformanceFunction().params()) == {
        f"performance.{k}" for k in ("phi0", "phi_inf", "delta", "lower", "upper")
    }


@pytest.mark.parametrize(
    "deltas", [(0.2, 0.2, 0.2), (0.2, 0.5, 0.2), (0.2, 0.5, 0.5), (0.1, 0.2, 0.3)]
)
def test_decay_factors_equal_the_exponentials(deltas):
    t = 1.7
    factors = decay_factors(t, *deltas)
    # Shared exponentials must be the very same values (exact), not approximations.
    assert factors == tuple(math.exp(-d * t) for d in deltas)
    for factor, delta in zip(factors, deltas, strict=True):
        assert phi_terms_of(factor, 2.9, 0.1, delta) == phi_terms(t, 2.9, 0.1, delta)
