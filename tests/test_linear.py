"""Validation of ftcblocks.linear: trim, loop openings, margins, exact delay."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from _margins_check import python_control_margins_agree
from numpy.testing import assert_allclose

from ftcblocks.blocks.plant import attitude_f, attitude_plant
from ftcblocks.linear import (
    TrimError,
    classical_margins,
    disk_margin,
    exact_delay_response,
    frequency_grid,
    loop_transfers,
    margin_table,
    multiloop_disk_margin,
    open_loop,
    trim_loop,
    trim_plant,
)
from ftcblocks.linear.openings import signal_value
from ftcblocks.linear.trim import find_equilibrium
from ftcblocks.paper import paper_loop
from ftcblocks.studies.paper_linear import steady_loop

S = ct.tf("s")
W = frequency_grid(1e-3, 1e4, 3000)


@pytest.fixture(scope="module")
def steady():
    """The steady ILO/PPB loop (Padé order 3), its trim and the thruster opening."""
    loop = steady_loop(observer="ilo", controller="ppb", pade_order=3)
    op = trim_loop(loop)
    lt = loop_transfers(loop, "u", op, to="fault")
    return loop, op, lt


# --- trim ------------------------------------------------------------------------------------


def test_trim_is_equilibrium(steady):
    loop, op, _ = steady
    # Independent check: the loop's own right-hand side vanishes there (tol 1e-8).
    assert np.max(np.abs(loop.dynamics(0.0, op.x, np.zeros(0)))) < 1e-8
    # At rest, the plant holds chi2 = 0 and the observer's d̂ is the steady 8 % biased d_l.
    assert_allclose(op.signal("chi2"), 0.0, atol=1e-9)
    gain = loop.ftc.scenario.observer_gains.steady_gain
    assert_allclose(op.signal("dhat"), gain * op.signal("d_l"), rtol=1e-6)


def test_trim_plant_holds_attitude():
    plant = attitude_plant(timebase="continuous")
    att, d = np.array([0.3, -0.2, 0.5]), np.array([0.1, -0.4, 0.2])
    op = trim_plant(plant, attitude=att, disturbance=d)
    J = plant.params["plant.J"]
    f = attitude_f(
        att,
        np.zeros(3),
        plant.params["plant.k"],
        plant.params["plant.omega0"],
        plant.params["plant.sigma"],
    )
    assert_allclose(f + J @ op.u[:4] + d, 0.0, atol=1e-10)


def test_trim_nonconvergence_raises():
    # xdot = 1 + x^2 has no equilibrium: python-control returns None states; we raise.
    sys = ct.nlsys(lambda t, x, u, p: 1.0 + x**2, None, inputs=0, states=1, name="noeq")
    with pytest.raises(TrimError, match="did not converge"):
        find_equilibrium(sys, [0.0])


def test_trim_refuses_sgn_and_decaying_bound():
    loop = paper_loop("paper", timebase="continuous", robust="sgn")
    with pytest.raises(ValueError, match="sgn"):
        trim_loop(loop, t=1.0)
    loop = paper_loop("paper", timebase="continuous", robust="tanh")
    with pytest.raises(ValueError, match="phi0 != phi_inf"):
        trim_loop(loop)


# --- openings --------------------------------------------------------------------------------


def test_unknown_signal_lists_valid_names(steady):
    loop, _, _ = steady
    with pytest.raises(ValueError, match=r"Valid signal names: \[.*'chi2'.*'u'.*'ua'"):
        open_loop(loop, "thrust")
    with pytest.raises(ValueError, match="goes to"):
        open_loop(loop, "u", to="plant")


def test_observer_still_reads_commanded_thrust(steady):
    loop, op, _ = steady
    broken = open_loop(loop, "u", to="fault")
    obs = [s for s in broken.syslist if s.name == "observer"][0]
    assert "u[0]" in obs.input_labels and "u_inj[0]" not in obs.input_labels
    fault = [s for s in broken.syslist if s.name == "fault"][0]
    assert "u_inj[0]" in fault.input_labels


@pytest.mark.parametrize("signal,to", [("u", "fault"), ("chi2", None), ("ua", None)])
def test_closed_loop_poles_equal_feedback_poles(steady, signal, to):
    loop, op, _ = steady
    lt = loop_transfers(loop, signal, op, to=to)
    A = ct.linearize(loop, op.x, [], t=op.t).A
    p_loop = np.sort_complex(np.linalg.eigvals(A))
    p_fb = np.sort_complex(lt.closed_loop_poles())
    # Same finite-difference Jacobians: agreement to ~1e-6 of the largest pole.
    assert_allclose(p_fb, p_loop, atol=1e-6 * np.max(np.abs(p_loop)))
    # S + T = I and S (I + L) = I at a few frequencies.
    w = np.array([0.1, 3.0, 30.0])
    n = lt.L.ninputs
    Lw = lt.L(1j * w).reshape(n, n, -1)
    Sw = lt.S(1j * w).reshape(n, n, -1)
    Tw = lt.T(1j * w).reshape(n, n, -1)
    # Tolerance 1e-7: S and T come from state-space feedback of a ~30-state model.
    for k in range(w.size):
        assert_allclose(Sw[:, :, k] @ (np.eye(n) + Lw[:, :, k]), np.eye(n), atol=1e-7)
        assert_allclose(Sw[:, :, k] + Tw[:, :, k], np.eye(n), atol=1e-7)


def test_linearization_matches_nonlinear_perturbation(steady):
    """A small step injected at the thrusters: nonlinear vs linear response."""
    loop, op, lt = steady
    broken = open_loop(loop, "u", to="fault")
    G = -lt.L  # returned / injected (open loop)
    u0 = signal_value(loop, "u", op.x, op.t)
    T = np.linspace(0, 0.3, 301)
    du = 1e-4 * np.array([1.0, -0.5, 0.3, 0.2])
    U = (u0 + du)[:, None] * np.ones_like(T)
    resp = ct.input_output_response(
        broken, T, U, op.x, solve_ivp_kwargs=dict(rtol=1e-10, atol=1e-12)
    )
    lin = ct.forced_response(G, T, np.repeat(du[:, None], T.size, axis=1), 0)
    dy = resp.outputs - u0[:, None]
    # Nonlinear terms are O(|du|^2): relative agreement to 1 % of the response's size.
    assert_allclose(dy, lin.outputs, atol=1e-2 * np.max(np.abs(lin.outputs)))
    assert np.max(np.abs(lin.outputs)) > 1e-5  # the response is not trivially zero


# --- margins: textbook loops -----------------------------------------------------------------


@pytest.mark.parametrize("k", [0.5, 2.0, 10.0])
def test_integrator_margins(k):
    m = classical_margins(k / S, W)
    assert m["gain_margin"] == np.inf
    assert_allclose(m["phase_margin_deg"], 90.0, rtol=1e-9)
    assert_allclose(m["gain_crossover_rad_s"], k, rtol=1e-9)
    assert_allclose(m["delay_margin_s"], np.pi / (2 * k), rtol=1e-9)
    # Disk margins of k/s: |S - I/2| = 1/2 (sigma = 0), sup|S| = sup|T| = 1 (sigma = +-1).
    assert_allclose(disk_margin(k / S, W, skew=0.0)["disk_margin"], 2.0, rtol=1e-9)
    assert_allclose(disk_margin(k / S, W, skew=1.0)["disk_margin"], 1.0, rtol=1e-6)
    # sup|T| = 1 is reached as w -> 0; the grid starts at 1e-3: error (1e-3/k)^2/2 <= 2e-6.
    assert_allclose(disk_margin(k / S, W, skew=-1.0)["disk_margin"], 1.0, rtol=1e-5)


@pytest.mark.parametrize("k", [0.3, 1.0, 5.0])
def test_second_order_margins(k):
    m = classical_margins(k / (S * (S + 1)), W)
    wgc = np.sqrt((-1 + np.sqrt(1 + 4 * k**2)) / 2)
    pm = 90.0 - np.degrees(np.arctan(wgc))
    assert m["gain_margin"] == np.inf
    assert_allclose(m["gain_crossover_rad_s"], wgc, rtol=1e-9)
    assert_allclose(m["phase_margin_deg"], pm, rtol=1e-9)
    assert_allclose(m["delay_margin_s"], np.radians(pm) / wgc, rtol=1e-9)
    ref = ct.stability_margins(k / (S * (S + 1)))
    assert_allclose(m["phase_margin_deg"], ref[1], rtol=1e-6)


@pytest.mark.parametrize("k,tau", [(0.5, 0.1), (0.8, 0.02)])
def test_pure_delay_margins(k, tau):
    m = classical_margins(lambda w: k * np.exp(-1j * w * tau), W)
    assert_allclose(m["gain_margin"], 1 / k, rtol=1e-9)
    assert_allclose(m["phase_crossover_rad_s"], np.pi / tau, rtol=1e-9)
    assert m["phase_margin_deg"] == np.inf and m["delay_margin_s"] == np.inf
    # Integrator with delay: PM = 90° − k·tau [rad], DM = pi/(2k) − tau, GM = pi/(2 tau k).
    m = classical_margins(lambda w: k / (1j * w) * np.exp(-1j * w * tau), W)
    assert_allclose(m["phase_margin_deg"], 90 - np.degrees(k * tau), rtol=1e-9)
    assert_allclose(m["delay_margin_s"], np.pi / (2 * k) - tau, rtol=1e-9)
    assert_allclose(m["gain_margin"], np.pi / (2 * tau * k), rtol=1e-9)


def test_multiloop_disk_margin_decoupled_and_checked():
    # Decoupled loops: the multiloop disk margin is the smallest loop's one.
    L = ct.append(ct.ss(2.0 / S), ct.ss(3.0 / (S * (S + 1))))
    ml = multiloop_disk_margin(L, W)["disk_margin"]
    single = min(
        disk_margin(2.0 / S, W)["disk_margin"], disk_margin(3.0 / (S * (S + 1)), W)["disk_margin"]
    )
    assert_allclose(ml, single, rtol=1e-6)


def test_paper_loop_margins_consistent(steady):
    _, _, lt = steady
    tab = margin_table(lt, omega=W)
    assert set(tab["robust"]) == {"tanh"} and set(tab["epsilon"]) == {0.05}
    per = tab[tab["channel"] != "multiloop"]
    ml = float(tab.loc[tab["channel"] == "multiloop", "disk_margin"].iloc[0])
    # Multiloop (simultaneous) <= every loop-at-a-time disk margin.
    assert ml <= per["disk_margin"].min() * (1 + 1e-9)
    # Our multiloop number vs control.disk_margins on the same grid (no refinement there).
    ref = ct.disk_margins(lt.L, W, skew=0.0)[0]
    assert_allclose(ml, ref, rtol=1e-3)
    # A pure phase change of PM_i at crossover: loop-at-a-time disk PM <= classical PM.
    assert np.all(per["disk_phase_margin_deg"] <= per["phase_margin_deg"] + 1e-6)
    assert np.all(per["closed_loop_stable"])


def test_python_control_margins_take_the_continuous_opening():
    # The library's default Padé order: 39 states, where ct.stability_margins(lt.L[0, 0])
    # overflows (its transfer-function polynomials pass 1e308).
    loop = steady_loop(observer="ilo", controller="ppb")
    lt = loop_transfers(loop, "u", trim_loop(loop), to="fault")
    python_control_margins_agree(lt, frequency_grid(n=2000))


def test_frd_refuses_a_bad_grid(steady):
    _, _, lt = steady
    with pytest.raises(ValueError, match="increasing"):
        lt.frd(np.array([1.0, 0.5, 2.0]))


# --- exact delay -----------------------------------------------------------------------------


@pytest.mark.parametrize("order", [1, 3])
def test_pade_lft_reproduces_pade_loop(order):
    loop = steady_loop(observer="ilo", controller="ppb", pade_order=order)
    op = trim_loop(loop)
    lt = loop_transfers(loop, "u", op, to="fault")
    ex = exact_delay_response(loop, "u", op, to="fault")
    w = frequency_grid(1e-2, 1e3, 200)
    a, b = lt.evaluate(w), ex.with_pade(order).evaluate(w)
    assert_allclose(b, a, atol=1e-6 * np.max(np.abs(a)))


def test_exact_delay_padé_convergence(steady):
    loop, op, _ = steady
    ex = exact_delay_response(loop, "u", op, to="fault")
    w = frequency_grid(1e-2, 200.0, 400)
    exact = ex.evaluate(w)
    errs = [np.max(np.abs(ex.with_pade(n).evaluate(w) - exact)) for n in (1, 2, 3, 4, 6)]
    assert all(b < a for a, b in zip(errs, errs[1:], strict=False)), errs
    assert errs[-1] < 1e-6 * np.max(np.abs(exact))
    frd = ex.L
    assert isinstance(frd, ct.FrequencyResponseData) and frd.ninputs == 4
