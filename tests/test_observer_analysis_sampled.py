"""Tests of ftcblocks.observer_analysis.sampled: the sampled observer's spectrum.

Tolerances are stated at each assertion. Independent truth: an explicit state-transition
matrix of the sampled recursion.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from _observer_analysis_cases import ILO, TLO
from numpy.testing import assert_allclose

from ftcblocks import observer_analysis as oa


def _transition_matrix(q, l1, l2, l3, T, N):
    """Explicit one-step map of (e(k), d̂(k-1..k-N), e(k-1..k-N)), built from the recursion."""
    h = T / N
    n = 1 + 2 * N
    A = np.zeros((n, n))
    # d̂(k) = l1 d̂(k-N) + l2 e(k) + l3 e(k-N)
    dhat_row = np.zeros(n)
    dhat_row[0] = l2
    dhat_row[N] = l1
    dhat_row[2 * N] = l3
    A[0] = -h * dhat_row
    A[0, 0] += 1 - h * q
    A[1] = dhat_row
    for j in range(2, N + 1):
        A[j, j - 1] = 1
    A[N + 1, 0] = 1
    for j in range(N + 2, 2 * N + 1):
        A[j, j - 1] = 1
    return A


@pytest.mark.parametrize("N", [1, 2, 5, 20])
@pytest.mark.parametrize("g", [ILO, TLO, (16.0, 1.0, 9.0, 13.0, 0.02)])
def test_sampled_polynomial_matches_transition_matrix(g, N):
    sp = oa.sampled_spectrum(*g, N)
    eig = np.linalg.eigvals(_transition_matrix(*g, N))
    # Tolerance 1e-9 on the spectral radius (both are eigenvalue computations).
    assert_allclose(sp.spectral_radius, np.abs(eig).max(), rtol=1e-9)
    # Every polynomial root is an eigenvalue: A - rI is singular (smallest singular value
    # below 1e-9 of the largest).  The other N eigenvalues of A are the nilpotent zeros.
    A = _transition_matrix(*g, N)
    for r in sp.roots:
        sv = np.linalg.svd(A - r * np.eye(A.shape[0]), compute_uv=False)
        assert sv[-1] < 1e-9 * sv[0]
    assert sp.roots.size == N + 1


def test_sampled_mode_at_nyquist_and_rate():
    sp = oa.sampled_spectrum(*ILO, 20)  # h = 1e-3
    assert sp.h == pytest.approx(1e-3)
    # The dominant mode is real negative: frequency exactly pi/h.
    assert_allclose(sp.dominant_frequency, sp.nyquist_frequency, rtol=1e-9)
    assert sp.stable
    # A long run of the recursion decays at the spectral radius (tolerance 1 %).
    A = _transition_matrix(*ILO, 20)
    x = np.zeros(A.shape[0])
    x[0] = 1.0
    norms = []
    for _ in range(6000):
        x = A @ x
        norms.append(np.abs(x).max())
    slope = np.polyfit(np.arange(3000, 6000), np.log(norms[3000:]), 1)[0]
    assert_allclose(math.exp(slope), sp.spectral_radius, rtol=1e-3)


@pytest.mark.parametrize("N", [2, 4, 10, 20, 50])
def test_l1_one_marginal_continuous_unstable_sampled(N):
    g = (16.0, 1.0, 9.0, 13.0, 0.02)
    cont = oa.spectral_abscissa(*g)
    assert cont.abscissa == 0.0  # chain limit ln 1 / T, not attained
    assert cont.rightmost_root.real < 0
    assert cont.roots_right_of_abscissa == 0
    sp = oa.sampled_spectrum(*g, N)
    assert sp.spectral_radius > 1.0
    assert_allclose(sp.dominant_frequency, sp.nyquist_frequency, rtol=1e-9)


def test_sampled_rate_approaches_continuous_as_h_shrinks():
    c = oa.spectral_abscissa(*ILO, verify=False).abscissa
    rates = [oa.sampled_spectrum(*ILO, N).equivalent_rate for N in (10, 20, 50, 200)]
    gaps = np.abs(np.array(rates) - c)
    assert np.all(np.diff(gaps) < 0)
    assert gaps[-1] < 0.1


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: oa.sampled_spectrum(*ILO, 2.5), "N .* must be an integer"),
        (lambda: oa.sampled_spectrum(*ILO, 20.0), "N .* must be an integer"),
        (lambda: oa.sampled_spectrum(*ILO, 0), "N .* must be an integer >= 1"),
        (lambda: oa.sampled_characteristic_polynomial(*ILO, True), "must be an integer"),
    ],
)
def test_bad_input_raises_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call()
