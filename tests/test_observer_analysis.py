"""Tests of ftcblocks.observer_analysis against independent truths.

Tolerances are stated at each assertion.  Independent truths used: Δ(s) itself (residual),
the argument principle vs multi-start Newton, closed-form roots of special cases, an explicit
state-transition matrix of the sampled recursion, simulations (exact-delay simulator, an
independent sampled recursion, and the observer block of ftcblocks.observers), and
hand-computed fractions.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

from ftcblocks import observer_analysis as oa

KEYS = ("q", "l1", "l2", "l3", "T")
ILO = tuple(oa.PAPER_ILO[k] for k in KEYS)
TLO = tuple(oa.PAPER_TLO[k] for k in KEYS)

GAIN_SETS = {
    "ILO": ILO,
    "TLO": TLO,
    "l1 negative": (16.0, -0.5, 9.0, 13.0, 0.02),
    "retarded l1=0": (16.0, 0.0, 9.0, 13.0, 0.02),
    "unstable l1=1.2": (16.0, 1.2, 9.0, 13.0, 0.02),
    "slow delay": (5.0, 0.7, 3.0, -2.0, 0.2),
    "l2 negative": (16.0, 0.88, -1.5, 0.5, 0.02),
}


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


def test_growth_for_l1_above_one_matches_chain_in_simulation():
    q, l1, l2, l3, T = 16.0, 1.05, 9.0, 13.0, 0.02
    sim = oa.simulate_error_dynamics(q, l1, l2, l3, T, t_final=3.0, N=20)
    rate = oa.fit_decay_rate(sim.t, sim.dtilde, t_min=1.0, t_max=3.0)
    # Tolerance 5 %: the envelope carries the O(1/k^2) drift of the chain members.
    assert_allclose(rate, math.log(l1) / T, rtol=0.05)


def test_paper_biases_8_0_and_17_6_percent():
    ilo = oa.estimation_bias(16, 0.88, 9, 13)
    tlo = oa.estimation_bias(16, 0.88, 9, 0)
    # Hand computation: q(1-l1) = 1.92; bias = 1.92 / (1.92 + l2 + l3).
    assert_allclose([ilo, tlo], [1.92 / 23.92, 1.92 / 10.92], rtol=1e-12)
    assert (round(100 * ilo, 1), round(100 * tlo, 1)) == (8.0, 17.6)


@pytest.mark.parametrize("name", ["ILO", "TLO", "l2 negative"])
def test_dc_gain_matches_long_simulation(name):
    q, l1, l2, l3, T = GAIN_SETS[name]
    sim = oa.simulate_error_dynamics(q, l1, l2, l3, T, t_final=12.0, N=10, e0=0.0, d=1.0)
    # l2 negative decays slowest (rightmost root about -2/s): 12 s leaves < 1e-9.
    assert_allclose(sim.dhat[-1], oa.estimation_dc_gain(q, l1, l2, l3), atol=1e-8)
    fr = oa.estimation_frd(q, l1, l2, l3, T, [0.0])
    assert_allclose(np.asarray(fr.frdata).reshape(-1)[0].real, sim.dhat[-1], atol=1e-8)


def test_frequency_response_matches_sinusoidal_simulation():
    q, l1, l2, l3, T = ILO
    l3s = np.array([l3, 0.0])
    for w in (0.5, 1.0, 1.5):
        period = 2 * math.pi / w
        sim = oa.simulate_error_dynamics(
            q, l1, l2, l3s, T, t_final=4.0 + period, N=20, e0=0.0, d=lambda t, w=w: math.sin(w * t)
        )
        sel = sim.t >= 4.0
        basis = np.c_[np.sin(w * sim.t[sel]), np.cos(w * sim.t[sel])]
        coef = np.linalg.lstsq(basis, sim.dtilde[sel], rcond=None)[0]
        amp = np.hypot(coef[0], coef[1])
        table = oa.estimation_error_table([w])
        # Tolerance 1e-4 relative: FOH integration error O(h^2) at h = 1 ms, transient < 1e-10.
        assert_allclose(amp, table["error_gain"].to_numpy(), rtol=1e-4)


def test_estimation_table_values_and_ordering():
    tab = oa.estimation_error_table((0.0, 0.5, 1.0, 1.5))
    ilo = tab[tab.observer == "ILO"]["error_gain"].to_numpy()
    tlo = tab[tab.observer == "TLO"]["error_gain"].to_numpy()
    assert_allclose(ilo[0], 1.92 / 23.92, rtol=1e-12)
    assert_allclose(tlo[0], 1.92 / 10.92, rtol=1e-12)
    assert np.all(ilo < tlo)
    frd = oa.estimation_error_frd(*ILO, [0.5, 1.0, 1.5])
    assert_allclose(np.abs(np.asarray(frd.frdata)).reshape(-1), ilo[1:], rtol=1e-12)


@pytest.mark.parametrize("name", ["ILO", "TLO", "slow delay"])
def test_decay_rate_matches_spectral_abscissa(name):
    q, l1, l2, l3, T = GAIN_SETS[name]
    res = oa.spectral_abscissa(q, l1, l2, l3, T, verify=False)
    sim = oa.simulate_error_dynamics(
        q, l1, l2, l3, T, t_final=40 * T + 25 / abs(res.abscissa), N=20
    )
    t_min = 25 * T
    rate = oa.fit_decay_rate(sim.t, sim.dtilde, t_min=t_min, t_max=t_min + 12 / abs(res.abscissa))
    # Tolerance 5 %: the chain members approach ln|l1|/T as 1/k^2, so the envelope slope
    # converges slowly; 5 % separates it from the next root (ILO: -9.62, TLO: -13.3).
    assert_allclose(rate, res.abscissa, rtol=0.05)


def test_paper_point_abscissa_is_chain_limit():
    for g in (ILO, TLO):
        res = oa.spectral_abscissa(*g)
        assert_allclose(res.abscissa, math.log(0.88) / 0.02, rtol=1e-12)
        assert not res.attained
        assert res.rightmost_root.real < res.chain_abscissa


# --------------------------------------------------------------------------- sampled data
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


# ------------------------------------------------------------------------ conditions
def test_sufficient_conditions_hand_computed():
    # All constants 1: m1 = m2 = m3 = 4, a = 1 + 1 + 1/2 = 2.5.
    k = oa.sufficient_conditions(16, 0.2, 1.0, 0.3, np.ones(8))
    assert_allclose(k, [16 - 0.5 - 10.0, 1 - 10 * 0.04, 1 - 10 * 0.09], rtol=1e-12)
    kd = oa.sufficient_conditions(16, 0.2, 1.0, 0.3, np.ones(8), variant="derived")
    assert_allclose(kd[0], k[0] - 1, rtol=1e-12)


@pytest.mark.parametrize("variant", ["printed", "derived"])
@pytest.mark.parametrize("name", ["ILO", "TLO"])
def test_conditions_infeasible_at_paper_gains(name, variant):
    q, l1, l2, l3, _ = GAIN_SETS[name]
    cr = oa.check_sufficient_conditions(q, l1, l2, l3, variant=variant)
    assert not cr.feasible
    assert cr.reduced_margin < 0
    # The best k1 found is below lambda_min(Q) - l2^2 = 16 - 81, as the necessary bound says.
    assert cr.k[0] < 16 - 81
    if l3:
        assert cr.k[2] < 1 - 169
    assert any("l2^2 = 81" in v for v in cr.necessary_violations)


def test_conditions_feasible_for_small_gains_and_methods_agree():
    cr = oa.check_sufficient_conditions(16.0, 0.3, 1.0, 0.5)
    assert cr.feasible and cr.reduced_margin > 0
    k = oa.sufficient_conditions(16.0, 0.3, 1.0, 0.5, np.array(list(cr.constants.values())))
    assert k[0] > 0 and k[1] >= 0 and k[2] >= 0


def test_conditions_region_lies_inside_exact_stability_region():
    chart = oa.stability_chart(
        "l2",
        np.linspace(-4, 4, 9),
        "l3",
        np.linspace(-1, 1, 9),
        base=oa.PAPER_ILO,
        progress=False,
    )
    assert chart["conditions_feasible"].any()
    # A valid sufficient condition can only hold where the observer is exactly stable.
    assert chart.loc[chart["conditions_feasible"], "stable"].all()
    # Verdicts of the reduced grid and of the full search agree on a sample of points.
    for _, row in chart.iloc[::10].iterrows():
        cr = oa.check_sufficient_conditions(16.0, 0.88, row["l2"], row["l3"], maxiter=150)
        assert cr.feasible == bool(row["conditions_feasible"])


def test_stability_chart_agrees_with_verified_abscissa():
    chart = oa.stability_chart(
        "l1",
        np.linspace(-1.1, 1.1, 5),
        "l3",
        np.linspace(-30, 40, 5),
        progress=False,
        conditions=False,
    )
    assert isinstance(chart, pd.DataFrame) and len(chart) == 25
    for _, row in chart.iloc[::4].iterrows():
        res = oa.spectral_abscissa(16.0, row["l1"], 9.0, row["l3"], 0.02)
        assert res.roots_right_of_abscissa == 0
        assert_allclose(row["abscissa"], res.abscissa, atol=1e-8)


# ------------------------------------------------------------------------------- Padé
def test_pade_eigenvalues_converge_to_exact_roots():
    tab = oa.pade_convergence(*ILO, orders=(2, 4, 6, 8, 10))
    for _tgt, grp in tab.groupby(tab["target"].astype(str)):
        err = grp.sort_values("order")["error"].to_numpy()
        # Monotone improvement down to round-off (1e-10).
        assert np.all((np.diff(err) < 0) | (err[1:] < 1e-10))
    at10 = tab[tab.order == 10].sort_values("error")["error"].to_numpy()
    assert at10[0] < 1e-9  # the low-frequency root
    assert at10[1] < 1e-5  # the first chain member


def test_pade_system_dc_gain_is_exact():
    import control as ct

    for g in (ILO, TLO):
        sys = oa.pade_error_system(*g, 4)
        # P(0) = 1 for every Padé order, so the DC gain is exact.
        dc = ct.dcgain(sys)
        assert_allclose(np.ravel(dc)[1], oa.estimation_dc_gain(*g[:4]), rtol=1e-10)


# ------------------------------------------------------------------ observer block (other dev)
@pytest.mark.parametrize("timebase", ["sampled", "continuous"])
@pytest.mark.parametrize("which", ["ILO", "TLO"])
def test_dc_gain_against_observer_block(which, timebase):
    obs_mod = pytest.importorskip("ftcblocks.observers")
    import control as ct

    from ftcblocks.plant import PlantModel

    gains = obs_mod.LearningObserverGains()
    if which == "TLO":
        gains = gains.traditional()
    block = obs_mod.learning_observer(gains, timebase=timebase, h=1e-3)
    model = PlantModel()
    J = np.asarray(model.J)
    d = np.array([1.0, -0.5, 2.0])
    # chi1 = chi2 = 0 (so f = 0 and the true chi2 stays 0) with J u = -d means d_l = d.
    u = np.linalg.pinv(J) @ (-d)
    t = np.arange(0, 3.0 + 1e-12, 1e-3) if timebase == "sampled" else np.linspace(0, 3.0, 301)
    U = np.concatenate([np.zeros(6), u])[:, None] * np.ones(t.size)
    x0 = obs_mod.observer_initial_state(block, np.zeros(3))
    # Tight solver tolerances: with solve_ivp's defaults (rtol 1e-3) the Padé block's d̂
    # settles about 2 % off the DC gain (observed), an integration error, not a model one.
    resp = ct.input_output_response(block, t, U, x0, solve_ivp_kwargs={"rtol": 1e-9, "atol": 1e-12})
    dhat = resp.outputs[:3, -1]
    expect = oa.estimation_dc_gain(16.0, 0.88, 9.0, 13.0 if which == "ILO" else 0.0) * d
    # Tolerance 1e-4 absolute: after 3 s the slowest mode (about -5.8/s sampled) leaves < 1e-7.
    assert_allclose(dhat, expect, atol=1e-4)


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: oa.spectral_abscissa(0.0, 0.88, 9, 13, 0.02), "q .* must be > 0"),
        (lambda: oa.spectral_abscissa(-1.0, 0.88, 9, 13, 0.02), "q .* must be > 0"),
        (lambda: oa.find_roots(16, 0.88, 9, 13, 0.0), "T .* must be > 0"),
        (lambda: oa.characteristic_function(1j, 16, 0.88, 9, 13, -0.02), "T .* must be > 0"),
        (lambda: oa.sampled_spectrum(*ILO, 2.5), "N .* must be an integer"),
        (lambda: oa.sampled_spectrum(*ILO, 20.0), "N .* must be an integer"),
        (lambda: oa.sampled_spectrum(*ILO, 0), "N .* must be an integer >= 1"),
        (lambda: oa.sampled_characteristic_polynomial(*ILO, True), "must be an integer"),
        (lambda: oa.spectral_abscissa(16, float("nan"), 9, 13, 0.02), "l1 must be finite"),
        (lambda: oa.simulate_error_dynamics(*ILO, t_final=1.0, N=3.5), "must be an integer"),
        (lambda: oa.estimation_error_frd(*ILO, [-1.0]), "omega must be"),
        (lambda: oa.sufficient_conditions(16, 0.1, 1, 0.1, np.zeros(8)), "must all be > 0"),
        (lambda: oa.stability_chart("l1", [0.1], "l1", [0.2]), "two different names"),
        (lambda: oa.root_bound(math.log(0.88) / 0.02, *ILO), "equals the chain abscissa"),
        (lambda: oa.check_sufficient_conditions(16, 0.1, 1, 0.1, variant="x"), "variant"),
    ],
)
def test_bad_input_raises_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call()


# ------------------------------------------------------------------------------- study
def test_study_writes_files(tmp_path):
    from ftcblocks.studies import observer_gains

    res = observer_gains.run(
        tmp_path,
        grid_size=4,
        sampled_steps=(20,),
        pade_orders=(2, 6),
        decay_t_final=2.5,
        dc_t_final=6.0,
        progress=False,
    )
    names = {p.name for p in res["files"]}
    for expected in (
        "spectrum.csv",
        "roots.csv",
        "roots.png",
        "sampled_spectrum.csv",
        "estimation_error.csv",
        "estimation_error.png",
        "conditions.csv",
        "chart_l1_l3.png",
        "chart_q_T_ILO.csv",
        "chart_l2_l3_zoom.csv",
        "decay.csv",
        "dc_gain.csv",
        "pade_convergence.csv",
        "report.md",
    ):
        assert expected in names
        assert (tmp_path / expected).stat().st_size > 0
    spec = pd.read_csv(tmp_path / "spectrum.csv")
    assert_allclose(spec["abscissa"], math.log(0.88) / 0.02, rtol=1e-10)
    assert (spec["roots_right_of_abscissa_plus_margin"] == 0).all()
    est = pd.read_csv(tmp_path / "estimation_error.csv")
    assert_allclose(est.loc[est.omega == 0, "error_gain"], [1.92 / 23.92, 1.92 / 10.92], rtol=1e-10)
    dc = pd.read_csv(tmp_path / "dc_gain.csv")
    assert (dc["abs_diff"] < 1e-6).all()
    assert "Spectral abscissa" in (tmp_path / "report.md").read_text(encoding="utf-8")


def test_cli_registers_subcommand(tmp_path):
    from ftcblocks.cli import build_parser
    from ftcblocks.studies import observer_gains

    args = build_parser().parse_args(["observer-gains", "--out", str(tmp_path)])
    assert args.func is observer_gains.main
    assert args.out == str(tmp_path)
    default = build_parser().parse_args(["observer-gains"])
    assert default.out == "results/observer_gains/"
