"""Linear analysis of the sampled-data loop as simulated (ftcblocks.linear.sampled)."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from _margins_check import python_control_margins_agree
from numpy.testing import assert_allclose

from ftcblocks.linear import (
    classical_margins,
    closed_loop_map,
    delay_margins,
    disk_margin,
    exact_delay_response,
    frequency_grid,
    loop_transfers,
    margin_table,
    predict_perturbation,
    sampled_frequency_grid,
    simulate_perturbation,
    trim_loop,
)
from ftcblocks.paper import paper_loop
from ftcblocks.studies.paper_linear import steady_loop

H = 1e-3


@pytest.fixture(scope="module")
def sampled():
    """The steady ILO/PPB loop sampled at h = 1 ms (tanh), its fixed point and opening."""
    loop = steady_loop(observer="ilo", controller="ppb", timebase="sampled", h=H)
    op = trim_loop(loop)
    return loop, op


def test_python_control_margins_take_the_sampled_opening(sampled):
    loop, op = sampled
    lt = loop_transfers(loop, "u", op, to="fault")
    w = sampled_frequency_grid(H, n=2000)
    python_control_margins_agree(lt, w)
    with pytest.raises(ValueError, match="Nyquist"):
        lt.frd(np.array([1.0, 4000.0]))


# --- a discrete textbook loop -----------------------------------------------------------------


@pytest.mark.parametrize("k", [2.0, 20.0, 200.0])
def test_discrete_integrator_margins_closed_form(k):
    # L(z) = k h / (z - 1): abs(L) = k h / (2 sin(w h / 2)), angle(L) = -(pi/2 + w h / 2).
    L = ct.tf([k * H], [1, -1], dt=H)
    w = sampled_frequency_grid(H)
    m = classical_margins(L, w)
    wgc = 2 / H * np.arcsin(k * H / 2)
    pm = 90.0 - np.degrees(wgc * H / 2)
    assert_allclose(m["gain_crossover_rad_s"], wgc, rtol=1e-9)
    assert_allclose(m["phase_margin_deg"], pm, rtol=1e-9)
    assert_allclose(m["delay_margin_s"], np.radians(pm) / wgc, rtol=1e-9)
    gm, pm_ct, _, _, wgc_ct, _ = ct.stability_margins(L)
    assert_allclose(m["phase_margin_deg"], pm_ct, rtol=1e-6)
    # Disk margin against python-control on the same grid (ours is refined between points).
    ref = ct.disk_margins(L, w)[0]
    got = disk_margin(L, w)["disk_margin"]
    assert got <= ref * (1 + 1e-9)
    assert_allclose(got, ref, rtol=1e-3)


def test_grid_beyond_nyquist_is_refused(sampled):
    loop, op = sampled
    lt = loop_transfers(loop, "u", op, to="fault")
    with pytest.raises(ValueError, match="Nyquist"):
        margin_table(lt, omega=frequency_grid(1e-2, 1e4, 50))


def test_sgn_sampled_loop_is_refused():
    loop = paper_loop("paper", timebase="sampled", robust="sgn")
    with pytest.raises(ValueError, match="sgn"):
        trim_loop(loop, t=1.0)


# --- the sampled paper loop --------------------------------------------------------------------


def test_fixed_point_holds_constant_histories(sampled):
    loop, op = sampled
    x_next = loop.dynamics(0.0, op.x, np.zeros(0))
    assert np.max(np.abs(x_next - op.x)) < 1e-9
    # The same attitude equilibrium as the continuous design model's.
    cont = trim_loop(steady_loop(observer="ilo", controller="ppb"))
    assert_allclose(op.x[:6], cont.x[:6], atol=1e-9)


def test_linearization_predicts_the_nonlinear_sampled_loop(sampled):
    loop, op = sampled
    A = closed_loop_map(loop, op)
    assert np.max(np.abs(np.linalg.eigvals(A))) < 1  # stable at the fixed point
    rng = np.random.default_rng(3)
    dx0 = np.zeros(loop.nstates)
    dx0[:6] = 1e-5 * rng.standard_normal(6)  # attitude and rates
    steps = 400  # 0.4 s: twenty learning intervals, the delay acts twenty times
    pred = predict_perturbation(A, dx0, steps)
    sim = simulate_perturbation(loop, op, dx0, steps)
    scale = np.max(np.abs(pred[:6]))
    # Not a trivial check: the perturbation moves (and the prediction is far from holding it).
    assert np.max(np.abs(pred[:6, -1] - dx0[:6])) > 0.1 * np.max(np.abs(dx0[:6]))
    # Second-order terms only: the relative error is O(1e-5 amplitude) -> < 1e-3.
    assert np.max(np.abs(sim[:6] - pred[:6])) < 1e-3 * scale


def test_opening_closes_to_the_update_map(sampled):
    loop, op = sampled
    lt = loop_transfers(loop, "u", op, to="fault")
    assert lt.L.dt == H and lt.L.nstates == loop.nstates
    # Closing u_inj = u restores the loop's own update map (same states; the observer still
    # reads the commanded thrust).  Matrices, not eigenvalues: the shift registers give
    # clusters of N roots whose positions move like (error)^(1/N).
    closed = ct.feedback(lt.L, np.eye(lt.L.ninputs))
    A = closed_loop_map(loop, op)
    assert_allclose(closed.A, A, atol=1e-6 * np.max(np.abs(A)))
    tab = margin_table(lt, omega=sampled_frequency_grid(H, 1e-2, 300), channels=[0])
    assert tab["model"].iloc[0] == "sampled h=0.001"
    assert tab["closed_loop_stable"].all()
    assert not tab["disk_margin"].isna().any()


def test_sampled_delay_margins_approach_the_continuous_ones_as_h_shrinks():
    cont_loop = steady_loop(observer="ilo", controller="ppb")
    op = trim_loop(cont_loop)
    exact = exact_delay_response(cont_loop, "u", op, to="fault")
    channels = [0, 1, 3]  # u[2] mirrors u[1]
    cont = delay_margins(exact, omega=frequency_grid(1e-2, 1e3, 400), channels=channels)
    cont = cont["delay_margin_s"]
    diffs = []
    for h in (4e-3, 2e-3, 1e-3):
        loop = steady_loop(observer="ilo", controller="ppb", timebase="sampled", h=h)
        lt = loop_transfers(loop, "u", trim_loop(loop), to="fault")
        dm = delay_margins(lt, omega=sampled_frequency_grid(h, 1e-2, 400), channels=channels)
        assert_allclose(dm["delay_margin_samples"], dm["delay_margin_s"] / h, rtol=1e-12)
        diffs.append((cont - dm["delay_margin_s"]).to_numpy() / h)
    diffs = np.array(diffs)
    # Sampling costs delay margin, by a first-order amount in h: between the ZOH's half sample
    # and one sample on every channel (measured: 0.78 h on u[0], 0.57 h on u[1], 0.55 h on
    # u[3]), the same coefficient at each h to 5 %.
    assert np.all((diffs > 0.5) & (diffs < 1.0)), diffs
    assert_allclose(diffs[1:], diffs[:1].repeat(2, axis=0), rtol=5e-2)
