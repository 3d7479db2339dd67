"""Tests of ftcblocks.sources."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks.sources import (
    DisturbanceSignal,
    ReferenceSignal,
    disturbance_source,
    reference_source,
)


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
    out = block._out(2.0, [], [])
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
    assert_allclose(disturbance_source(DisturbanceSignal.zero())._out(1.0, [], []), 0)
    assert_allclose(disturbance_source()._out(np.pi / 2, [], []), [1.5, 2 * np.cos(np.pi / 4), 1.0])


@pytest.mark.parametrize("bad", [lambda t: np.zeros(2), lambda t: 1.0])
def test_bad_signal_shape_rejected(bad):
    with pytest.raises(ValueError, match="3 values"):
        DisturbanceSignal(bad)
