"""Tests of ftcblocks.blocks.sources."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks.blocks.sources import (
    DisturbanceSignal,
    Harmonic,
    ReferenceSignal,
    disturbance_source,
    reference_source,
)
from ftcblocks.kernels import kernel_of


@pytest.mark.parametrize("t", [0.0, 0.7, 3.1, 12.0])
def test_paper_reference_derivatives_by_finite_difference(t):
    ref = ReferenceSignal.paper()
    step = 1e-5
    # Central differences: error O(step²) ≈ 1e-10, so atol 1e-8.
    assert_allclose(
        (ref.value(t + step) - ref.value(t - step)) / (2 * step), ref.rate(t), atol=1e-8
    )
    assert_allclose(
        (ref.rate(t + step) - ref.rate(t - step)) / (2 * step), ref.acceleration(t), atol=1e-8
    )


def test_reference_block_outputs():
    block = reference_source()
    out = block.output(2.0, [], [])
    assert_allclose(out[:3], [1.8, 0.1, 0.6 * np.cos(3.0)])
    assert block.output_labels[3] == "yd_dot[0]"


def test_user_reference_with_wrong_derivative_rejected():
    with pytest.raises(ValueError, match="y_d_dot does not match"):
        ReferenceSignal(
            lambda t: np.array([np.sin(t), 0, 0]),
            lambda t: np.array([np.sin(t), 0, 0]),  # should be cos
            lambda t: np.zeros(3),
        )


def test_user_reference_accepted():
    ref = ReferenceSignal(
        lambda t: np.array([np.sin(t), t**2, 1.0]),
        lambda t: np.array([np.cos(t), 2 * t, 0.0]),
        lambda t: np.array([-np.sin(t), 2.0, 0.0]),
    )
    assert_allclose(ref.acceleration(1.0), [-np.sin(1.0), 2.0, 0.0])


def test_constant_sources():
    assert_allclose(ReferenceSignal.constant([0.1, 0.2, 0.3]).rate(5.0), 0)
    assert_allclose(disturbance_source(DisturbanceSignal.zero()).output(1.0, [], []), 0)
    assert_allclose(
        disturbance_source().output(np.pi / 2, [], []), [1.5, 2 * np.cos(np.pi / 4), 1.0]
    )


@pytest.mark.parametrize("bad", [lambda t: np.zeros(2), lambda t: 1.0])
def test_bad_signal_shape_rejected(bad):
    with pytest.raises(ValueError, match="3 values"):
        DisturbanceSignal(bad)


@pytest.mark.parametrize("t", [0.0, 0.9, 5.3])
def test_harmonic_form_against_closed_form(t):
    h = Harmonic(offset=[0.1, 0, 1], cos=[0.5, 0, 0], sin=[0, 2.0, 0], frequency=[1.5, 0.3, 0],
                 phase=[0.2, -1.0, 0])  # fmt: skip
    v, dv, ddv = h.terms(t)
    arg = h.frequency * t + h.phase
    value = h.offset + h.cos * np.cos(arg) + h.sin * np.sin(arg)
    assert_allclose(v, value, rtol=1e-15)
    step = 1e-5
    fd = (h.terms(t + step)[0] - h.terms(t - step)[0]) / (2 * step)
    assert_allclose(dv, fd, atol=1e-8)
    fd2 = (h.terms(t + step)[1] - h.terms(t - step)[1]) / (2 * step)
    assert_allclose(ddv, fd2, atol=1e-8)


def test_paper_signals_are_kernel_blocks_with_dispersible_parameters():
    ref, dist = reference_source(), disturbance_source()
    assert kernel_of(ref) is not None and kernel_of(dist) is not None
    t = 1.7
    out = dist.output(t, [], [], params={"disturbance.sin": [3.0, 0, 0]})
    assert_allclose(out, [3.0 * np.sin(t), 2 * np.cos(0.5 * t), 1.0], rtol=1e-14)
    out = ref.output(t, [], [], params={"reference.frequency": [0, 0, 2.0]})
    assert_allclose(out[[2, 5, 8]], [0.6 * np.cos(2 * t), -1.2 * np.sin(2 * t),
                                     -2.4 * np.cos(2 * t)], rtol=1e-14)  # fmt: skip
    with pytest.raises(ValueError, match="disturbance.frequency must be finite"):
        dist.output(t, [], [], params={"disturbance.frequency": [np.inf, 0, 0]})


def test_python_callable_stays_a_plain_block():
    """A user's callable has no kernel: the fallback case of the engines."""
    block = disturbance_source(DisturbanceSignal(lambda t: np.array([t, 0.0, 0.0])))
    assert kernel_of(block) is None
    assert_allclose(block.output(2.0, [], []), [2.0, 0, 0])


def test_default_timebase_is_sampled():
    assert reference_source().dt == disturbance_source().dt == 1e-3
