"""Tests of ftcblocks.observer_analysis.spectrum: characteristic function, roots, abscissa.

Tolerances are stated at each assertion. Independent truths: Δ(s) itself (residual), the
argument principle vs multi-start Newton, closed-form roots of special cases.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from _observer_analysis_cases import GAIN_SETS, ILO, TLO
from numpy.testing import assert_allclose

from ftcblocks import observer_analysis as oa


def _rel_residual(roots, q, l1, l2, l3, T):
    z = np.exp(-roots * T)
    scale = np.abs(roots + q) * (1 + abs(l1) * np.abs(z)) + abs(l2) + abs(l3) * np.abs(z)
    return np.abs(oa.characteristic_function(roots, q, l1, l2, l3, T)) / scale


@pytest.mark.parametrize("name", list(GAIN_SETS))
def test_roots_satisfy_characteristic_equation(name):
    g = GAIN_SETS[name]
    roots = oa.find_roots(*g)
    assert roots.size > 0
    # Tolerance: relative residual 1e-9 (Newton converges to ~1e-15; 1e-9 leaves room).
    assert np.all(_rel_residual(roots, *g) < 1e-9)
    # Conjugate symmetry of a real-coefficient equation.
    assert_allclose(np.sort_complex(roots), np.sort_complex(np.conj(roots)), atol=1e-8)


def test_characteristic_derivative_matches_finite_difference():
    s = np.array([-3.0 + 40j, 1.0 - 5j, -8.0 + 300j])
    h = 1e-6
    fd = (oa.characteristic_function(s + h, *ILO) - oa.characteristic_function(s - h, *ILO)) / (
        2 * h
    )
    # Tolerance: central difference error O(h^2 |Δ'''|) ~ 1e-7 relative.
    assert_allclose(oa.characteristic_derivative(s, *ILO), fd, rtol=1e-6)


@pytest.mark.parametrize("name", list(GAIN_SETS))
def test_newton_and_argument_principle_agree(name):
    q, l1, l2, l3, T = g = GAIN_SETS[name]
    roots = oa.find_roots(*g)
    c = oa.chain_abscissa(l1, T)
    # Rectangle inside the Newton search window; horizontal edges midway between chain members.
    im_edge = (5 + 0.5) * 2 * math.pi / T
    re_min = (c - 3.0) if math.isfinite(c) else roots.real.max() - 40.0
    re_max = max(c, roots.real.max()) + 30.0
    inside = (roots.real > re_min) & (roots.real < re_max) & (np.abs(roots.imag) < im_edge)
    count = oa.count_roots(*g, re_min=re_min, re_max=re_max, im_min=-im_edge, im_max=im_edge)
    assert count == int(inside.sum())
    assert count > 0


@pytest.mark.parametrize("name", list(GAIN_SETS))
def test_no_root_right_of_reported_abscissa(name):
    res = oa.spectral_abscissa(*GAIN_SETS[name])
    # The verification rectangle provably holds every root with Re s >= abscissa + margin.
    assert res.roots_right_of_abscissa == 0
    assert res.abscissa == max(res.rightmost_root.real, res.chain_abscissa)


@pytest.mark.parametrize(
    ("q", "l2", "T"), [(16.0, 9.0, 0.02), (1.0, 0.5, 0.3), (40.0, -10.0, 0.005)]
)
def test_no_learning_memory_gives_single_root(q, l2, T):
    roots = oa.find_roots(q, 0.0, l2, 0.0, T)
    # Δ(s) = s + q + l2 exactly: one root, nothing else anywhere.
    assert roots.size == 1
    assert_allclose(roots[0], -(q + l2), atol=1e-10)
    big = 50.0 * (q + abs(l2)) + 100.0
    assert oa.count_roots(q, 0.0, l2, 0.0, T, re_min=-big, re_max=big, im_min=-big, im_max=big) == 1
    res = oa.spectral_abscissa(q, 0.0, l2, 0.0, T)
    assert_allclose(res.abscissa, -(q + l2), atol=1e-10)


@pytest.mark.parametrize(
    "g",
    [
        (16.0, 1.05, 9.0, 13.0, 0.02),
        (16.0, -1.1, 9.0, 13.0, 0.02),
        (200.0, 1.5, 100.0, -50.0, 0.05),
        (0.5, -1.3, 0.0, 0.0, 0.1),
    ],
)
def test_l1_above_one_is_unstable_with_neutral_chain(g):
    q, l1, l2, l3, T = g
    c = math.log(abs(l1)) / T
    res = oa.spectral_abscissa(*g, n_chain=12)
    assert not res.stable
    assert res.abscissa >= c > 0
    # Chain member k = 12 is within the asymptotic O(1/k) distance of s_k.
    arg = 0.0 if l1 > 0 else math.pi
    sk = (math.log(abs(l1)) + 1j * (arg + 2 * math.pi * 12)) / T
    dist = np.min(np.abs(res.roots - sk))
    bound = 2 * (abs(l2) + abs(l3 / l1)) / (T * abs(sk + q)) + 1e-6
    assert dist < bound


def test_paper_point_abscissa_is_chain_limit():
    for g in (ILO, TLO):
        res = oa.spectral_abscissa(*g)
        assert_allclose(res.abscissa, math.log(0.88) / 0.02, rtol=1e-12)
        assert not res.attained
        assert res.rightmost_root.real < res.chain_abscissa


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: oa.spectral_abscissa(0.0, 0.88, 9, 13, 0.02), "q .* must be a finite number > 0"),
        (lambda: oa.spectral_abscissa(-1.0, 0.88, 9, 13, 0.02), "q .* must be a finite number > 0"),
        (lambda: oa.find_roots(16, 0.88, 9, 13, 0.0), "T .* must be a finite number > 0"),
        (
            lambda: oa.characteristic_function(1j, 16, 0.88, 9, 13, -0.02),
            "T .* must be a finite number > 0",
        ),
        (lambda: oa.spectral_abscissa(16, float("nan"), 9, 13, 0.02), "l1 must be finite"),
        (lambda: oa.root_bound(math.log(0.88) / 0.02, *ILO), "equals the chain abscissa"),
    ],
)
def test_bad_input_raises_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call()
