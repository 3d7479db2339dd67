"""Tests of ftcblocks.metrics on signals with known answers."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks.metrics import DEFINITIONS, bound_margin, convergence_time, rmse


def test_rmse_whole_and_window():
    t = np.linspace(0, 10, 1001)
    x = np.vstack([np.ones_like(t), np.where(t < 5, 3.0, 0.0)])
    assert_allclose(rmse(t, x), [1.0, np.sqrt(9 * 500 / 1001)])
    assert_allclose(rmse(t, x, window=(5, 10)), [1.0, 0.0])
    with pytest.raises(ValueError, match="no sample"):
        rmse(t, x, window=(20, 30))


def test_convergence_time():
    t = np.linspace(0, 10, 1001)
    x = np.vstack([np.exp(-t), np.ones_like(t), np.zeros_like(t)])
    # e^{-t} <= 0.01 from t = ln 100 = 4.605 s: first grid point after the last exceedance
    assert_allclose(convergence_time(t, x, 0.01), [4.61, np.inf, 0.0], atol=1e-12)
    with pytest.raises(ValueError, match="tol"):
        convergence_time(t, x, 0.0)


def test_bound_margin():
    e = np.array([[0.0, 0.5], [0.9, -0.2]])
    assert_allclose(bound_margin(e, -np.ones_like(e), np.ones_like(e)), [0.5, 0.1])
    assert "t_start" in DEFINITIONS["rmse"]


def test_tracking_metrics_refuses_what_is_not_a_trajectory_frame():
    """Before: a TimeResponseData gave a bare IndexError from python-control."""
    import pandas as pd

    from ftcblocks import simulate
    from ftcblocks.metrics import tracking_metrics
    from ftcblocks.paper import paper_loop

    resp = simulate(paper_loop(), 0.005)
    with pytest.raises(ValueError, match=r"got TimeResponseData \(pass trajectory_frame\(resp\)"):
        tracking_metrics(resp)
    with pytest.raises(ValueError, match="needs a 'time' column and at least one sample"):
        tracking_metrics(pd.DataFrame({"time": []}))
