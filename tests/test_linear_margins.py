"""Margins that never return NaN: undamped modes of L on the grid, the exact limits
(alpha -> 2, L -> infinity), and property-based checks against python-control."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, assume, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from ftcblocks.linear import margins as margins_module
from ftcblocks.linear.margins import (
    classical_margins,
    disk_gain_phase,
    disk_margin,
    loop_at_a_time,
    margin_table,
    multiloop_disk_margin,
    sampled_frequency_grid,
    sensitivity_response,
)

#: The grid of the issue: it contains omega = 10 rad/s exactly (index 2666).
GRID = np.logspace(-3, 3, 4000)
S = ct.tf("s")


def spinning_satellite() -> ct.StateSpace:
    """The spinning satellite of Seiler, Packard and Gahinet (2020) with its static gain K."""
    P = ct.ss([[0, 10], [-10, 0]], np.eye(2), [[1, 10], [-10, 1]], 0)
    K = ct.ss([], [], [], [[1, -2], [0, 1]])
    return P * K


def schur_loop(L: ct.StateSpace, i: int) -> ct.StateSpace:
    """Independent loop-at-a-time transfer: L_ii - L_ir (I + L_rr)^-1 L_ri (others closed).

    Reduced to a minimal realization: the modes of L that the closed loops hide stay in the
    raw realization, and python-control evaluates its S wrongly exactly at them.
    """
    n = L.ninputs
    r = [k for k in range(n) if k != i]
    A, B, C, D = L.A, L.B, L.C, L.D
    sub = ct.ss(A, B[:, r], C[r, :], D[np.ix_(r, r)])
    closed = ct.feedback(ct.ss([], [], [], np.eye(n - 1)), sub)
    Lir = ct.ss(A, B[:, r], C[[i], :], D[np.ix_([i], r)])
    Lri = ct.ss(A, B[:, [i]], C[r, :], D[np.ix_(r, [i])])
    Lii = ct.ss(A, B[:, [i]], C[[i], :], D[np.ix_([i], [i])])
    return ct.minreal(Lii - Lir * closed * Lri, verbose=False)


def test_grid_contains_the_undamped_mode():
    assert np.min(np.abs(GRID - 10.0)) < 1e-12


# --- the loops that gave NaN --------------------------------------------------------------------


def test_spinning_satellite_margins_are_finite_on_a_grid_through_the_mode():
    L = spinning_satellite()
    tab = margin_table(L, omega=GRID, multiloop=False)
    numeric = tab[["gain_margin", "phase_margin_deg", "disk_margin", "disk_phase_margin_deg"]]
    assert not numeric.isna().to_numpy().any(), tab
    # The same margins from python-control on the independent loop-at-a-time transfer.
    for i in range(2):
        ref = ct.disk_margins(schur_loop(L, i), GRID)[0]
        got = float(tab["disk_margin"].iloc[i])
        # Ours is refined between grid points: never above the grid minimum, and close to it.
        assert got <= ref * (1 + 1e-9)
        assert_allclose(got, ref, rtol=1e-3)


def test_spinning_satellite_multiloop_is_finite_and_matches_control():
    L = spinning_satellite()
    got = multiloop_disk_margin(L, GRID)["disk_margin"]
    ref = ct.disk_margins(L, GRID)[0]
    assert np.isfinite(got)
    assert got <= ref * (1 + 1e-9)
    assert_allclose(got, ref, rtol=1e-3)


def test_siso_undamped_loop_of_the_issue_is_not_nan():
    # 1/(s^2 + 100): S = (100 - w^2)/(101 - w^2) is finite at w = 10 and unbounded at
    # sqrt(101): the closed loop s^2 + 101 is undamped, so the disk margin is 0 in the limit.
    G = 1 / (S**2 + 100)
    dm = disk_margin(G, GRID)
    assert np.isfinite(dm["disk_margin"]) and 0 <= dm["disk_margin"] < 1e-3
    assert_allclose(dm["disk_frequency_rad_s"], np.sqrt(101), rtol=1e-6)
    cm = classical_margins(G, GRID)
    assert_allclose(cm["phase_margin_deg"], 0.0, atol=1e-6)
    assert_allclose(sorted(cm["gain_crossovers"]), [np.sqrt(99), np.sqrt(101)], rtol=1e-9)


def test_siso_loop_with_undamped_pole_on_the_grid_matches_the_closed_form():
    # L = 2(s+1)/(s^2+100): L(j10) = infinity, S(j10) = 0 exactly; closed loop s^2+2s+102.
    G = 2 * (S + 1) / (S**2 + 100)
    w = np.linspace(1e-3, 100, 200001)
    Sw = (100 - w**2) / (102 - w**2 + 2j * w)
    exact = 1 / np.max(np.abs(Sw - 0.5))
    dm = disk_margin(G, GRID)
    assert_allclose(dm["disk_margin"], exact, rtol=1e-6)
    cm = classical_margins(G, GRID)
    gm, pm, _, _, wgc, _ = ct.stability_margins(G)
    assert_allclose(cm["phase_margin_deg"], pm, rtol=1e-6)
    assert_allclose(cm["gain_crossover_rad_s"], wgc, rtol=1e-6)


def test_callable_loop_infinite_at_a_grid_point():
    # A callable that returns inf exactly at the mode: S there is the limit (0 for SISO).
    def L(w):
        with np.errstate(divide="ignore", invalid="ignore"):
            out = 2 * (1j * w + 1) / (100 - w**2 + 0j)
        return np.where(np.isfinite(out), out, np.inf)

    ref = disk_margin(2 * (S + 1) / (S**2 + 100), GRID)["disk_margin"]
    got = disk_margin(L, GRID)
    assert_allclose(got["disk_margin"], ref, rtol=1e-9)
    lat = loop_at_a_time(ct.ss(2 * (S + 1) / (S**2 + 100)), 0)
    assert_allclose(lat.sensitivity(np.array([10.0])), 0.0, atol=1e-12)
    assert abs(lat(np.array([10.0]))[0]) > 1e12  # L = 1/S - 1 is (numerically) infinite


def test_closed_loop_pole_on_the_grid_gives_zero_disk_margin():
    # L = 1/(s^2 + 99): closed loop s^2 + 100 has its pole at w = 10, a grid point: S = inf.
    dm = disk_margin(1 / (S**2 + 99), GRID)
    assert dm["disk_margin"] == 0.0
    ml = multiloop_disk_margin(ct.append(ct.ss(1 / (S**2 + 99)), ct.ss(1 / S)), GRID)
    assert ml["disk_margin"] == 0.0


# --- the limits of the gain/phase interval ----------------------------------------------------


@pytest.mark.parametrize("skew", [-0.5, 0.0, 0.5, 1.0])
def test_disk_gain_phase_is_continuous_through_the_half_plane(skew):
    # alpha (1 + skew) = 2: the disk becomes a half plane Re > gamma_min; gamma_max = inf.
    a0 = 2 / (1 + skew)
    at = disk_gain_phase(a0, skew)
    assert at["disk_gain_high"] == np.inf
    # arccos has a square-root singularity at -1 (skew -0.5 lands there): 1e-12 -> ~1e-4 deg.
    for a in (a0 * (1 - 1e-12), a0 * (1 + 1e-12)):
        near = disk_gain_phase(a, skew)
        assert_allclose(near["disk_phase_margin_deg"], at["disk_phase_margin_deg"], atol=1e-3)


@pytest.mark.parametrize("alpha", [0.1, 0.5, 1.0, 2.0, 4.0, 50.0])
def test_balanced_disk_phase_margin_closed_form(alpha):
    # sigma = 0: DPM = 2 atan(alpha / 2) for every alpha (90 deg at alpha = 2, -> 180).
    got = disk_gain_phase(alpha, 0.0)["disk_phase_margin_deg"]
    assert_allclose(got, np.degrees(2 * np.arctan(alpha / 2)), rtol=1e-12)


# --- property-based checks against python-control ----------------------------------------------

DAMPING = st.sampled_from([0.0, 1e-3, 0.02, 0.3, 0.9])
PROFILE = settings(
    max_examples=20,
    deadline=None,
    derandomize=True,
    phases=[Phase.explicit, Phase.generate],  # no shrinking: a failure is reported as drawn
    suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow],
)


@st.composite
def siso_loops(draw):
    """A random SISO loop k (s+z) / ((s+p) (s^2 + 2 zeta w0 s + w0^2)) and its mode w0."""
    k = draw(st.floats(0.05, 20.0))
    z = draw(st.floats(0.1, 10.0))
    p = draw(st.floats(0.0, 5.0))
    w0 = draw(st.floats(0.3, 50.0))
    zeta = draw(DAMPING)
    L = k * (S + z) / ((S + p) * (S**2 + 2 * zeta * w0 * S + w0**2))
    return L, w0


def _grid_through(*freqs, n=1500):
    return np.unique(np.concatenate([np.logspace(-3, 3, n), np.asarray(freqs, float)]))


def _stable(L) -> bool:
    n = L.ninputs
    return bool(np.max(np.real(ct.feedback(ct.ss(L), np.eye(n)).poles())) < -1e-6)


@PROFILE
@given(case=siso_loops())
def test_siso_disk_margin_against_control(case):
    L, w0 = case
    assume(_stable(L))
    w = _grid_through(w0)
    got = disk_margin(L, w)
    ref_dm, ref_dgm, _ = ct.disk_margins(L, w)
    assert np.isfinite(got["disk_margin"])
    # Refined between grid points: never above python-control's grid minimum...
    assert got["disk_margin"] <= ref_dm * (1 + 1e-9)
    # ... and equal to the exact value 1/||S - 1/2||_inf (SLICOT AB13DD, no grid).
    truth = 1 / ct.system_norm(ct.feedback(1, ct.ss(L)) - 0.5, p="inf")
    assert_allclose(got["disk_margin"], truth, rtol=1e-4)


@PROFILE
@given(case=siso_loops())
def test_siso_classical_margins_against_control(case):
    L, w0 = case
    assume(_stable(L))
    w = _grid_through(w0, n=3000)
    got = classical_margins(L, w)
    gms, pms, _, wpcs, wgcs, _ = ct.stability_margins(L, returnall=True)
    # Every crossover python-control finds (from the polynomials) within the grid, and no other.
    inside = (wgcs > w[0]) & (wgcs < w[-1])
    assert_allclose(sorted(got["gain_crossovers"]), np.sort(wgcs[inside]), rtol=1e-7)
    if got["phase_margins_deg"]:
        # The same phase margins (as angles, mod 360) at the same crossovers; the reported
        # one is python-control's: smallest abs(PM).
        order = np.argsort(got["gain_crossovers"])
        ours = np.asarray(got["phase_margins_deg"])[order]
        theirs = pms[inside][np.argsort(wgcs[inside])]
        assert_allclose(np.mod(ours - theirs + 180, 360) - 180, 0, atol=1e-5)
        best = theirs[np.argmin(np.abs(theirs))]
        assert_allclose(np.mod(got["phase_margin_deg"] - best + 180, 360) - 180, 0, atol=1e-5)
        # Delay margin: the smallest delay e^{-s tau} that puts a crossover on -1.
        tau = np.min(np.radians(np.mod(theirs, 360)) / np.sort(wgcs[inside]))
        assert_allclose(got["delay_margin_s"], tau, rtol=1e-6)
    else:
        assert got["phase_margin_deg"] == np.inf
    keep = (wpcs > w[0]) & (wpcs < w[-1]) & np.isfinite(gms) & (gms > 0)
    if np.any(keep):
        best = gms[keep][np.argmin(np.abs(np.log(gms[keep])))]
        assert_allclose(got["gain_margin"], best, rtol=1e-6)
    else:
        assert got["gain_margin"] == np.inf


@st.composite
def mimo_loops(draw):
    """A random 2x2 loop with a lightly damped mode, and that mode's frequency."""
    w0 = draw(st.floats(0.5, 30.0))
    # Undamped modes are covered by the satellite; the reference norm (AB13DD) needs them off
    # the axis in every loop-at-a-time transfer.
    zeta = draw(st.sampled_from([1e-3, 0.02, 0.3, 0.9]))
    a = draw(st.floats(0.2, 5.0))
    A = np.zeros((3, 3))
    A[:2, :2] = [[0, 1], [-(w0**2), -2 * zeta * w0]]
    A[2, 2] = -a
    entries = st.floats(-2.0, 2.0)
    B = np.array(draw(st.lists(entries, min_size=6, max_size=6))).reshape(3, 2)
    C = np.array(draw(st.lists(entries, min_size=6, max_size=6))).reshape(2, 3)
    gain = draw(st.floats(0.1, 10.0))
    return ct.ss(A, gain * B, C, 0), w0


