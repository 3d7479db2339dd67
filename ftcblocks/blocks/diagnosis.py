"""Fault diagnosis from the learning observer's estimate d̂: estimation, detection, isolation.

The observer estimates the lumped disturbance d_l = J(Λ − I)u + JΔu + d (faults and the
external disturbance together).  This block reads d̂, the thrust u the observer was told
and, in a reconfigured loop, the thrust u' actually sent to the thrusters, and:

- **estimates** per-thruster effectiveness λ̂ = 1 + θ_λ by recursive least squares with
  random-walk forgetting (the Kalman-filter form of RLS with forgetting),

      y_k = d̂_k − G[J(u' − u)]_k = G[J diag(u')]_k θ_λ + c_k + noise,

  where c is an offset (the disturbance d and any bias, seen through the observer) that
  drifts as an integrated random walk (offset and slope), so a slowly varying d is tracked
  by c and never by θ_λ; G is the observer's own error dynamics (the sampled learning
  observer's d_l → d̂ map, run on the regressors: "filtered regressors"), so the lag and
  the 8 % DC bias of d̂ do not leak into λ̂.  Both sides of the regression are
  prewhitened by 1 − l₁ z⁻ᴺ (d̂'s noise recirculates through the learning law every Tᵢ =
  N samples; generalised least squares).  The covariance of each parameter is capped
  (bounded-covariance regularisation): where u does not excite a thruster its variance
  sits at the cap and the estimate stays put; ``lambda_std`` is the confidence measure
  (scaled up by the residual's recent level when the data contradict the model).  After
  the alarm the regression is the **change model**: θ_λ was θ_ref (the estimate at the
  change point t₀) before t₀ and is θ_λ since, so by G's linearity
  y − G[J diag(u') 1(t < t₀)] θ_ref = G[J diag(u') 1(t ≥ t₀)] θ_λ + c + noise, with the
  observer copies restarted at t₀ (those of the isolation window);
- **detects** a change with Page's one-sided CUSUM on the normalised innovation
  z_k = εᵀS⁻¹ε/3 (ε the prewhitened RLS innovation, S its predicted covariance):
  g_k = max(0, g_{k−1} + z_k − ν), alarm at g_k > H (latched).  H is set from a target
  false-alarm rate on fault-free runs (:func:`calibrate_threshold`);
- **isolates** the thruster(s) by hypothesis tests over the 4 single and 6 double faults:
  over the window from the CUSUM's change-point estimate (its last zero) to
  ``isolation_delay`` after the alarm, the data's change from its fitted value at the
  window's start (the nominal model as baseline: healthy thrusters have λ = 1, whatever
  the closed-loop bias of their θ̂_λ) is fitted under each hypothesis S by (δλ_S, Δu_S)
  and, in every hypothesis, one nuisance ramp per axis (the disturbance's slope); the
  best double replaces the best single only if its residual sum of squares is below
  ``double_ratio`` times the single's (the second thruster must explain at least half of
  what the first leaves);
- reports the **bias** Δû of the isolated thrusters from that fit;
- once the set is decided, **pins** the other thrusters' θ_λ at 0 (healthy by that
  decision; zero variance), so λ̂ of the isolated ones alone explain the change.

Identifiability (see the docs page): a constant bias present from the start and a constant
disturbance are the same signal (J has full row rank, so JΔu covers every d): a bias is
seen only as a change.  Δu on all four thrusters is not identifiable (J's null space
[1, 1, 1, 1]); on one, two or three thrusters it is (any three columns of J are
independent).  λ is identifiable when u varies; the controller's u = J⁺v is orthogonal to
[1, 1, 1, 1], which does not hide any single or double loss.

Every output is computed from the block's state (no direct feedthrough), so the block can
sit in the loop and drive the allocator (:func:`reconfiguring_allocator`), which weighs
each isolated thruster's λ̂ by its confidence (:func:`confident_effectiveness`).
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
from numpy.typing import ArrayLike
from scipy import stats as sps

from .._validation import as_positive_scalar, step_count
from ..kernels import OK, Kernel, Param, ParamLayout, inline_kernel, kernel, kernel_system
from ..signals import signal_names
from .actuators import static_timebase
from .observers import LearningObserverGains, learning_law_value
from .plant import DEFAULT_THRUSTER_MATRIX, validate_thruster_matrix

__all__ = [
    "DiagnosisSettings",
    "DIAGNOSIS_OUTPUTS",
    "cusum_step",
    "siegmund_arl",
    "calibrate_threshold",
    "garwood_upper",
    "fault_diagnosis",
    "reconfiguring_allocator",
    "allocate_thrust",
    "confident_effectiveness",
]

#: Output signal bases of the diagnosis block, in order (m-vectors except the first three).
DIAGNOSIS_OUTPUTS = (
    "residual",
    "cusum",
    "alarm",
    "isolated",
    "lambda_hat",
    "bias_hat",
    "lambda_std",
)


class DiagnosisSettings:
    """Tuning of :func:`fault_diagnosis` (each a block parameter ``diagnosis.<field>``).

    Parameters
    ----------
    q_lambda : float
        Random-walk intensity of θ_λ = λ − 1 [1/s]: the variance added per second.
    tau_offset : float
        Time constant τ of the offset tracker [s]: the offset's and its slope's random
        walks have intensities r/τ² and r/τ⁴ per second (an integrated random walk whose
        tracking bandwidth is about 1/τ whatever r is): d's variation slower than τ goes to
        the offset, a fault's step is seen in the innovation for about τ.
    r : float
        Variance of the (prewhitened) regression's noise per sample [(rad/s²)²] (d̂'s
        noise and what the model leaves out).  The default, 7e-5, is the variance the
        fault-free design runs of ``analysis/fdi_threshold.py`` show: with it the residual
        z has mean 0.97 there (with the earlier 5e-4, 0.137).
    p_lambda, p_offset, p_slope : float
        Caps of the variances (bounded covariance); ``p_lambda`` is also the variance
        θ_λ restarts from at an alarm (covariance resetting; its mean restarts from θ_ref,
        the estimate at the change point).
    drift : float
        CUSUM reference ν (subtracted from the normalised innovation, whose mean is 1
        when the model and ``r`` are right).  The default, 2.595, is Page's reference
        (μ₀ + μ₁)/2 for the smallest loss of interest: μ₀ = 0.975 the residual's mean
        without a fault, μ₁ = 4.215 its mean over ``tau_offset`` after a 30 % loss (40
        design runs of ``python analysis/fdi_threshold.py --design-runs 40 --runs 60
        --rate 0.01``, gyro-noise seeds 2·10⁶ and up).
    threshold : float
        CUSUM alarm threshold H (``inf``: never alarm, for calibration).  The default,
        11.54, is the value the same command gives for 0.01 false alarms per hour with that
        ν (60 fault-free runs of :func:`~ftcblocks.fault_cases.fdi_study_loop`, 20 s, gyro
        noise 5e-4 rad/s, seeds 10⁶ and up; largest peak 7.68, tail u₀ = 4.89,
        θ̂ = 1.38).
    arm_time : float
        The detector starts at this time [s] (the loop's start-up transient is left out).
    isolation_delay : float
        Time after the alarm at which the isolated set is decided [s].  The default, 0.4 s,
        is the time the paper's learning observer's step response (d_l → d̂, the gains of
        :class:`~ftcblocks.blocks.observers.LearningObserverGains`) takes to settle within 2 % of
        its final value: a step of a fault has then passed through d̂, and a longer window
        only adds the disturbance's variation, which the window's offset and ramp leave out
        (its curvature error grows as the window's length squared).
    double_ratio : float
        A double fault is chosen over the best single one only if its residual sum of squares
        is below ``double_ratio`` times the single's (in [0, 1]).
    filter : bool
        Pass the regressors through the observer's error dynamics (True in a loop; False
        when d_l itself is fed in).
    whiten : bool
        Prewhiten the regression (both sides through 1 − l₁ z⁻ᴺ, the learning law's own
        recursion d̂ = l₁ d̂(t − Tᵢ) + …, which makes d̂'s noise repeat itself every Tᵢ):
        generalised least squares, and a residual z that is white when the model holds.
    tau_confidence : float
        Time constant [s] of the residual's running mean, which scales the reported
        ``lambda_std`` when above its nominal 1 (a model the data contradict reports its
        estimate as uncertain as the residuals say).
    change_model : bool
        After the alarm, regress on the change model (True): the pre-change part of d̂ at
        θ_ref through the full regressors, the new θ_λ through the regressors restarted at
        the change point t₀, the estimate restarted from its value at t₀.  False gives
        the no-change regression θ_λ·G[J diag(u')] of the earlier code, which after a step
        of λ credits the observer's memory of the thrust before t₀ to the new θ_λ (and, in
        the whitened regression, the l₁-delayed half of each λ column too, for Tᵢ).
        Before the alarm both are the same.
    """

    FIELDS = (
        "q_lambda", "tau_offset", "r", "p_lambda", "p_offset", "p_slope",
        "drift", "threshold", "arm_time", "isolation_delay", "double_ratio", "filter",
        "whiten", "tau_confidence", "change_model",
    )  # fmt: skip

    def __init__(
        self,
        *,
        q_lambda: float = 1e-4,
        tau_offset: float = 0.3,
        r: float = 7e-5,
        p_lambda: float = 1.0,
        p_offset: float = 100.0,
        p_slope: float = 100.0,
        drift: float = 2.595,
        threshold: float = 11.54,
        arm_time: float = 1.5,
        isolation_delay: float = 0.4,
        double_ratio: float = 0.5,
        filter: bool = True,
        whiten: bool = True,
        tau_confidence: float = 1.0,
        change_model: bool = True,
    ):
        values = dict(
            q_lambda=q_lambda, tau_offset=tau_offset, r=r, p_lambda=p_lambda,
            p_offset=p_offset, p_slope=p_slope, drift=drift, threshold=threshold,
            arm_time=arm_time, isolation_delay=isolation_delay, double_ratio=double_ratio,
            filter=filter, whiten=whiten, tau_confidence=tau_confidence,
            change_model=change_model,
        )  # fmt: skip
        for key, val in values.items():
            _CHECKS[key](val, key)
            setattr(self, key, float(val))

    def params(self, prefix: str) -> dict:
        """Parameter dict, keys ``prefix + '.' + field``.

        Parameters
        ----------
        prefix : str
            The block's name.
        """
        return {f"{prefix}.{k}": getattr(self, k) for k in self.FIELDS}


def _nonneg(value, key):
    v = float(np.asarray(value, float).reshape(-1)[0]) if np.size(value) == 1 else np.nan
    if not (v >= 0):
        raise ValueError(f"{key} must be a number >= 0; got {value!r}")
    return v


def _pos(value, key):
    v = _nonneg(value, key)
    if not (v > 0 and math.isfinite(v)):
        raise ValueError(f"{key} must be a finite number > 0; got {value!r}")
    return v


def _finite_nonneg(value, key):
    v = _nonneg(value, key)
    if not math.isfinite(v):
        raise ValueError(f"{key} must be finite and >= 0; got {value!r}")
    return v


def _flag(value, key):
    v = np.asarray(value, float)
    if v.size != 1 or float(v.reshape(-1)[0]) not in (0.0, 1.0):
        raise ValueError(f"{key} must be 0 or 1 (False/True); got {value!r}")
    return float(v.reshape(-1)[0])


def _fraction(value, key):
    v = _finite_nonneg(value, key)
    if v > 1:
        raise ValueError(f"{key} must lie in [0, 1]; got {value!r}")
    return v


def _threshold(value, key):
    v = _nonneg(value, key)
    if v <= 0:
        raise ValueError(f"{key} must be > 0 (inf: never alarm); got {value!r}")
    return v


_CHECKS = dict(
    q_lambda=_finite_nonneg, tau_offset=_pos, r=_pos,
    p_lambda=_pos, p_offset=_pos, p_slope=_pos, drift=_finite_nonneg, threshold=_threshold,
    arm_time=_finite_nonneg, isolation_delay=_finite_nonneg, double_ratio=_fraction,
    filter=_flag, whiten=_flag, tau_confidence=_pos,
    change_model=_flag,
)  # fmt: skip


# --- the equations, once (compiled) ----------------------------------------------------------


@inline_kernel
def cusum_step(g, x, drift):
    """Page's one-sided CUSUM: max(0, g + x − ν).

    Parameters
    ----------
    g : float
        Statistic after the previous sample.
    x : float
        New observation.
    drift : float
        Reference value ν.
    """
    return max(0.0, g + x - drift)


def siegmund_arl(mean: float, drift: float, threshold: float) -> float:
    """Siegmund's approximation of a one-sided CUSUM's average run length.

    For i.i.d. N(μ, 1) observations, g_k = max(0, g_{k−1} + x_k − ν), alarm at g_k > H:
    ARL ≈ (e^{−2Δb} + 2Δb − 1)/(2Δ²) with Δ = μ − ν and b = H + 1.166 (b² when Δ = 0)
    (Siegmund 1985; Basseville & Nikiforov 1993, section 5.2).

    Parameters
    ----------
    mean : float
        Mean μ of the observations (variance 1).
    drift : float
        Reference ν.
    threshold : float
        Threshold H > 0.
    """
    delta = float(mean) - float(drift)
    b = float(threshold) + 1.166
    if abs(delta) < 1e-12:
        return b * b
    return (math.exp(-2 * delta * b) + 2 * delta * b - 1) / (2 * delta * delta)


def garwood_upper(k: int, exposure: float, *, confidence: float = 0.95) -> float:
    """One-sided upper confidence bound of a Poisson rate from k events in ``exposure``.

    Garwood's exact bound χ²_{2(k+1)}(confidence)/2 / exposure (Garwood 1936).

    Parameters
    ----------
    k : int
        Events counted (>= 0).
    exposure : float
        Exposure (e.g. hours of flight), > 0.
    confidence : float, optional
        One-sided level in (0, 1).
    """
    if int(k) != k or k < 0:
        raise ValueError(f"k must be a whole number >= 0; got {k!r}")
    if not exposure > 0:
        raise ValueError(f"exposure must be > 0; got {exposure!r}")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must lie in (0, 1); got {confidence!r}")
    return float(sps.chi2.ppf(confidence, 2 * (int(k) + 1)) / 2 / exposure)


def calibrate_threshold(
    peaks: ArrayLike, duration: float, rate: float, *, tail_quantile: float = 0.5
) -> dict:
    """The CUSUM threshold H giving a target false-alarm rate, from fault-free runs.

    Each fault-free run (threshold ``inf``) gives its largest statistic over the armed
    time.  Above the ``tail_quantile`` of those peaks, a CUSUM's exceedance is
    exponential (the run length grows as e^{θH}); the exceedances' maximum-likelihood
    θ̂ = 1/mean(peak − u₀) gives P(peak > H) = p₀ e^{−θ̂(H − u₀)} (peaks over threshold,
    Davison & Smith 1990), and H solves P(peak > H)/duration = rate.

    Parameters
    ----------
    peaks : array_like
        Peak statistic per run.
    duration : float
        Armed duration of one run [h].
    rate : float
        Target false alarms per hour.
    tail_quantile : float, optional
        Quantile u₀ of the peaks above which the tail is fitted.

    Returns
    -------
    dict
        ``threshold``, ``u0``, ``theta``, ``p0``, ``n_runs``, ``max_peak``.
    """
    peaks = np.asarray(peaks, dtype=float)
    if peaks.ndim != 1 or peaks.size < 20 or not np.all(np.isfinite(peaks)):
        raise ValueError("peaks must be >= 20 finite values (one per fault-free run)")
    if not (duration > 0 and rate > 0):
        raise ValueError(f"duration and rate must be > 0; got {duration!r}, {rate!r}")
    u0 = float(np.quantile(peaks, tail_quantile))
    exc = peaks[peaks > u0] - u0
    if exc.size < 5:
        raise ValueError("too few peaks above the tail quantile to fit the tail")
    theta = 1.0 / float(exc.mean())
    p0 = exc.size / peaks.size
    h = u0 + math.log(p0 / (rate * duration)) / theta
    return {"threshold": max(h, u0), "u0": u0, "theta": theta, "p0": p0,
            "n_runs": int(peaks.size), "max_peak": float(peaks.max())}  # fmt: skip


# Parameter vector: the settings (FIELDS order), observer gains q, l1, l2, l3 (3 each),
# then the constants h, N, m, applied (whether u' is an input), then the nominal J (3m).
_S = {k: i for i, k in enumerate(DiagnosisSettings.FIELDS)}
_NS = len(DiagnosisSettings.FIELDS)
_G0 = _NS  # observer gains
_C0 = _NS + 12  # constants
_J0 = _C0 + 4
_Q_LAM, _TAU, _R = _S["q_lambda"], _S["tau_offset"], _S["r"]
_P_LAM, _P_OFF, _P_SLO = _S["p_lambda"], _S["p_offset"], _S["p_slope"]
_FILT, _WHITEN, _TAU_CONF = _S["filter"], _S["whiten"], _S["tau_confidence"]
_CHANGE = _S["change_model"]
_DRIFT, _THR, _ARM, _ISO_DELAY, _RATIO = (
    _S["drift"], _S["threshold"], _S["arm_time"], _S["isolation_delay"], _S["double_ratio"]
)  # fmt: skip


@inline_kernel
def _filter_value(x, base, ring, n_delay, i, p):
    """The observer copy's output (its d̂) for one filter from its state at ``base``."""
    e = x[base]
    dh_old = x[base + 1 + ring]
    e_old = x[base + 1 + n_delay + ring]
    return learning_law_value(dh_old, e, e_old, p[_G0 + 3 + i], p[_G0 + 6 + i], p[_G0 + 9 + i])


@inline_kernel
def _layout(m, n_delay, applied):
    """Offsets of the state: counter, regressor filters, θ, P − diag(caps), θ_ref, the
    window's sums (A, b, rr), the window's step and thrust filters (restarted with it), the
    step filters from t = 0, then the scalars, isolated (m), Δû (m), fitted y (3), the
    whitening's history of y, s, φ_λ (3 × (m + 2) × N), the residual's level (1) and the
    history of the restarted λ regressors φ_r (3 × m × N)."""
    nfilt = 3 * m * (2 if applied else 1)
    stride = 1 + 2 * n_delay
    th = 1 + nfilt * stride
    npar = m + 6
    P = th + npar
    ref = P + npar * npar
    win = ref + npar
    nw = 2 * m + 3
    stepf = win + nw * nw + nw + 1
    step0 = stepf + (3 + 3 * m) * stride
    sc = step0 + 3 * stride
    return nfilt, stride, th, npar, P, ref, win, stepf, step0, sc


# Scalar slots: g, alarm, t_alarm, decided, residual, window start; isolated (m), Δû (m),
# then the model's fitted value of y at the window's start (3).
_G, _ALARM, _TALARM, _DECIDED, _RES, _T0, _ISO = 0, 1, 2, 3, 4, 5, 6


@inline_kernel
def _tail(sc, m, n_delay):
    """Offsets of the state after the scalars at ``sc``: the whitening's history of y, s,
    φ_λ (3 × (m + 2) × N), the residual's level (1), the restarted λ regressors' history
    φ_r (3 × m × N), and the end of the state."""
    wbuf = sc + _ISO + 2 * m + 3
    zslot = wbuf + 3 * (m + 2) * n_delay
    rbuf = zslot + 1
    return wbuf, zslot, rbuf, rbuf + 3 * m * n_delay


def _nstates(m: int, n_delay: int, applied: bool) -> int:
    sc = _layout.py_func(m, n_delay, applied)[-1]
    return _tail.py_func(sc, m, n_delay)[-1]


@inline_kernel
def _solve_small(A, b, n):
    """Solve A x = b in place (Gaussian elimination with partial pivoting, n × n in the
    leading block of A); returns False when A is singular to working precision."""
    scale = 0.0
    for r in range(n):
        for c in range(n):
            scale = max(scale, abs(A[r, c]))
    for c in range(n):
        piv = c
        best = abs(A[c, c])
        for r in range(c + 1, n):
            if abs(A[r, c]) > best:
                best, piv = abs(A[r, c]), r
        if best <= 1e-13 * scale or best == 0.0:
            return False
        if piv != c:
            for k in range(n):
                A[c, k], A[piv, k] = A[piv, k], A[c, k]
            b[c], b[piv] = b[piv], b[c]
        for r in range(c + 1, n):
            f = A[r, c] / A[c, c]
            for k in range(c, n):
                A[r, k] -= f * A[c, k]
            b[r] -= f * b[c]
    for c in range(n - 1, -1, -1):
        acc = b[c]
        for k in range(c + 1, n):
            acc -= A[c, k] * b[k]
        b[c] = acc / A[c, c]
    return True


@inline_kernel
def _hypothesis_rss(x, win, m, cols, nc, beta):
    """Residual sum of squares of the window's change fitted by the thrusters cols[:nc]
    (each with its δλ and Δu) and the nuisance ramps (the error of the pre-change slope, one
    per axis, in every hypothesis); beta gets (δλ_j, Δu_j) pairs first.  inf if not
    identifiable."""
    nw = 2 * m + 3
    k = 2 * nc + 3
    A = np.empty((k, k))
    rhs = np.empty(k)
    idx = np.empty(k, np.int64)
    for a in range(nc):
        idx[2 * a] = cols[a]
        idx[2 * a + 1] = m + cols[a]
    for i in range(3):
        idx[2 * nc + i] = 2 * m + i
    for a in range(k):
        rhs[a] = x[win + nw * nw + idx[a]]
        for c in range(k):
            A[a, c] = x[win + idx[a] * nw + idx[c]]
    for a in range(k):
        beta[a] = rhs[a]
    if not _solve_small(A, beta, k):
        return np.inf
    fit = 0.0
    for a in range(k):
        fit += beta[a] * rhs[a]
    # rr − fit cancels: below its rounding level (relative to rr) the fit is exact, and a
    # double must not win on rounding noise.
    rr = x[win + nw * nw + nw]
    rss = rr - fit
    return rss if rss > 1e-9 * rr else 0.0


@inline_kernel
def _isolate(x, m, win, ratio, iso, bias):
    """The single or double fault that best explains the window's change: 0/1 flags, Δû."""
    cols = np.empty(2, np.int64)
    beta = np.empty(7)
    best1, j1, b1 = np.inf, -1, 0.0
    for j in range(m):
        cols[0] = j
        s = _hypothesis_rss(x, win, m, cols, 1, beta)
        if s < best1:
            best1, j1, b1 = s, j, beta[1]
    best2, a2, b2, ba, bb = np.inf, -1, -1, 0.0, 0.0
    for a in range(m):
        for b in range(a + 1, m):
            cols[0], cols[1] = a, b
            s = _hypothesis_rss(x, win, m, cols, 2, beta)
            if s < best2:
                best2, a2, b2, ba, bb = s, a, b, beta[1], beta[3]
    for j in range(m):
        iso[j] = 0.0
        bias[j] = 0.0
    if a2 >= 0 and best2 < ratio * best1:
        iso[a2], iso[b2] = 1.0, 1.0
        bias[a2], bias[b2] = ba, bb
    elif j1 >= 0:
        iso[j1] = 1.0
        bias[j1] = b1


@kernel
def diagnosis_output(t, x, u, p, y, info):
    """Diagnosis kernel: y = (residual, cusum, alarm, isolated, λ̂, Δû, std λ̂), from x only."""
    n_delay, m, applied = int(p[_C0 + 1]), int(p[_C0 + 2]), p[_C0 + 3] != 0.0
    nfilt, stride, th, npar, P0, ref, win, stepf, step0, sc = _layout(m, n_delay, applied)
    # λ̂'s spread scaled by the residual's recent level when above its nominal 1.
    level = max(1.0, x[_tail(sc, m, n_delay)[1]])
    y[0] = x[sc + _RES]
    y[1] = x[sc + _G]
    y[2] = x[sc + _ALARM]
    for j in range(m):
        y[3 + j] = x[sc + _ISO + j]
        y[3 + m + j] = 1.0 + x[th + j]
        y[3 + 2 * m + j] = x[sc + _ISO + m + j]
        y[3 + 3 * m + j] = math.sqrt(max(x[P0 + j * npar + j] + p[_P_LAM], 0.0) * level)
    return OK


@inline_kernel
def _filter_step(x, xn, base, ring, n_delay, i, p, w, h, filt):
    """One step of an observer copy fed with w: its output now (w itself if not filt)."""
    if not filt:
        return w
    val = _filter_value(x, base, ring, n_delay, i, p)
    e = x[base]
    xn[base] = e + h * (w - val - p[_G0 + i] * e)
    xn[base + 1 + ring] = val
    xn[base + 1 + n_delay + ring] = e
    return val


@kernel
def diagnosis_update(t, x, u, p, xn, info):
    """Diagnosis kernel: filtered regressors, RLS (Kalman form), CUSUM, isolation."""
    h, n_delay, m, applied = p[_C0], int(p[_C0 + 1]), int(p[_C0 + 2]), p[_C0 + 3] != 0.0
    nfilt, stride, th, npar, P0, ref, win, stepf, step0, sc = _layout(m, n_delay, applied)
    # y, s, φ_λ of the last Tᵢ; the residual's level; φ_r of the last Tᵢ
    wbuf, zslot, rbuf, _end = _tail(sc, m, n_delay)
    J = p[_J0 : _J0 + 3 * m].reshape(3, m)
    filt = p[_FILT] != 0.0
    k = int(x[0])
    ring = k % n_delay
    for a in range(xn.size):
        xn[a] = x[a]
    xn[0] = k + 1.0
    # Regressors: each (signal, axis, thruster) through a copy of the observer's error
    # dynamics, so that they see the lag and DC gain d_l sees on its way to d̂.
    # The offset c is in d_l's units (c = d + JΔu): its regressor is the observer copy's
    # response to a unit step at t = 0 (d̂ starts from zero while d_l does not).
    phi = np.zeros((3, npar))
    yv = np.empty(3)
    for i in range(3):
        yv[i] = u[i]
        phi[i, m + i] = _filter_step(x, xn, step0 + i * stride, ring, n_delay, i, p, 1.0, h,
                                     filt)  # fmt: skip
    nsig = 2 if applied else 1
    for s in range(nsig):
        for i in range(3):
            for j in range(m):
                ua = u[3 + m + j] if applied else u[3 + j]
                w = ua if s == 0 else ua - u[3 + j]
                base = 1 + ((s * 3 + i) * m + j) * stride
                val = _filter_step(x, xn, base, ring, n_delay, i, p, w, h, filt)
                if s == 0:
                    phi[i, j] = J[i, j] * val
                else:
                    yv[i] -= J[i, j] * val
    # Predict: the offset integrates its slope; random-walk variances added, then capped.
    # The state holds P − diag(caps), so that a zero initial state starts P at its caps.
    cap = np.empty(npar)
    for a in range(npar):
        cap[a] = p[_P_LAM] if a < m else (p[_P_OFF] if a < m + 3 else p[_P_SLO])
    theta = np.empty(npar)
    P = np.empty((npar, npar))
    for a in range(npar):
        theta[a] = x[th + a]
        for b in range(npar):
            P[a, b] = x[P0 + a * npar + b]
        P[a, a] += cap[a]
    for i in range(3):
        theta[m + i] += h * theta[m + 3 + i]
        for b in range(npar):
            P[m + i, b] += h * P[m + 3 + i, b]
        for a in range(npar):
            P[a, m + i] += h * P[a, m + 3 + i]
    q_off = p[_R] / p[_TAU] ** 2
    q_slo = q_off / p[_TAU] ** 2
    # Once the isolated set is decided, the other thrusters are healthy by that decision:
    # their θ_λ stays pinned at 0 (zero variance), so that the closed loop's correlation of
    # u with d no longer moves their λ̂ and the isolated ones' λ̂ alone explain the change.
    pinned = x[sc + _DECIDED] != 0.0
    for a in range(npar):
        if a < m and pinned and x[sc + _ISO + a] == 0.0:
            continue
        P[a, a] += h * (p[_Q_LAM] if a < m else (q_off if a < m + 3 else q_slo))
    for a in range(npar):
        if P[a, a] > cap[a]:
            f = math.sqrt(cap[a] / P[a, a])
            for b in range(npar):
                P[a, b] *= f
                P[b, a] *= f
    # Change window (since the CUSUM's last zero): the data minus its fitted value at the
    # window's start, against each thruster's δλ and bias regressors (the bias through the
    # observer copy's step response, restarted at the window's start) and one ramp per
    # axis (the disturbance's slope).  The baseline is the nominal model, every λ = 1, not
    # the estimate θ̂_λ: healthy thrusters are nominal, and θ̂_λ's closed-loop bias times
    # u's variation over the window would otherwise be explained by a second thruster.
    nw = 2 * m + 3
    sfac = np.empty(3)
    for i in range(3):
        sfac[i] = _filter_step(x, xn, stepf + i * stride, ring, n_delay, i, p, 1.0, h, filt)
    # The δλ regressors of the window: the observer copies restarted with it, fed the thrust
    # from the window's start only (a loss from t₀ is δλ·G[u 1(t ≥ t₀)], not δλ·G[u]: the
    # difference, G's memory of the thrust before t₀, would be fitted by the column of J
    # nearest to −J_j).
    ufac = np.empty((3, m))
    for i in range(3):
        for j in range(m):
            ua = u[3 + m + j] if applied else u[3 + j]
            ufac[i, j] = _filter_step(x, xn, stepf + (3 + i * m + j) * stride, ring, n_delay,
                                      i, p, ua, h, filt)  # fmt: skip
    g = x[sc + _G]
    alarm = x[sc + _ALARM] != 0.0
    decided = x[sc + _DECIDED] != 0.0
    if not decided:
        psi = np.zeros((3, nw))
        res = np.empty(3)
        for i in range(3):
            pred = x[sc + _ISO + 2 * m + i]
            for j in range(m):
                psi[i, j] = J[i, j] * ufac[i, j]
                psi[i, m + j] = J[i, j] * sfac[i]
            psi[i, 2 * m + i] = phi[i, m + i] * (t - x[sc + _T0])
            res[i] = yv[i] - pred
        for a in range(nw):
            acc = 0.0
            for i in range(3):
                acc += psi[i, a] * res[i]
            xn[win + nw * nw + a] += acc
            for c in range(nw):
                acc = 0.0
                for i in range(3):
                    acc += psi[i, a] * psi[i, c]
                xn[win + a * nw + c] += acc
        xn[win + nw * nw + nw] += res[0] ** 2 + res[1] ** 2 + res[2] ** 2
    # Update, on the prewhitened regression (generalised least squares): d̂'s noise
    # recirculates through the learning law d̂ = l₁ d̂(t − Tᵢ) + …, so the regression's noise
    # repeats itself every Tᵢ (lag-N correlation about l₁) and a white-noise filter would
    # count each noise burst N, 2N, … samples later again, as a persisting change and as
    # information about λ.  Both sides pass through 1 − l₁ z⁻ᴺ: the λ columns exactly (θ_λ
    # is constant over Tᵢ), the offset's as s − l₁ s(t − Tᵢ) and, since c(t − Tᵢ) =
    # c − NT·ċ, the slope's as l₁ N h s(t − Tᵢ).
    # After the alarm, the change model.  θ_λ was θ_ref (the estimate at the change point t₀,
    # the window's start) up to t₀ and is θ since; G being linear, the λ part of d̂ is then
    # G[J diag(u)]θ_ref + G[J diag(u) 1(t ≥ t₀)](θ − θ_ref), so the regression becomes
    # y − (φ − φ_r)θ_ref = φ_r θ + s c + v with φ_r the window's restarted regressors (zero
    # before t₀).  The no-change model θ·G[J diag(u)] would give d̂ the observer's memory of
    # the thrust before t₀ at the new θ, and in the whitened regression a step of θ would
    # leave the λ columns' l₁-delayed part at the old θ for Tᵢ: both are exact here.
    changed = alarm and p[_CHANGE] != 0.0
    yw = yv.copy()
    phw = phi.copy()
    phr = np.empty((3, m))
    for i in range(3):
        for j in range(m):
            phr[i, j] = J[i, j] * ufac[i, j]
            if changed:
                yw[i] -= (phi[i, j] - phr[i, j]) * x[ref + j]
                phw[i, j] = phr[i, j]
    if p[_WHITEN] != 0.0:
        for i in range(3):
            a1 = p[_G0 + 3 + i]
            slot = wbuf + (i * (m + 2)) * n_delay + ring
            y_old = x[slot]
            xn[slot] = yv[i]
            slot += n_delay
            s_old = x[slot]
            phw[i, m + i] -= a1 * s_old
            phw[i, m + 3 + i] = a1 * n_delay * h * s_old
            xn[slot] = phi[i, m + i]
            for j in range(m):
                slot += n_delay
                ph_old = x[slot]
                xn[slot] = phi[i, j]
                rslot = rbuf + (i * m + j) * n_delay + ring
                phr_old = x[rslot]
                xn[rslot] = phr[i, j]
                if changed:
                    y_old -= (ph_old - phr_old) * x[ref + j]
                    phw[i, j] -= a1 * phr_old
                else:
                    phw[i, j] -= a1 * ph_old
            yw[i] -= a1 * y_old
    PhT = P @ phw.T
    S = phw @ PhT
    for i in range(3):
        S[i, i] += p[_R]
    Si = np.linalg.inv(S)
    eps = yw - phw @ theta
    z = (eps @ (Si @ eps)) / 3.0
    # The residual's level (mean 1 when the model holds): it scales the reported spread of
    # λ̂, so that a model the data contradict (a fault that comes and goes, a wrong set)
    # reports the estimate as uncertain as its residuals say (the least-squares s²).
    xn[zslot] = x[zslot] + min(h / p[_TAU_CONF], 1.0) * (z - x[zslot])
    K = PhT @ Si
    theta += K @ eps
    P -= K @ PhT.T
    for a in range(npar):
        for b in range(a + 1, npar):
            v = 0.5 * (P[a, b] + P[b, a])
            P[a, b] = v
            P[b, a] = v
    # Detection (Page's CUSUM, latched).
    restart = False
    if not alarm:
        g = 0.0 if t < p[_ARM] else cusum_step(g, z, p[_DRIFT])
        if g == 0.0:
            restart = True
        elif g > p[_THR]:
            alarm = True
            xn[sc + _ALARM] = 1.0
            xn[sc + _TALARM] = t
            # The change model from now on (see above), started from the estimate at the
            # change point t₀ (the data since t₀ were fitted by the no-change model: the
            # offset took part of the change), with θ_λ's covariance reset (covariance
            # resetting): θ_λ may move again.
            if p[_CHANGE] != 0.0:
                for a in range(m):
                    theta[a] = x[ref + a]
                for i in range(3):
                    theta[m + 3 + i] = x[ref + m + 3 + i]
                    theta[m + i] = x[ref + m + i] + (t - x[sc + _T0]) * x[ref + m + 3 + i]
            for a in range(m):
                for b in range(npar):
                    P[a, b] = 0.0
                    P[b, a] = 0.0
                P[a, a] = p[_P_LAM]
    xn[sc + _G] = g
    xn[sc + _RES] = z
    for a in range(npar):
        xn[th + a] = theta[a]
        if restart:
            xn[ref + a] = theta[a]
        for b in range(npar):
            xn[P0 + a * npar + b] = P[a, b] - (cap[a] if a == b else 0.0)
    if restart:
        for a in range(win, step0):
            xn[a] = 0.0
        for a in range(rbuf, rbuf + 3 * m * n_delay):
            xn[a] = 0.0  # φ_r is zero before the window's start
        # The window's observer copies restart fed this sample's input: y up to now showed
        # no change and G delays by one sample, so a change seen from the next sample on
        # is a change of d_l from this one (their state after one step from zero).
        for i in range(3):
            xn[stepf + i * stride] = h
            for j in range(m):
                ua = u[3 + m + j] if applied else u[3 + j]
                xn[stepf + (3 + i * m + j) * stride] = h * ua
        xn[sc + _T0] = t  # the window's start
        for i in range(3):
            fitted = phi[i, m + i] * theta[m + i]
            for j in range(m):
                fitted += phi[i, j] * theta[j]
            xn[sc + _ISO + 2 * m + i] = fitted
    if alarm and not decided and t >= xn[sc + _TALARM] + p[_ISO_DELAY]:
        iso = np.empty(m)
        bias = np.empty(m)
        _isolate(xn, m, win, p[_RATIO], iso, bias)
        for j in range(m):
            xn[sc + _ISO + j] = iso[j]
            xn[sc + _ISO + m + j] = bias[j]
            if iso[j] == 0.0:
                xn[th + j] = 0.0
                for b in range(npar):
                    xn[P0 + j * npar + b] = 0.0
                    xn[P0 + b * npar + j] = 0.0
                xn[P0 + j * npar + j] = -cap[j]
        xn[sc + _DECIDED] = 1.0
    return OK


def fault_diagnosis(
    settings: DiagnosisSettings | None = None,
    *,
    observer_gains: LearningObserverGains | None = None,
    J: ArrayLike | None = None,
    h: float = 1e-3,
    applied: bool = False,
    applied_signal: str = "u_alloc",
    name: str = "diagnosis",
) -> ct.NonlinearIOSystem:
    """The fault diagnosis block (sampled): λ̂, Δû, residual, CUSUM alarm, isolated set.

    Parameters
    ----------
    settings : DiagnosisSettings, optional
        Tuning (defaults if omitted); parameters ``name + '.' + field``.
    observer_gains : LearningObserverGains, optional
        Gains of the observer whose d̂ is read, for the block used alone (in a loop the
        observer's ``observer.q``, ``.l1``, ``.l2``, ``.l3`` are read); the paper's ILO if
        omitted.
    J : array_like, shape (3, m), optional
        Nominal thruster matrix for the block used alone (in a loop ``model.J``, falling
        back to ``plant.J``).
    h : float, optional
        Sample time [s]; the observer's Tᵢ must be a whole multiple of it.
    applied : bool, optional
        Also read the thrust actually sent to the thrusters, ``applied_signal`` (a
        reconfigured loop, where the observer reads the controller's ``u``).
    applied_signal : str, optional
        Base name of that signal.
    name : str, optional
        Block name.

    Returns
    -------
    KernelBlock
        Inputs ``dhat[0..2]``, ``u[0..m-1]`` (and ``applied_signal[0..m-1]``); outputs
        :data:`DIAGNOSIS_OUTPUTS` (``residual``, ``cusum``, ``alarm`` scalars; ``isolated``,
        ``lambda_hat``, ``bias_hat``, ``lambda_std`` m-vectors), all from the state.
        Its state starts at zero (λ̂ = 1, every variance at its cap).
    """
    settings = DiagnosisSettings() if settings is None else settings
    gains = LearningObserverGains() if observer_gains is None else observer_gains
    J = validate_thruster_matrix(DEFAULT_THRUSTER_MATRIX if J is None else J)
    m = J.shape[1]
    h = as_positive_scalar(h, "h")
    N = step_count(gains.delay, h, "the observer's learning interval T_i")
    entries = [Param(f"{name}.{k}", (), check=_CHECKS[k]) for k in DiagnosisSettings.FIELDS]
    entries += [
        Param("observer.q", (3,), default=gains.q),
        Param("observer.l1", (3,), default=gains.l1),
        Param("observer.l2", (3,), default=gains.l2),
        Param("observer.l3", (3,), default=gains.l3),
        Param("h", (), constant=h),
        Param("delay_steps", (), constant=float(N)),
        Param("thrusters", (), constant=float(m)),
        Param("applied", (), constant=float(bool(applied))),
        Param("model.J", (3, m), fallback="plant.J", check=_check_J, default=J),
    ]
    ny = 3 + 4 * m
    nu = 3 + m * (2 if applied else 1)
    nx = _nstates(m, N, applied)
    kern = Kernel(name, nx, nu, ny, ParamLayout(entries), diagnosis_output,
                  update=diagnosis_update, feedthrough=np.zeros((ny, nu), bool))  # fmt: skip
    inputs = signal_names("dhat", 3) + signal_names("u", m)
    if applied:
        inputs += signal_names(applied_signal, m)
    outputs = ["residual", "cusum", "alarm"]
    for base in DIAGNOSIS_OUTPUTS[3:]:
        outputs += signal_names(base, m)
    return kernel_system(kern, inputs=inputs, outputs=outputs, params=settings.params(name),
                         dt=h)  # fmt: skip


def _check_J(value, key):
    return validate_thruster_matrix(value, name=key)


# --- reconfiguration --------------------------------------------------------------------------


@inline_kernel
def _allocate(J, v, lam, bias, out, m):
    """u' = D Bᵀ(B D Bᵀ)⁻¹(v − JΔû), B = J Λ̃: J Λ̃ u' = v − JΔû.  D = I (the least command)
    when the thrusters with λ̃ = 1 span the torques, else D = Λ̃² (Σ u'²/λ̃² least)."""
    H = np.zeros((3, 3))
    for j in range(m):
        if lam[j] >= 1.0:
            for i in range(3):
                for c in range(3):
                    H[i, c] += J[i, j] * J[c, j]
    tr = H[0, 0] + H[1, 1] + H[2, 2]
    det = (H[0, 0] * (H[1, 1] * H[2, 2] - H[1, 2] * H[2, 1])
           - H[0, 1] * (H[1, 0] * H[2, 2] - H[1, 2] * H[2, 0])
           + H[0, 2] * (H[1, 0] * H[2, 1] - H[1, 1] * H[2, 0]))  # fmt: skip
    least = tr > 0.0 and det > 1e-9 * tr**3
    M = np.zeros((3, 3))
    r = np.empty(3)
    for i in range(3):
        acc = v[i]
        for j in range(m):
            acc -= J[i, j] * bias[j]
        r[i] = acc
        for c in range(3):
            s = 0.0
            for j in range(m):
                s += J[i, j] * lam[j] ** (2 if least else 4) * J[c, j]
            M[i, c] = s
    tr = M[0, 0] + M[1, 1] + M[2, 2]
    for i in range(3):
        M[i, i] += 1e-9 * tr  # two lost thrusters leave rank 2: least-squares allocation
    _solve_small(M, r, 3)
    for j in range(m):
        s = 0.0
        for i in range(3):
            s += J[i, j] * r[i]
        out[j] = lam[j] ** (1 if least else 3) * s


@inline_kernel
def confident_effectiveness(lam, std):
    """The allocation weight of an estimate λ̂ with spread σ: shrunk towards the nominal 1.

    λ̃ = 1 − w(1 − λ̂) with w = e²/(e² + σ²), e = 1 − λ̂ (λ̂ clipped to [0, 1]): the
    minimum-mean-square-error linear shrinkage of the estimated loss e towards none when the
    loss's size is taken as e itself.  A loss estimated many σ from zero is used as it is; one
    within its own spread (a fault that comes and goes, whose residuals inflate σ) moves the
    weight little.

    Parameters
    ----------
    lam : float
        The estimate λ̂.
    std : float
        Its standard deviation σ (>= 0).
    """
    e = 1.0 - min(max(lam, 0.0), 1.0)
    if e == 0.0:
        return 1.0
    return 1.0 - e * e * e / (e * e + std * std)


@kernel
def allocator_output(t, x, u, p, y, info):
    """Allocator kernel: u' from u = (u, λ̂, Δû, σ(λ̂), isolated, alarm) (see
    :func:`allocate_thrust`; the isolated thrusters' weights from
    :func:`confident_effectiveness`)."""
    m = (u.size - 1) // 5
    J = p[0 : 3 * m].reshape(3, m)
    if u[5 * m] == 0.0:
        for j in range(m):
            y[j] = u[j]
        return OK
    lam = np.empty(m)
    bias = np.empty(m)
    for j in range(m):
        iso = u[4 * m + j] != 0.0
        lam[j] = confident_effectiveness(u[m + j], u[3 * m + j]) if iso else 1.0
        bias[j] = u[2 * m + j] if iso else 0.0
    v = np.zeros(3)
    for i in range(3):
        for j in range(m):
            v[i] += J[i, j] * u[j]
    _allocate(J, v, lam, bias, y, m)
    return OK


def allocate_thrust(J: ArrayLike, u: ArrayLike, effectiveness: ArrayLike,
                    bias: ArrayLike | None = None) -> np.ndarray:  # fmt: skip
    """The reconfigured thrust for one command (numpy wrapper of the allocator's kernel).

    The virtual command v = J u of the controller is delivered by the estimated thrusters,
    J Λ̃ u' = J u − J Δû.  When the thrusters with λ̃ = 1 alone span the torques (one
    weakened thruster of the paper's four), u' is the least command, minimising Σ u'ⱼ²: a
    lost thruster gets none, a weakened one keeps as much of its share as costs less
    command than moving it, and whatever λ̃ is its command is at most the norm of the
    healthy thrusters' own solution (which is feasible), so a wrong λ̃ cannot ask it for
    1/λ̃ times its share.  Otherwise (a weakened pair: a direction only they can produce) u'
    minimises Σ u'ⱼ²/λ̃ⱼ², which gives the weakened thrusters no more than that direction
    needs.

    Parameters
    ----------
    J : array_like, shape (3, m)
        Nominal thruster matrix.
    u : array_like, shape (m,)
        The controller's command.
    effectiveness : array_like, shape (m,)
        λ̃ (clipped to [0, 1]).
    bias : array_like, shape (m,), optional
        Δû to compensate (zero if omitted).
    """
    J = validate_thruster_matrix(J)
    m = J.shape[1]
    u = np.asarray(u, float).reshape(m)
    lam = np.clip(np.asarray(effectiveness, float).reshape(m), 0.0, 1.0)
    bias = np.zeros(m) if bias is None else np.asarray(bias, float).reshape(m)
    out = np.empty(m)
    _allocate(np.ascontiguousarray(J), J @ u, lam, bias, out, m)
    return out


def reconfiguring_allocator(
    *,
    J: ArrayLike | None = None,
    signal: str = "u",
    output: str = "u_alloc",
    name: str = "allocator",
) -> ct.NonlinearIOSystem:
    """Active reconfiguration: allocate the controller's command through J Λ̂ on an alarm.

    The controller's u = J⁺v gives back its virtual command v = J u (J J⁺ = I).  While the
    diagnosis's ``alarm`` is off, u' = u; once on, u' = :func:`allocate_thrust` with Δû of
    the isolated thrusters and their λ̂ weighed by its confidence
    (:func:`confident_effectiveness` of ``lambda_hat`` and ``lambda_std``; the others taken
    healthy).

    Parameters
    ----------
    J : array_like, shape (3, m), optional
        Nominal thruster matrix for the block used alone (in a loop ``model.J``, falling
        back to ``plant.J``).
    signal, output : str, optional
        Base names of the command read and of the thrust written.
    name : str, optional
        Block name.

    Returns
    -------
    KernelBlock
        Static; inputs ``signal[0..m-1]``, ``lambda_hat``, ``bias_hat``, ``lambda_std``,
        ``isolated`` (m each), ``alarm``; outputs ``output[0..m-1]``.
    """
    J = validate_thruster_matrix(DEFAULT_THRUSTER_MATRIX if J is None else J)
    m = J.shape[1]
    layout = ParamLayout([Param("model.J", (3, m), fallback="plant.J", check=_check_J, default=J)])
    kern = Kernel(name, 0, 5 * m + 1, m, layout, allocator_output)
    inputs = (signal_names(signal, m) + signal_names("lambda_hat", m)
              + signal_names("bias_hat", m) + signal_names("lambda_std", m)
              + signal_names("isolated", m) + ["alarm"])  # fmt: skip
    sys = kernel_system(kern, inputs=inputs, outputs=signal_names(output, m))
    return static_timebase(sys)
