"""Frequency responses of state-space systems (ftcblocks.linear.response)."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks.linear import response


def _random(n: int, dt, seed: int) -> ct.StateSpace:
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n)) / np.sqrt(n)
    if dt:
        A *= 0.9 / np.max(np.abs(np.linalg.eigvals(A)))
    return ct.ss(A, rng.normal(size=(n, 3)), rng.normal(size=(2, n)), rng.normal(size=(2, 3)), dt)


@pytest.mark.parametrize("dt", [0, 1e-2])
@pytest.mark.parametrize("n", [5, 40, 130])
def test_response_matches_python_control(n, dt):
    sys = _random(n, dt, seed=n)
    top = np.pi / dt * 0.999 if dt else 1e3
    w = np.logspace(-2, np.log10(top), 300)
    # On a grid (the vectorized Hessenberg solve for large n) and point by point (TB05AD).
    grid = response.ss_response(sys, w)
    ref = sys.frequency_response(w).complex
    assert_allclose(grid, ref, rtol=1e-9, atol=1e-12)
    ev = response.evaluator(sys)
    points = np.stack([ev(np.array([wk]))[:, :, 0] for wk in w[::37]], axis=-1)
    assert_allclose(points, ref[:, :, ::37], rtol=1e-9, atol=1e-12)


def test_vectorized_solve_gives_inf_at_an_eigenvalue():
    # An undamped mode at 10 rad/s among 30 states: the point on it is inf, its neighbours finite.
    rng = np.random.default_rng(3)
    A = np.zeros((30, 30))
    A[:2, :2] = [[0, 10], [-10, 0]]
    A[2:, 2:] = -np.eye(28) - 0.1 * rng.random((28, 28))
    sys = ct.ss(A, rng.normal(size=(30, 2)), rng.normal(size=(2, 30)), 0)
    w = np.r_[np.logspace(-1, 0.9, 20), 10.0, np.logspace(1.1, 2, 20)]
    out = response.ss_response(sys, w)
    assert np.all(np.isinf(out[:, :, 20]))
    assert np.all(np.isfinite(np.delete(out, 20, axis=2)))
    assert_allclose(np.delete(out, 20, axis=2), sys.frequency_response(np.delete(w, 20)).complex,
                    rtol=1e-8)  # fmt: skip