@pytest.mark.parametrize("h", [None, 0.05])
def test_disk_margin_peak_at_the_end_of_the_frequency_axis(h):
    # L = 1/(s + 1): abs(S - 1/2) = omega / (2 sqrt(omega^2 + 4)) grows to 1/2 as omega -> inf,
    # so alpha = 2 exactly, approached only beyond any finite grid (2.0396 on a grid to 10).
    # Sampled: the supremum is at the Nyquist frequency, z = -1, where the grid stops short.
    L = 1 / (S + 1)
    if h is None:
        w, w_end, truth = np.logspace(-2, 1, 200), np.inf, 2.0
    else:
        L = ct.c2d(L, h, "zoh")
        w = sampled_frequency_grid(h, n=200, fraction=0.5)
        w_end = np.pi / h
        s_end = 1 / (1 + complex(L(-1.0)))
        truth = 1 / abs(s_end - 0.5)
    grid_only = 1 / np.max(np.abs(sensitivity_response(L, w)[0, 0] - 0.5))
    assert grid_only > truth * (1 + 1e-3)  # the grid alone misses it (so this test can fail)
    got = disk_margin(L, w)
    assert_allclose(got["disk_margin"], truth, rtol=1e-12)
    assert got["disk_frequency_rad_s"] == w_end
    # The same end through margin_table (2x2, decoupled) for both channels and the multiloop.
    L2 = ct.append(ct.ss(L), ct.ss(L))
    tab = margin_table(L2, omega=w)
    assert_allclose(tab["disk_margin"], truth, rtol=1e-9)
    assert np.all(tab["disk_frequency_rad_s"] == w_end)


