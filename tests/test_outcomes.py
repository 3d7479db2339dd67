"""Outcome classes and controllability (ftcblocks.outcomes), on constructed and real runs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks import simulate_batch
from ftcblocks.blocks.faults import ActuatorFault, delivered_effectiveness
from ftcblocks.blocks.plant import DEFAULT_THRUSTER_MATRIX, PlantModel, attitude_plant
from ftcblocks.errors import BoundViolationError, SimulationDivergedError
from ftcblocks.outcomes import (
    CONTROLLABILITY_RTOL,
    OUTCOMES,
    TUMBLE_ANGLE,
    batch_outcomes,
    classify_outcome,
    controllability,
    sigma_min_over,
)
from ftcblocks.paper import paper_loop

N = 50
T = np.linspace(0.0, 1.0, N)
BAND = np.full((3, N), 2.0)


def _e(peak_axis=None, peak=0.0):
    e = np.full((3, N), 0.1)
    if peak_axis is not None:
        e[peak_axis, N // 2] = peak
    return e


def _lost():
    return BoundViolationError("left", time=0.5, axis=1, error=2.1, bound=2.0)


def _diverged():
    return SimulationDivergedError("diverged", time=0.5, axis=3)


@pytest.mark.parametrize(
    "e, err, expected",
    [
        (_e(), None, "held"),
        (_e(0, 2.5), None, "bound_lost"),  # outside the band of 2, below pi: not a tumble
        (_e(2, -(TUMBLE_ANGLE + 1e-9)), None, "tumbling"),  # ok status, yet half a turn away
        (_e(1, 384.0), None, "tumbling"),
        (_e(), _lost(), "bound_lost"),
        (_e(0, 4.0), _lost(), "tumbling"),  # a tumble before the stop outranks the loss
        (_e(0, 4.0), _diverged(), "diverged"),
        (_e(), ValueError("bad"), "error"),
    ],
)
def test_classes_and_their_order(e, err, expected):
    assert classify_outcome(e, -BAND, BAND, err) == expected
    assert expected in OUTCOMES


def test_exactly_pi_is_not_a_tumble_and_nan_after_a_stop_is_ignored():
    e = _e(0, math.pi)
    e[:, -5:] = np.nan
    assert classify_outcome(e, -4 * BAND, 4 * BAND, None) == "held"


def test_tumbling_no_ppb_run_has_status_ok_but_outcome_tumbling():
    # Thrusters 2 and 3 out (as printed) without the bound: the run reaches the horizon with
    # status 'ok' while roll and yaw spin away (|e| > pi from about 3.3 s).
    loop = paper_loop("as-printed", controller="backstepping")
    res = simulate_batch(loop, 4.0, signals=["e", "bound_lo", "bound_hi"], output_step=0.01)
    assert res.status["status"].tolist() == ["ok"]
    e = np.stack([res.output(f"e[{i}]")[:, 0] for i in range(3)])
    assert np.abs(e).max() > math.pi
    assert res.outcome.tolist() == ["tumbling"]


def test_diverged_run_is_diverged():
    # Thrusters mounted the other way round while the controller believes the usual mounting:
    # the no-PPB loop runs away and the plant's divergence limit stops it.
    plant = attitude_plant(
        PlantModel(J=-DEFAULT_THRUSTER_MATRIX), timebase="sampled", h=1e-3, divergence_limit=1e3
    )
    loop = paper_loop(controller="backstepping", plant=plant)
    res = simulate_batch(
        loop, 1.0, params={"model.J": DEFAULT_THRUSTER_MATRIX},
        signals=["e", "bound_lo", "bound_hi"], output_step=0.01,
    )  # fmt: skip
    assert res.status["status"].tolist() == ["diverged"]
    assert res.outcome.tolist() == ["diverged"]


def test_batch_outcome_needs_the_error_recorded():
    with pytest.raises(ValueError, match="needs the tracking error e"):
        batch_outcomes(["u[0]"], np.zeros((3, 1, 2)), [None, None])


def _by_hand(t, fault: ActuatorFault):
    """Λ_eff from the documented equations, written independently of the kernels."""
    lam = np.ones((t.size, fault.n_thrusters))
    for i in range(fault.n_thrusters):
        on, tau = fault.onset[i], fault.ramp[i]
        rho = np.where(t < on, 0.0, np.clip((t - on) / tau, 0, 1) if tau > 0 else 1.0)
        lam[:, i] = 1 + (fault.effectiveness[i] - 1) * rho
        if fault.stuck[i]:
            lam[t >= on, i] = 0.0
    return lam


def test_controllability_against_numpy_svd():
    fault = ActuatorFault(
        [0.5, 0.2, 0.9, 0.7], [1.0, 0, 0, 0], onset=[0.0, 0.3, 0.6, 0.0], ramp=[0, 0.4, 0, 0]
    )
    fault = fault.with_stuck(3, onset=0.8)
    params = {**fault.params("fault"), "plant.J": DEFAULT_THRUSTER_MATRIX}
    lam = delivered_effectiveness(T, params)
    assert_allclose(lam, _by_hand(T, fault), atol=1e-15)
    want = min(
        np.linalg.svd(DEFAULT_THRUSTER_MATRIX @ np.diag(row), compute_uv=False)[-1]
        for row in _by_hand(T, fault)
    )
    smin, ok = controllability(T, params)
    assert_allclose(smin, want, rtol=1e-12)
    assert ok == (want > CONTROLLABILITY_RTOL * np.linalg.norm(DEFAULT_THRUSTER_MATRIX, 2))


def test_two_outages_make_the_paper_j_uncontrollable():
    # lambda_2 = lambda_3 = 0 (the as-printed faults): J Lambda has rank 2.
    fault = ActuatorFault([0.5, 0.0, 0.0, 0.3], [2.0, 3.0, 0.0, 0.0], onset=0.5)
    params = {**fault.params("fault"), "plant.J": DEFAULT_THRUSTER_MATRIX}
    smin, ok = controllability(T, params)
    assert smin < 1e-12 and not ok
    # Before the onset the same thrusters are healthy: the horizon cut at 0.4 s is fine.
    smin_early, ok_early = controllability(T[T < 0.4], params)
    want = np.linalg.svd(DEFAULT_THRUSTER_MATRIX, compute_uv=False)[-1]
    assert_allclose(smin_early, want, rtol=1e-12)
    assert ok_early


def test_intermittent_outage_counts_in_its_windows():
    fault = ActuatorFault(
        [1.0, 0.0, 0.0, 1.0], [0.0] * 4, intermittent_window=[0, 0.1, 0.1, 0],
        intermittent_duty=[1, 0.5, 0.5, 1], intermittent_seed=[0, 3, 3, 0],
    )  # fmt: skip
    params = {**fault.params("fault"), "plant.J": DEFAULT_THRUSTER_MATRIX}
    lam = delivered_effectiveness(T, params)
    absent = lam[:, 1] == 1.0
    assert absent.any() and (~absent).any()  # some windows with the outage, some without
    assert not controllability(T, params)[1]


def test_sigma_min_over_checks_shapes():
    with pytest.raises(ValueError, match="one column per thruster"):
        sigma_min_over(DEFAULT_THRUSTER_MATRIX, np.ones((2, 3)))
    with pytest.raises(ValueError, match="no 'plant.J'"):
        controllability(T, ActuatorFault.healthy(4).params("fault"))
