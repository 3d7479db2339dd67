"""Tests of ftcblocks.runrules: the time grid, the checks and the truncation rule."""

from __future__ import annotations

import inspect

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks.engines import api as simulate_module
from ftcblocks.errors import BoundViolationError, SimulationDivergedError
from ftcblocks.runrules import (
    check_on_violation,
    first_nonfinite,
    kept_sample_count,
    time_grid,
    times_before_failure,
)


def test_time_grid_is_whole_steps():
    assert_allclose(time_grid(0.005, 1e-3), [0, 1e-3, 2e-3, 3e-3, 4e-3, 5e-3], rtol=0, atol=1e-18)
    with pytest.raises(ValueError, match="whole multiple"):
        time_grid(0.0055, 1e-3)


@pytest.mark.parametrize(
    "t_final, step, name",
    [(np.inf, 1e-3, "t_final"), (np.nan, 1e-3, "t_final"), (-1.0, 1e-3, "t_final"),
     (0.0, 1e-3, "t_final"), (1.0, np.nan, "step"), (1.0, 0.0, "step")],
)  # fmt: skip
def test_time_grid_names_a_horizon_or_step_that_is_not_finite_and_positive(t_final, step, name):
    """Before: inf raised OverflowError, nan 'cannot convert float NaN to integer', -1 'got
    -1000 steps'."""
    with pytest.raises(ValueError, match=rf"^{name} must be a finite number > 0 \[s\]; got "):
        time_grid(t_final, step)


@pytest.mark.parametrize(
    ("failure", "sampled", "kept"),
    [
        (0.005, True, 4),  # samples 0..4 ms are before it; the last is dropped
        (0.005, False, 5),  # continuous: strictly before (with a 1e-9 s margin)
        (0.0050000000001, False, 5),  # within the margin: the 5 ms sample is not kept
        (0.0, True, 0),
        (1.0, True, 10),  # after the horizon: everything but the last
    ],
)
def test_kept_sample_count(failure, sampled, kept):
    times = np.arange(11) * 1e-3
    assert kept_sample_count(times, failure, sampled) == kept


def test_times_before_failure_raises_when_nothing_is_left():
    err = BoundViolationError("left", time=1e-3, axis=0, error=1.0, bound=0.9)
    with pytest.raises(BoundViolationError):
        times_before_failure(np.arange(11) * 1e-3, err, True)
    kept = times_before_failure(np.arange(11) * 1e-3, err.__class__(
        "left", time=5e-3, axis=0, error=1.0, bound=0.9), True)  # fmt: skip
    assert kept.size == 4


def test_first_nonfinite_names_the_output_and_time():
    outputs = np.zeros((2, 5))
    outputs[1, 3] = np.nan
    with pytest.raises(SimulationDivergedError, match=r"output b became non-finite at t = 3"):
        first_nonfinite(np.arange(5.0), outputs, ["a", "b"])
    first_nonfinite(np.arange(5.0), np.zeros((2, 5)), ["a", "b"])  # finite: no error


def test_on_violation_is_checked():
    with pytest.raises(ValueError, match="'raise' or 'truncate'"):
        check_on_violation("nan")


def test_engines_default_to_compiled():
    assert simulate_module.ENGINES[0] == "compiled"
    for fn in (simulate_module.simulate, simulate_module.simulate_batch):
        assert inspect.signature(fn).parameters["engine"].default == "compiled"


def test_unknown_engines_are_refused():
    with pytest.raises(ValueError, match="engine must be one of"):
        simulate_module.simulate(None, 1.0, engine="numpy")
    with pytest.raises(ValueError, match="for a batch"):
        simulate_module.simulate_batch(None, 1.0, engine="control")


def test_run_index_is_data_not_text():
    err = SimulationDivergedError("plant: state 3 diverged", time=1.0, axis=3)
    assert str(err) == "plant: state 3 diverged"
    err.run = 7
    assert (
        str(err) == "plant: state 3 diverged (run 7)" and err.message == "plant: state 3 diverged"
    )