@settings(PROFILE, max_examples=10)
@given(case=mimo_loops())
def test_mimo_margins_against_control(case):
    L, w0 = case
    assume(_stable(L))
    w = _grid_through(w0, n=300)
    tab = margin_table(L, omega=w)
    per = tab.iloc[:2]
    assert not per[["disk_margin", "gain_margin", "phase_margin_deg"]].isna().to_numpy().any()
    for i in range(2):
        Li = schur_loop(L, i)
        got = float(tab["disk_margin"].iloc[i])
        truth = 1 / ct.system_norm(ct.feedback(1, Li) - 0.5, p="inf")
        assert_allclose(got, truth, rtol=1e-4)
    ml = float(tab.loc[tab["channel"] == "multiloop", "disk_margin"].iloc[0])
    ref = ct.disk_margins(L, w)[0]
    assert ml <= ref * (1 + 1e-9)
    # mu has no grid-free reference: a finer python-control grid around our peak agrees
    # (a peak at omega -> inf: python-control at a frequency far above every mode).
    w_ml = tab["disk_frequency_rad_s"].iloc[2]
    fine = np.linspace(0.99, 1.01, 201) * w_ml if np.isfinite(w_ml) else np.array([1e9])
    assert_allclose(ml, ct.disk_margins(L, fine)[0], rtol=1e-4)
    assert ml <= tab["disk_margin"].iloc[:2].min() * (1 + 1e-9)


