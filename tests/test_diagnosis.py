"""Fault diagnosis: exact recovery, identifiability, CUSUM theory, allocation, bad input."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks.blocks.diagnosis import (
    DiagnosisSettings,
    allocate_thrust,
    calibrate_threshold,
    confident_effectiveness,
    cusum_step,
    fault_diagnosis,
    garwood_upper,
    reconfiguring_allocator,
    siegmund_arl,
)
from ftcblocks.blocks.plant import DEFAULT_THRUSTER_MATRIX
from ftcblocks.kernels import kernel_of

J = np.asarray(DEFAULT_THRUSTER_MATRIX, float)
JP = np.linalg.pinv(J)
H = 1e-3


def _virtual(t):
    # A virtual command with several frequencies on every axis: u = J⁺v excites every
    # thruster (u stays orthogonal to J's null space [1, 1, 1, 1], as the controller's).
    return 2.0 * np.array([np.sin(2 * t) + 0.5 * np.sin(7 * t),
                           np.cos(3 * t) + 0.3 * np.sin(11 * t),
                           np.sin(5 * t + 1) + 0.4 * np.cos(13 * t)])  # fmt: skip


def _run_exact(lam, bias, *, onset=3.0, t_final=20.0, d=(0.3, -0.2, 0.1), mask=None,
               d_rate=(0.0, 0.0, 0.0)):
    """Feed the block the exact d_l = J(Λ−I)u + JΔu + d (noise-free, unfiltered); d grows at
    ``d_rate`` from the onset on."""
    blk = fault_diagnosis(DiagnosisSettings(filter=False, r=1e-6, arm_time=0.5, threshold=50.0))
    k = kernel_of(blk)
    p = k.layout.pack(blk.params)
    x, xn = np.zeros(k.nstates), np.zeros(k.nstates)
    y, info = np.zeros(k.noutputs), np.zeros(3)
    d = np.asarray(d, float)
    for n in range(int(round(t_final / H))):
        t = n * H
        u = JP @ _virtual(t)
        if mask is not None:
            u = u * mask
        on = t >= onset
        dl = J @ (((lam - 1) * u + bias) if on else 0 * u) + d
        # (from the last sample before the onset: the change window's first sample)
        dl = dl + np.asarray(d_rate, float) * max(t - onset + H, 0.0)
        inp = np.concatenate([dl, u])
        k.update(t, x, inp, p, xn, info)
        x, xn = xn, x
    k.output(t_final, x, inp, p, y, info)
    m = 4
    return dict(alarm=y[2], isolated=y[3:3 + m], lam=y[3 + m:3 + 2 * m],
                bias=y[3 + 2 * m:3 + 3 * m], std=y[3 + 3 * m:])  # fmt: skip


@pytest.mark.parametrize(
    "thruster", [0, *(pytest.param(i, marks=pytest.mark.slow) for i in (1, 2, 3))]
)
def test_exact_recovery_and_isolation_of_each_thruster(thruster):
    # Noise-free, exact d_l with a constant disturbance d present: λ and Δu recovered to
    # 1e-9, the faulty thruster isolated alone, d not taken for a fault.
    lam, bias = np.ones(4), np.zeros(4)
    lam[thruster], bias[thruster] = 0.6, 0.7
    out = _run_exact(lam, bias)
    assert out["alarm"] == 1.0
    assert_allclose(out["isolated"], np.eye(4)[thruster])
    assert_allclose(out["lam"], lam, atol=1e-9)
    assert_allclose(out["bias"], bias, atol=1e-9)


def test_double_fault_isolated():
    lam, bias = np.array([0.5, 1, 1, 0.7]), np.zeros(4)
    out = _run_exact(lam, bias)
    assert_allclose(out["isolated"], [1, 0, 0, 1])
    assert_allclose(out["lam"], lam, atol=1e-9)


def test_disturbance_ramp_at_onset_not_taken_for_a_second_thruster():
    # The disturbance starts to grow (0.5 rad/s² per s, off every column of J) at the
    # onset of a single loss: the pre-change model's slope is then wrong over the whole
    # isolation window.  The window's nuisance ramps absorb it: thruster 2 alone is
    # isolated, and once decided the healthy thrusters' λ̂ are pinned at 1 with zero spread.
    lam = np.array([1.0, 0.5, 1.0, 1.0])
    out = _run_exact(lam, np.zeros(4), t_final=6.0, d_rate=(0.5, 0.3, -0.4))
    assert out["alarm"] == 1.0
    assert_allclose(out["isolated"], [0, 1, 0, 0])
    assert_allclose(out["lam"][[0, 2, 3]], 1.0, atol=1e-12)
    assert_allclose(out["std"][[0, 2, 3]], 0.0, atol=1e-12)
    assert_allclose(out["lam"][1], 0.5, atol=1e-3)


def test_no_fault_no_alarm_and_lambda_exact():
    out = _run_exact(np.ones(4), np.zeros(4))
    assert out["alarm"] == 0.0
    assert_allclose(out["lam"], 1.0, atol=1e-9)


def test_unexcited_thruster_reported_non_identifiable():
    # Thruster 3 never fires: its λ cannot be estimated; its standard deviation stays at
    # the cap sqrt(p_lambda) = 1 while the excited thrusters' fall far below it.
    out = _run_exact(np.ones(4), np.zeros(4), mask=np.array([1, 1, 1, 0.0]))
    assert out["std"][3] == pytest.approx(1.0, abs=1e-6)
    assert np.all(out["std"][:3] < 1e-2)
    assert out["lam"][3] == pytest.approx(1.0, abs=1e-12)


def _observer_copy(w, gains=(16.0, 0.88, 9.0, 13.0), n_delay=20):
    """The sampled learning observer's error dynamics d_l → d̂ (the paper's ILO) run on w
    (steps × 3): what d̂ is without noise, written out independently of the block."""
    q, l1, l2, l3 = gains
    out = np.zeros_like(w)
    e = np.zeros(3)
    e_hist, v_hist = np.zeros((n_delay, 3)), np.zeros((n_delay, 3))
    for n in range(w.shape[0]):
        ring = n % n_delay
        val = l1 * v_hist[ring] + l2 * e + l3 * e_hist[ring]
        out[n] = val
        v_hist[ring], e_hist[ring] = val, e
        e = e + H * (w[n] - val - q * e)
    return out


def _run_through_observer(settings, lam, *, onset=3.0, t_final=6.0, fast=0.03):
    """The block fed d̂ = G[d_l] (noise-free) with a loop-like thrust: a slow part that
    cancels the paper's disturbance shape and a small fast part (``fast`` times
    :func:`_virtual`); λ̂ and its spread of the faulty thruster every 0.5 s from the onset."""
    steps = int(round(t_final / H))
    tt = np.arange(steps) * H
    slow = np.stack([1.5 * np.sin(tt), 2 * np.cos(0.5 * tt), np.ones_like(tt)], axis=1)
    u = (slow + fast * np.stack([_virtual(t) for t in tt])) @ JP.T
    theta = np.where(tt[:, None] >= onset, np.asarray(lam) - 1.0, 0.0)
    dhat = _observer_copy((theta * u) @ J.T + np.array([0.3, -0.2, 0.1]))
    blk = fault_diagnosis(settings)
    k = kernel_of(blk)
    p = k.layout.pack(blk.params)
    x, xn = np.zeros(k.nstates), np.zeros(k.nstates)
    y, info = np.zeros(k.noutputs), np.zeros(3)
    j = int(np.argmin(lam))
    rows = []
    for n in range(steps):
        k.update(tt[n], x, np.concatenate([dhat[n], u[n]]), p, xn, info)
        x, xn = xn, x
        after = tt[n] + H - onset
        if after > 0 and round(after / H) % 500 == 0:
            k.output(tt[n] + H, x, np.zeros(0), p, y, info)
            rows.append((y[2], y[7 + j], y[15 + j]))
    return np.array(rows)  # (alarm, λ̂_j, σ_j) at onset + 0.5, 1, …


def test_lambda_step_seen_through_the_observer_is_estimated_consistently():
    # A loss seen through the observer's own dynamics (noise-free d̂ = G[d_l]) with the
    # loop's kind of thrust (mostly the slow part cancelling d).  After the alarm the
    # regression is the change model: the pre-change part at θ_ref through the full
    # regressors, the new θ through the ones restarted at the change point.  λ̂ is then
    # within 0.05 and within 3σ of λ from 0.5 s after the onset on.  The no-change model
    # θ·G[J diag(u)] (``change_model=False``) gives d̂ the observer's memory of the
    # pre-onset thrust at the new θ: its λ̂ falls far below λ, with a spread far below
    # its error.
    lam = np.array([1.0, 0.4, 1.0, 1.0])
    rows = _run_through_observer(DiagnosisSettings(arm_time=0.5), lam)
    assert np.all(rows[:, 0] == 1.0)
    err = np.abs(rows[:, 1] - 0.4)
    assert np.all(err < 0.05)
    assert np.all(err < 3 * rows[:, 2])
    old = _run_through_observer(DiagnosisSettings(arm_time=0.5, change_model=False), lam)
    assert np.abs(old[:, 1] - 0.4)[:2].min() > 0.3
    assert np.all(np.abs(old[:2, 1] - 0.4) > 3 * old[:2, 2])


def _residuals_with_learning_law_noise(whiten, *, t_final=8.0, r=1e-4, seed=5):
    """The block's residual z, fed d_l plus noise of the learning law's colour: v_k =
    l₁ v_{k−N} + w_k, w white with variance r (the paper's ILO: l₁ = 0.88, N = 20)."""
    blk = fault_diagnosis(DiagnosisSettings(filter=False, r=r, threshold=np.inf,
                                            whiten=whiten))  # fmt: skip
    k = kernel_of(blk)
    p = k.layout.pack(blk.params)
    x, xn = np.zeros(k.nstates), np.zeros(k.nstates)
    rng = np.random.default_rng(seed)
    n_delay, l1 = 20, 0.88
    steps = int(round(t_final / H))
    w = rng.normal(0.0, math.sqrt(r), (steps, 3))
    v = np.zeros((steps, 3))
    for n in range(steps):
        v[n] = w[n] + (l1 * v[n - n_delay] if n >= n_delay else 0.0)
    z = np.empty(steps)
    y, info = np.zeros(k.noutputs), np.zeros(3)
    for n in range(steps):
        t = n * H
        u = JP @ _virtual(t)
        inp = np.concatenate([J @ ((np.array([1, 0.7, 1, 1]) - 1) * u) + 0.2 + v[n], u])
        k.update(t, x, inp, p, xn, info)
        x, xn = xn, x
        k.output(t + H, x, inp, p, y, info)
        z[n] = y[0]
    return z[int(1.0 / H) :]  # after the start-up of the filters


def test_prewhitening_makes_the_residual_chi_square():
    # With noise of the learning law's colour (v = l₁ v(t − Tᵢ) + w), the prewhitened
    # regression's residual is χ²₃/3 of white innovations: mean 1, no lag-N correlation.
    # The white-noise filter's residual repeats itself every Tᵢ: the CUSUM would sum each
    # burst again and again.
    z = _residuals_with_learning_law_noise(True)
    zc = z - z.mean()
    assert z.mean() == pytest.approx(1.0, abs=0.05)  # standard error ~0.01
    assert abs(np.mean(zc[:-20] * zc[20:]) / zc.var()) < 0.05
    z0 = _residuals_with_learning_law_noise(False)
    zc0 = z0 - z0.mean()
    assert np.mean(zc0[:-20] * zc0[20:]) / zc0.var() > 0.3


@numba.njit(cache=True)
def _cusum_run_lengths(mean, drift, threshold, n, seed):
    np.random.seed(seed)  # noqa: NPY002 (numba compiles only the legacy generator)
    out = np.empty(n)
    for r in range(n):
        g, k = 0.0, 0
        while True:
            k += 1
            g = cusum_step(g, np.random.normal() + mean, drift)  # noqa: NPY002
            if g > threshold:
                break
        out[r] = k
    return out


@pytest.mark.parametrize(("mean", "drift", "threshold"), [(1.0, 0.5, 5.0), (2.0, 0.5, 8.0),
                                                           (0.0, 0.5, 4.0)])  # fmt: skip
def test_cusum_delay_matches_siegmund(mean, drift, threshold):
    # Mean run length of Page's CUSUM on i.i.d. N(mean, 1) data against Siegmund's
    # approximation; tolerance 5 % (the approximation's error at these thresholds is ~1-3 %,
    # the Monte Carlo standard error < 1 % with 20000 runs).
    runs = _cusum_run_lengths(mean, drift, threshold, 20000, 7)
    arl = siegmund_arl(mean, drift, threshold)
    assert runs.mean() == pytest.approx(arl, rel=0.05)


def test_garwood_and_threshold_calibration():
    assert garwood_upper(0, 1.0) == pytest.approx(-math.log(0.05), rel=1e-9)  # 2.9957
    # Peaks exactly exponential above u0 = 0: the fitted H reproduces the target rate.
    rng = np.random.default_rng(3)
    peaks = rng.exponential(2.0, 20000)
    cal = calibrate_threshold(peaks, 1.0, 1e-3, tail_quantile=0.0)
    assert cal["threshold"] == pytest.approx(2.0 * math.log(1e3), rel=0.03)
    with pytest.raises(ValueError, match="peaks"):
        calibrate_threshold([1.0, 2.0], 1.0, 1e-3)


def test_allocation_moves_thrust_to_healthy_thrusters():
    u = JP @ np.array([1.0, -0.5, 0.3])
    assert_allclose(allocate_thrust(J, u, np.ones(4)), u, atol=1e-12)  # healthy: unchanged
    lam = np.array([1.0, 0.0, 1.0, 1.0])
    bias = np.array([0.0, 0.0, 0.2, 0.0])
    up = allocate_thrust(J, u, lam, bias)
    assert up[1] == 0.0  # the lost thruster gets nothing
    assert_allclose(J @ (lam * up + bias), J @ u, atol=1e-7)  # the torque is delivered
    half = allocate_thrust(J, u, [1, 1, 0.5, 1])
    assert_allclose(J @ (np.array([1, 1, 0.5, 1]) * half), J @ u, atol=1e-7)


def test_allocation_least_command_for_one_weakened_thruster():
    # One weakened thruster (the other three span the torques): u' is the least-norm
    # solution of J Λ u' = v, orthogonal to the null space of J Λ, so no command delivering
    # the same torque is smaller, the passive loop's fixed point u = J⁺(v − J(Λ − I)u)
    # included (Σ u'²/λ² gave 0.9928 here against the passive loop's 0.9916), and the
    # weakened thruster's command stays below the norm of the healthy three's own solution
    # however small λ is.  A weakened pair keeps the Σ u'²/λ² allocation.
    v = np.array([1.0, -0.5, 0.3])
    lam = np.array([1.0, 1.0, 0.6, 1.0])
    up = allocate_thrust(J, JP @ v, lam)
    B = J * lam
    null = np.linalg.svd(B)[2][-1]
    assert_allclose(B @ null, 0.0, atol=1e-12)
    assert abs(null @ up) < 1e-7
    passive = JP @ v
    for _ in range(500):
        passive = JP @ (v - J @ ((lam - 1) * passive))
    assert_allclose(B @ passive, v, atol=1e-10)
    assert np.linalg.norm(up) < np.linalg.norm(passive)
    healthy = np.linalg.norm(np.linalg.solve(J[:, [0, 1, 3]], v))
    for small in (1e-2, 1e-4):
        weak = allocate_thrust(J, JP @ v, [1.0, 1.0, small, 1.0])
        assert abs(weak[2]) <= healthy
    pair = np.array([1.0, 0.5, 0.6, 1.0])
    D = np.diag(pair**2)
    Bp = J * pair
    weighted = D @ Bp.T @ np.linalg.solve(Bp @ D @ Bp.T, v)
    assert_allclose(allocate_thrust(J, JP @ v, pair), weighted, atol=1e-7)


def test_allocator_block_follows_alarm():
    blk = reconfiguring_allocator()
    k = kernel_of(blk)
    p = k.layout.pack(blk.params)
    u = JP @ np.array([1.0, 0.2, -0.4])
    lam = np.array([1, 1, 0.5, 1.0])
    y, info = np.zeros(4), np.zeros(3)
    for alarm, iso in ((0.0, [0, 0, 1, 0]), (1.0, [0, 0, 1, 0])):
        inp = np.concatenate([u, lam, np.zeros(4), np.zeros(4), iso, [alarm]])
        k.output(0.0, np.zeros(0), inp, p, y, info)
        assert_allclose(y, u if alarm == 0 else allocate_thrust(J, u, lam), atol=1e-12)
    # An uncertain estimate (σ = 0.5 against an estimated loss of 0.5) is shrunk towards
    # healthy: weight 1 − 0.5³/(0.5² + 0.5²) = 0.75, not 0.5.
    inp = np.concatenate([u, lam, np.zeros(4), [0, 0, 0.5, 0], [0, 0, 1, 0], [1.0]])
    k.output(0.0, np.zeros(0), inp, p, y, info)
    assert_allclose(y, allocate_thrust(J, u, [1, 1, 0.75, 1]), atol=1e-12)


def test_confident_effectiveness_limits():
    # A certain estimate is used as it is, an estimate lost in its spread hardly moves the
    # weight, no estimated loss is no loss; λ̂ outside [0, 1] is clipped first.
    assert confident_effectiveness(0.3, 0.0) == pytest.approx(0.3, abs=1e-15)
    assert confident_effectiveness(0.3, 10.0) == pytest.approx(1 - 0.7**3 / 100.49, rel=1e-12)
    assert confident_effectiveness(1.2, 0.1) == 1.0
    assert confident_effectiveness(-0.5, 0.0) == pytest.approx(0.0, abs=1e-15)
    # monotone in σ: more spread, weight nearer 1
    w = [confident_effectiveness(0.4, s) for s in (0.0, 0.1, 0.3, 1.0)]
    assert np.all(np.diff(w) > 0)


@pytest.mark.parametrize(("field", "value"), [("r", 0.0), ("tau_offset", -1.0), ("filter", 2),
                                              ("threshold", 0.0), ("arm_time", -1.0)])  # fmt: skip
def test_bad_settings_refused(field, value):
    with pytest.raises(ValueError, match=field):
        DiagnosisSettings(**{field: value})


def test_outputs_have_no_feedthrough():
    blk = fault_diagnosis(applied=True)
    assert not kernel_of(blk).feedthrough.any()
    assert blk.ninputs == 3 + 8 and blk.noutputs == 3 + 16