# --- the multiloop peak search against AB13MD at every grid point ------------------------------


def _dense_mu(L, w) -> np.ndarray:
    """The μ upper bound of S - I/2 from SLICOT AB13MD at every grid point (no search)."""
    from slycot import ab13md

    S = sensitivity_response(L, w).transpose(2, 0, 1)
    n = S.shape[1]
    S = S - 0.5 * np.eye(n)
    return np.array([ab13md(m, np.ones(n, int), 2 * np.ones(n, int))[0] for m in S])


def _dense_refined(L, w, dense) -> float:
    """μ's peak refined from the grid's largest value, as the margins refine it."""
    from slycot import ab13md

    n = sensitivity_response(L, w[:1]).shape[0]

    def mu(x):
        m = sensitivity_response(L, np.array([x]))[:, :, 0] - 0.5 * np.eye(n)
        return ab13md(m, np.ones(n, int), 2 * np.ones(n, int))[0]

    return margins_module._peak(mu, w, dense)[0]


def sharp_resonance(w_res: float, zeta: float = 0.01) -> ct.StateSpace:
    """A coupled 2x2 loop whose closed loop has a lightly damped pair at w_res.

    Channel 0 is w²/(s(s + 2ζw)): S₀₀ = s(s + 2ζw)/(s² + 2ζws + w²), a peak of about 1/(2ζ)
    and relative width ζ; the off-diagonal terms make μ differ from either channel's |S|.
    """
    L1 = w_res**2 / (S * (S + 2 * zeta * w_res))
    L2 = 2 / (S + 1)
    c = 0.3 / (S + 2)
    return ct.ss(ct.tf([[L1.num[0][0], c.num[0][0]], [c.num[0][0], L2.num[0][0]]],
                       [[L1.den[0][0], c.den[0][0]], [c.den[0][0], L2.den[0][0]]]))  # fmt: skip


def test_multiloop_search_finds_a_resonance_between_the_coarse_points():
    w = np.logspace(-1, 1, 600)
    stride = margins_module._MU_STRIDE
    # The resonance half-way (in log ω) between two coarse points: a search on the coarse
    # points alone misses most of its peak (checked below, so this test can fail).
    k = stride * (w.size // (2 * stride)) + stride // 2
    L = sharp_resonance(float(w[k]), zeta=0.005)
    dense = _dense_mu(L, w)
    coarse = dense[::stride]
    assert coarse.max() < 0.8 * dense.max()
    n = L.ninputs
    M = sensitivity_response(L, w).transpose(2, 0, 1) - 0.5 * np.eye(n)
    idx, value, calls = margins_module._grid_mu_peak(M, w, np.ones(n, int), 2 * np.ones(n, int))
    assert idx == int(np.argmax(dense))
    assert_allclose(value, dense.max(), rtol=1e-9)
    assert calls < w.size / 2
    got = multiloop_disk_margin(L, w)["disk_margin"]
    # The same refinement from AB13MD's peak over the whole grid (the search it replaces).
    assert_allclose(got, 1 / _dense_refined(L, w, dense), rtol=1e-9)
    # The grid does not resolve this peak (ours is far below the grid's alpha); a fine grid
    # around the resonance does, and agrees with the refined one.
    fine = np.linspace(0.97, 1.03, 801) * w[k]
    assert got < 0.8 / dense.max()
    assert_allclose(got, 1 / _dense_mu(L, fine).max(), rtol=1e-3)


@pytest.fixture(scope="module")
def paper_opening():
    from ftcblocks.linear import loop_transfers, trim_loop
    from ftcblocks.studies.paper_linear import steady_loop

    loop = steady_loop(observer="ilo", controller="ppb", pade_order=3)
    return loop_transfers(loop, "u", trim_loop(loop), to="fault")


def test_multiloop_search_equals_the_dense_grid_on_the_paper_loop(paper_opening):
    w = np.logspace(-3, 4, 800)
    dense = _dense_mu(paper_opening, w)
    n = paper_opening.L.ninputs
    M = sensitivity_response(paper_opening, w).transpose(2, 0, 1) - 0.5 * np.eye(n)
    idx, value, calls = margins_module._grid_mu_peak(M, w, np.ones(n, int), 2 * np.ones(n, int))
    assert idx == int(np.argmax(dense))
    assert_allclose(value, dense.max(), rtol=1e-9)
    assert calls < w.size / 4
    ml = margin_table(paper_opening, omega=w).set_index("channel").loc["multiloop"]
    assert_allclose(ml["disk_margin"], 1 / _dense_refined(paper_opening, w, dense), rtol=1e-9)
    assert ml["disk_margin"] <= 1 / dense.max() * (1 + 1e-9)
    assert_allclose(ml["disk_margin"], 1 / dense.max(), rtol=1e-3)
