"""Stability margins of opened loops: loop-at-a-time classical and disk margins, the
multiloop disk margin, and snapshots along a trajectory.

All margins are computed from the frequency response on a grid, then refined by a scalar
root / peak search on the response itself (so they work unchanged for state-space models,
for the exact-delay response of :mod:`~ftcblocks.linear.delays`, and for any callable).
The disk margins' peak search also takes the end of the frequency axis exactly where the
loop is a state-space model: ω → ∞ (S(∞) = D of S) when continuous, the Nyquist frequency
π/h (z = −1) when sampled; a peak there is reported at that frequency (``inf`` or π/h).

Loop-at-a-time: the loop seen at channel i with every other loop closed is

.. math::  L_i(j\\omega) = 1 / [S(j\\omega)]_{ii} - 1, \\qquad S = (I + L)^{-1}.

Classical margins of a SISO loop (python-control's choices): gain margin
GM = −1/Re L(jω_pc) at a phase crossover (Im L = 0, Re L < 0; the crossover with abs(log GM)
smallest is reported), phase margin PM = 180° + ∠L(jω_gc) in (−180°, 180°] at a gain
crossover (abs(L) = 1; the one of smallest abs(PM) is reported), delay margin
DM = min over gain crossovers of (PM_k mod 360°) [rad] / ω_gc,k: the smallest delay that moves
a gain crossover onto −1 (the delay margin when the closed loop is stable).

All of them are computed from S = (I + L)⁻¹, never from L where L is infinite: a state-space
loop's S comes from the realization of S itself, a response given point-wise takes the
two-sided limit at a mode of L (where S is continuous), and a closed-loop pole on the grid
(S infinite) gives a disk margin of exactly 0.

Disk margin with skew σ (Seiler, Packard, Gahinet 2020): α = 1 / max_ω abs(S + (σ−1)/2) for
one loop, α = 1 / max_ω μ(S + (σ−1)/2·I) (diagonal complex uncertainty, upper bound from
SLICOT AB13MD) for simultaneous perturbations of all loops; σ = 0 balanced, 1 for S, −1 for
T.  A disk margin α guarantees stability for gains in [γ_min, γ_max] and phase changes up
to ±DPM in every loop.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import control as ct
import numpy as np
import pandas as pd
from scipy.optimize import brentq, minimize_scalar

from .grids import frequency_grid, sampled_frequency_grid
from .response import Response, evaluator, ss_response

__all__ = [
    "frequency_grid",
    "sampled_frequency_grid",
    "classical_margins",
    "disk_margin",
    "disk_gain_phase",
    "multiloop_disk_margin",
    "loop_at_a_time",
    "loop_response",
    "sensitivity",
    "sensitivity_response",
    "ss_response",
    "SisoLoop",
    "margin_table",
    "snapshot_margins",
    "delay_margins",
    "MARGIN_COLUMNS",
]

#: Columns of :func:`margin_table` (units in the names).
MARGIN_COLUMNS = (
    "signal",
    "channel",
    "gain_margin",
    "gain_margin_db",
    "phase_crossover_rad_s",
    "phase_margin_deg",
    "gain_crossover_rad_s",
    "delay_margin_s",
    "disk_margin",
    "disk_gain_low",
    "disk_gain_high",
    "disk_gain_margin_db",
    "disk_phase_margin_deg",
    "disk_frequency_rad_s",
    "skew",
    "closed_loop_stable",
    "model",
    "robust",
    "epsilon",
)


def _sample_time(sys) -> float | None:
    """h of a discrete-time loop object (LTI, LoopTransfers), None if continuous."""
    lti = sys if isinstance(sys, ct.LTI) else getattr(sys, "L", None)
    if isinstance(lti, ct.LTI) and lti.isdtime(strict=True):
        return float(lti.dt)
    return None


#: Relative step of the two-sided limit taken where L(jω) is not finite (a mode of L on the
#: grid): S is continuous there, and the mean of S(ω(1 ± δ)) is S(ω) to O(δ²).
_LIMIT_STEP = 1e-6


def sensitivity(Lw: np.ndarray) -> np.ndarray:
    """S = (I + L)⁻¹ per frequency from a response L of shape (n, n, k).

    Exact limits instead of NaN: a SISO L that is infinite gives S = 0; a singular I + L
    (a closed-loop pole at that frequency) gives S = inf.  Where a MIMO L is not finite the
    limit needs L near that frequency: those entries are NaN here, and
    :func:`sensitivity_response` fills them by a two-sided limit.

    Parameters
    ----------
    Lw : ndarray, shape (n, n, k)
        Loop transfer L(jω) on k frequencies.
    """
    Lw = np.asarray(Lw, complex)
    n, k = Lw.shape[0], Lw.shape[2]
    S = np.full((k, n, n), np.nan, complex)
    Lk = Lw.transpose(2, 0, 1)
    finite = np.all(np.isfinite(Lk), axis=(1, 2))
    idx = np.nonzero(finite)[0]
    M = np.eye(n)[None] + Lk[idx]
    try:
        S[idx] = np.linalg.inv(M)
    except np.linalg.LinAlgError:
        for j, Mj in zip(idx, M, strict=True):
            try:
                S[j] = np.linalg.inv(Mj)
            except np.linalg.LinAlgError:
                S[j] = np.inf
    if n == 1:
        S[~finite & np.isinf(Lk[:, 0, 0])] = 0.0
    return S.transpose(1, 2, 0)


def _guarded(loop_fun: Callable[[np.ndarray], np.ndarray]) -> Response:
    """ω ↦ S(jω) from ω ↦ L(jω) (n, n, k), with the two-sided limit where L is not finite."""

    def fun(omega):
        w = np.atleast_1d(np.asarray(omega, float))
        S = sensitivity(loop_fun(w))
        bad = ~np.all(np.isfinite(S) | np.isinf(S), axis=(0, 1))
        if np.any(bad):
            wb = w[bad]
            lo = sensitivity(loop_fun(wb * (1 - _LIMIT_STEP)))
            hi = sensitivity(loop_fun(wb * (1 + _LIMIT_STEP)))
            S[:, :, bad] = 0.5 * (lo + hi)
        return S

    return fun


def _lti_sensitivity(sys: ct.LTI) -> Response:
    """ω ↦ S(jω) of a square LTI loop, from the state space of S itself (no L formed)."""
    n = sys.ninputs
    L = ct.ss(sys)
    ID = np.eye(n) + np.asarray(L.D, float)
    if abs(np.linalg.det(ID)) < 1e-12:
        # I + D singular: S is improper; evaluate L and invert per frequency instead.
        return _guarded(evaluator(L))
    return evaluator(ct.feedback(ct.ss([], [], [], np.eye(n), dt=L.dt), L))


def _frd_response(frd: ct.FrequencyResponseData) -> Response:
    """ω ↦ L(jω) (n, n, k) of an FRD, linear interpolation in log ω."""
    w0 = np.asarray(frd.omega, float)
    data = np.asarray(frd.complex if hasattr(frd, "complex") else frd.fresp)
    data = data.reshape(frd.noutputs, frd.ninputs, w0.size)
    logw = np.log(w0)

    def fun(w):
        lw = np.log(np.atleast_1d(np.asarray(w, float)))
        out = np.empty(data.shape[:2] + (lw.size,), complex)
        for i in range(data.shape[0]):
            for j in range(data.shape[1]):
                d = data[i, j]
                out[i, j] = np.interp(lw, logw, d.real) + 1j * np.interp(lw, logw, d.imag)
        return out

    return fun


def _frd_sensitivity(frd: ct.FrequencyResponseData) -> Response:
    """S interpolated from S at the FRD's own points (where L may be infinite)."""
    S0 = sensitivity(_frd_response(frd)(frd.omega))
    return _frd_response(ct.frd(S0, frd.omega))


def _check_square(n_out: int, n_in: int) -> None:
    if n_out != n_in:
        raise ValueError(f"the loop transfer must be square; got {n_out} outputs x {n_in} inputs")


def loop_response(sys, omega: np.ndarray) -> np.ndarray:
    """L(jω) of an opened loop, complex (n, n, len(omega)).

    Parameters
    ----------
    sys : LoopTransfers, DelayResponse, LTI or FrequencyResponseData
        Square loop transfer L.
    omega : ndarray
        Frequencies [rad/s].
    """
    w = np.atleast_1d(np.asarray(omega, float))
    if hasattr(sys, "evaluate"):
        return sys.evaluate(w)
    if isinstance(sys, ct.FrequencyResponseData):
        _check_square(sys.noutputs, sys.ninputs)
        return _frd_response(sys)(w)
    if isinstance(sys, ct.LTI):
        _check_square(sys.noutputs, sys.ninputs)
        return ss_response(ct.ss(sys), w)
    raise ValueError(
        f"expected LoopTransfers, DelayResponse, StateSpace or FRD; got {type(sys).__name__}"
    )


def _mimo_sensitivity(sys) -> tuple[Response, int]:
    """(ω ↦ S(jω) of shape (n, n, k), n) for any loop object the margins accept."""
    Sss = getattr(sys, "__dict__", {}).get("S")  # an attribute, not a computed property
    if isinstance(Sss, ct.StateSpace):
        # LoopTransfers: S was built in state space at the opening.
        return evaluator(Sss), Sss.ninputs
    if hasattr(sys, "evaluate"):
        return _guarded(sys.evaluate), len(sys.channels)
    if isinstance(sys, ct.FrequencyResponseData):
        _check_square(sys.noutputs, sys.ninputs)
        return _frd_sensitivity(sys), sys.ninputs
    if isinstance(sys, ct.LTI):
        _check_square(sys.noutputs, sys.ninputs)
        return _lti_sensitivity(sys), sys.ninputs
    raise ValueError(
        f"expected LoopTransfers, DelayResponse, StateSpace or FRD; got {type(sys).__name__}"
    )


def _sensitivity_limit(sys) -> tuple[float, np.ndarray] | None:
    """(ω, S) at the end of the frequency axis, taken exactly, or None.

    The supremum of abs(S) over ω ≥ 0 may be approached only as ω → ∞ (a strictly proper
    loop has S → I there), where no finite grid reaches it.  A state-space loop gives that
    end exactly: ω = ∞ with S(∞) = D of S when continuous, the Nyquist frequency ω = π/h
    (z = −1) when sampled.  A response known only point-wise (FRD, exact delay, callable)
    has no such end: None.
    """
    Sss = getattr(sys, "__dict__", {}).get("S")
    if not isinstance(Sss, ct.StateSpace):
        if isinstance(sys, ct.LTI) and not isinstance(sys, ct.FrequencyResponseData):
            L = ct.ss(sys)
            if L.ninputs != L.noutputs:
                return None
            ID = np.eye(L.ninputs) + np.asarray(L.D, float)
            if L.isdtime(strict=True):
                h = float(L.dt)
                return np.pi / h, _lti_sensitivity(L)(np.array([np.pi / h]))[:, :, 0]
            if abs(np.linalg.det(ID)) < 1e-12:
                return None  # S improper: abs(S) grows without bound, no finite end
            return np.inf, np.linalg.inv(ID).astype(complex)
        return None
    if Sss.isdtime(strict=True):
        h = float(Sss.dt)
        return np.pi / h, evaluator(Sss)(np.array([np.pi / h]))[:, :, 0]
    return np.inf, np.asarray(Sss.D, float).astype(complex)


def _cached(fun: Response) -> Response:
    """``fun`` remembering its last grid (the margins of every channel share one S)."""
    memo: dict = {}

    def cached(w):
        w = np.atleast_1d(np.asarray(w, float))
        key = (w.size, w.tobytes()) if w.size > 1 else None
        if key is not None and memo.get("key") == key:
            return memo["value"]
        value = fun(w)
        if key is not None:
            memo.update(key=key, value=value)
        return value

    return cached


def sensitivity_response(sys, omega: np.ndarray) -> np.ndarray:
    """S(jω) = (I + L(jω))⁻¹ of an opened loop, complex (n, n, len(omega)), never NaN.

    State-space loops (and :class:`~ftcblocks.linear.openings.LoopTransfers`) are evaluated
    from the realization of S itself, so a mode of L on the grid (L infinite) costs nothing;
    responses given point-wise take the two-sided limit there.  A closed-loop pole on the
    grid gives ``inf``.

    Parameters
    ----------
    sys : LoopTransfers, DelayResponse, LTI or FrequencyResponseData
        Square loop transfer L.
    omega : ndarray
        Frequencies [rad/s].
    """
    fun, _ = _mimo_sensitivity(sys)
    return fun(np.atleast_1d(np.asarray(omega, float)))


class SisoLoop:
    """A SISO loop known through its sensitivity S(jω) = 1/(1 + L(jω)).

    Calling it gives L(jω) = 1/S − 1 (``inf`` where S = 0, a mode of L); the margins use
    :meth:`sensitivity`, which stays finite there.

    Parameters
    ----------
    sensitivity : callable
        ω ↦ S(jω), complex, the shape of ω.
    limit : tuple of (float, complex), optional
        (ω_end, S(ω_end)) at the end of the frequency axis, known exactly (ω → ∞ of a
        continuous state-space loop, the Nyquist frequency of a sampled one): the disk
        margin's peak search includes it.
    """

    def __init__(self, sensitivity: Response, limit: tuple[float, complex] | None = None):
        self._sensitivity = sensitivity
        self.limit = None if limit is None else (float(limit[0]), complex(limit[1]))

    def sensitivity(self, omega: np.ndarray) -> np.ndarray:
        """S(jω), complex, shape of ``omega``.

        Parameters
        ----------
        omega : ndarray
            Frequencies [rad/s].
        """
        return np.asarray(self._sensitivity(np.atleast_1d(np.asarray(omega, float))), complex)

    def __call__(self, omega: np.ndarray) -> np.ndarray:
        Sw = self.sensitivity(omega)
        with np.errstate(divide="ignore", invalid="ignore"):
            Lw = 1.0 / Sw - 1.0
        return np.where(Sw == 0, np.inf, Lw)


def _siso(fun) -> Response:
    """ω ↦ S(jω) for a SISO loop given as SisoLoop, LTI, FRD or callable ω ↦ L(jω)."""
    if isinstance(fun, SisoLoop):
        return fun.sensitivity
    if isinstance(fun, ct.FrequencyResponseData | ct.LTI):
        if not fun.issiso():
            raise ValueError("a SISO loop is needed here; use margin_table for MIMO loops")
        if isinstance(fun, ct.FrequencyResponseData):
            S = _frd_sensitivity(fun)
        else:
            S = _lti_sensitivity(fun)
        return lambda w: S(w)[0, 0]
    if callable(fun):

        def Lfun(w):
            return np.asarray(fun(np.atleast_1d(np.asarray(w, float))), complex).reshape(1, 1, -1)

        S = _guarded(Lfun)
        return lambda w: S(w)[0, 0]
    raise ValueError(
        f"expected a SISO LTI system or a callable omega -> L(j omega); got {type(fun).__name__}"
    )


def _roots(g: Callable[[float], float], omega: np.ndarray, values: np.ndarray) -> list[float]:
    """Sign changes of ``values`` on the grid, refined by brentq in log ω."""
    roots = []
    s = np.sign(values)
    for k in np.nonzero(s[:-1] * s[1:] < 0)[0]:
        a, b = np.log(omega[k]), np.log(omega[k + 1])
        try:
            roots.append(float(np.exp(brentq(lambda lw: g(np.exp(lw)), a, b, xtol=1e-12))))
        except ValueError:  # not a true sign change of the refined function
            continue
    return roots


#: log abs(L) is clipped here: at a mode of L (S = 0) or a zero (S = 1) it is ±inf.
_LOG_CLIP = 700.0


def _log_gain(Sw: np.ndarray) -> np.ndarray:
    """log abs(L) = log abs(1 − S) − log abs(S), finite (clipped)."""
    with np.errstate(divide="ignore"):
        value = np.log(np.abs(1.0 - Sw)) - np.log(np.abs(Sw))
    return np.clip(np.nan_to_num(value, nan=0.0), -_LOG_CLIP, _LOG_CLIP)


def _imag_sign(Sw: np.ndarray) -> np.ndarray:
    """Im S (= −Im L abs(S)²), with rounding noise of a real L set to 0."""
    im = Sw.imag.copy()
    im[np.abs(im) <= 1e-12 * np.abs(Sw)] = 0.0
    return im


def classical_margins(loop, omega: np.ndarray | None = None) -> dict:
    """Gain, phase and delay margins of a SISO loop (negative feedback).

    Computed from S = 1/(1 + L), so that a mode of L on the grid (L infinite, S = 0) is no
    special case: abs(L) = 1 ⇔ abs(1 − S) = abs(S); Im L = 0 ⇔ Im S = 0; Re L < 0 ⇔
    Re S < abs(S)²; GM = −1/Re L = abs(S)²/(abs(S)² − Re S).

    Parameters
    ----------
    loop : LTI, SisoLoop or callable
        SISO loop transfer L (StateSpace, TransferFunction, FrequencyResponseData), a
        :class:`SisoLoop`, or a callable ``omega -> L(j omega)``.
    omega : ndarray, optional
        Grid used to bracket the crossovers (default :func:`frequency_grid`).

    Returns
    -------
    dict
        ``gain_margin`` (factor; inf without phase crossover), ``gain_margin_db``,
        ``phase_crossover_rad_s``, ``phase_margin_deg`` (inf without gain crossover),
        ``gain_crossover_rad_s``, ``delay_margin_s`` (inf without gain crossover),
        ``gain_crossovers`` and ``phase_margins_deg`` (all of them).  No entry is NaN except
        the crossover frequencies when there is no crossover.
    """
    Sf = _siso(loop)
    w = frequency_grid() if omega is None else np.asarray(omega, float)
    Sw = Sf(w)

    memo: dict[float, complex] = {}

    def S1(x):
        # brentq's root is one of the points it evaluated: keep them (S costs a solve).
        if x not in memo:
            memo[x] = complex(Sf(np.array([x]))[0])
        return memo[x]

    def log_gain(x):
        return float(_log_gain(np.array([S1(x)]))[0])

    # A refined root must be a crossover, not a pole of L where the sign flips through inf.
    gc = [x for x in _roots(log_gain, w, _log_gain(Sw)) if abs(log_gain(x)) < 1e-6]
    pc = []
    for x in _roots(lambda x: S1(x).imag, w, _imag_sign(Sw)):
        s = S1(x)
        mag2 = abs(s) ** 2
        if abs(s.imag) <= 1e-6 * abs(s) * abs(1 - s) and s.real < mag2:
            pc.append((x, mag2 / (mag2 - s.real)))
    if pc:
        k = int(np.argmin([abs(np.log(g)) for _, g in pc]))
        wpc, gm = pc[k]
    else:
        gm, wpc = np.inf, np.nan
    pms = []
    for x in gc:
        s = S1(x)
        pm = 180.0 + np.degrees(np.angle((1.0 - s) / s))
        pms.append(pm - 360.0 if pm > 180.0 else pm)
    if pms:
        k = int(np.argmin(np.abs(pms)))
        pm, wgc = pms[k], gc[k]
        # The delay τ turns L(jω_k) by −ω_k τ: the first crossover to reach −1 needs the lag
        # PM_k mod 360° (a negative PM_k is a lead of abs(PM_k), i.e. a lag of 360° − abs(PM_k)).
        dm = min(np.radians(np.mod(p, 360.0)) / x for p, x in zip(pms, gc, strict=True))
    else:
        pm, wgc, dm = np.inf, np.nan, np.inf
    return {
        "gain_margin": gm,
        "gain_margin_db": 20 * np.log10(gm) if np.isfinite(gm) else np.inf,
        "phase_crossover_rad_s": wpc,
        "phase_margin_deg": pm,
        "gain_crossover_rad_s": wgc,
        "delay_margin_s": dm,
        "gain_crossovers": gc,
        "phase_margins_deg": pms,
    }


def disk_gain_phase(alpha: float, skew: float = 0.0) -> dict:
    """Gain interval and phase margin guaranteed by a disk margin α with skew σ.

    The gains are the image of the disk abs(δ) < α under
    f(δ) = (1 + (1−σ)δ/2)/(1 − (1+σ)δ/2): γ_min = f(−α), γ_max = f(α).  For α(1+σ) < 2 this
    is a disk with diameter [γ_min, γ_max]; at α(1+σ) = 2 the half plane Re > γ_min; beyond,
    the outside of the disk with diameter [f(α), γ_min] (f(α) < 0), so every gain above
    γ_min is covered (γ_max = inf).  The phase margin is the largest θ with e^{jθ} inside:
    cos θ = (1 + γ_min f(α))/(γ_min + f(α)) (= γ_min at the half plane), 180° where the
    whole unit circle is covered.  It is continuous in α through α(1+σ) = 2.

    Parameters
    ----------
    alpha : float
        Disk margin α ≥ 0.
    skew : float, optional
        Skew σ.

    Returns
    -------
    dict
        ``disk_gain_low`` γ_min, ``disk_gain_high`` γ_max (inf when α(1+σ) ≥ 2),
        ``disk_gain_margin_db`` = 20 log10 min(1/γ_min, γ_max), ``disk_phase_margin_deg``.
    """
    lo = (1 - 0.5 * alpha * (1 - skew)) / (1 + 0.5 * alpha * (1 + skew))
    den = 1 - 0.5 * alpha * (1 + skew)
    far = (1 + 0.5 * alpha * (1 - skew)) / den if den != 0 else np.inf
    hi = far if den > 0 else np.inf
    with np.errstate(divide="ignore"):
        gm_db = 20 * np.log10(min(1 / lo if lo > 0 else np.inf, hi))
    if den == 0:
        c = lo
    elif lo + far == 0:
        c = -1.0  # a disk centred on 0 with 1 inside: every phase
    else:
        c = (1 + lo * far) / (lo + far)
        if den > 0 and lo + far < 0:
            c = -1.0
    pm = float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))
    return {
        "disk_gain_low": lo,
        "disk_gain_high": hi,
        "disk_gain_margin_db": gm_db,
        "disk_phase_margin_deg": pm,
    }


def _peak(
    h: Callable[[float], float], omega: np.ndarray, values: np.ndarray
) -> tuple[float, float]:
    """Max of ``values`` on the grid, refined by a bounded search between neighbours.

    An infinite value (a closed-loop pole on the grid) is returned as it is.
    """
    k = int(np.argmax(values))
    best_w, best = float(omega[k]), float(values[k])
    if 0 < k < len(omega) - 1 and np.isfinite(best):
        res = minimize_scalar(
            lambda lw: -h(np.exp(lw)),
            bounds=(np.log(omega[k - 1]), np.log(omega[k + 1])),
            method="bounded",
            options={"xatol": 1e-10},
        )
        if -res.fun > best:
            best, best_w = float(-res.fun), float(np.exp(res.x))
    return best, best_w


def _alpha(peak: float) -> float:
    return 0.0 if not np.isfinite(peak) else (np.inf if peak == 0 else 1.0 / peak)


def disk_margin(loop, omega: np.ndarray | None = None, *, skew: float = 0.0) -> dict:
    """SISO disk margin α = 1/‖S + (σ−1)/2‖∞ of a loop L, S = 1/(1 + L).

    S is evaluated without forming 1/(1 + L) where L is infinite (see :class:`SisoLoop`);
    a closed-loop pole on the grid gives α = 0.

    Parameters
    ----------
    loop : LTI, SisoLoop or callable
        SISO loop transfer or ``omega -> L(j omega)``.
    omega : ndarray, optional
        Frequency grid (default :func:`frequency_grid`).
    skew : float, optional
        Skew σ (0 balanced, 1: S, −1: T).

    Returns
    -------
    dict
        ``disk_margin`` α, ``disk_frequency_rad_s`` (where the peak is), and the gain
        interval / phase margin of :func:`disk_gain_phase`.
    """
    Sf = _siso(loop)
    w = frequency_grid() if omega is None else np.asarray(omega, float)
    shift = 0.5 * (skew - 1.0)

    def h(x):
        return np.abs(Sf(x) + shift)

    peak, wpk = _peak(lambda x: float(h(np.array([x]))[0]), w, h(w))
    limit = _siso_limit(loop)
    if limit is not None and np.isfinite(peak) and abs(limit[1] + shift) > peak:
        peak, wpk = abs(limit[1] + shift), limit[0]
    alpha = _alpha(peak)
    return {"disk_margin": alpha, "disk_frequency_rad_s": wpk, **disk_gain_phase(alpha, skew)}


def _siso_limit(loop) -> tuple[float, complex] | None:
    """(ω_end, S(ω_end)) of a SISO loop where known exactly (:func:`_sensitivity_limit`)."""
    if isinstance(loop, SisoLoop):
        return loop.limit
    if isinstance(loop, ct.LTI) and not isinstance(loop, ct.FrequencyResponseData):
        limit = _sensitivity_limit(loop)
        return None if limit is None else (limit[0], complex(limit[1][0, 0]))
    return None


def loop_at_a_time(sys, channel: int) -> SisoLoop:
    """The SISO loop at ``channel`` with the others closed: S_ii(jω), L_i = 1/S_ii − 1.

    Parameters
    ----------
    sys : LoopTransfers, DelayResponse, StateSpace or FrequencyResponseData
        Square MIMO loop transfer L.
    channel : int
        Channel index.
    """
    fun, n = _mimo_sensitivity(sys)
    if not 0 <= channel < n:
        raise ValueError(f"channel must be in 0..{n - 1}; got {channel}")
    limit = _sensitivity_limit(sys)
    end = None if limit is None else (limit[0], limit[1][channel, channel])
    return SisoLoop(lambda w: fun(w)[channel, channel], end)


def multiloop_disk_margin(sys, omega: np.ndarray | None = None, *, skew: float = 0.0) -> dict:
    """Multiloop disk margin: simultaneous, independent disk perturbations in all loops.

    α = 1 / max_ω μ_Δ(S + (σ−1)/2·I), Δ diagonal complex; μ's upper bound from SLICOT
    AB13MD (the same computation as :func:`control.disk_margins`, refined at the peak).
    The grid's peak is AB13MD's over every grid point, found with a fraction of the calls
    (see :func:`_grid_mu_peak`: every 64th point, then only where a D-scaled bound could
    beat the best value found).
    A closed-loop pole on the grid (S infinite) gives α = 0 (AB13MD is not called there).

    Parameters
    ----------
    sys : LoopTransfers, DelayResponse, StateSpace or FrequencyResponseData
        Square loop transfer L.
    omega : ndarray, optional
        Grid (default :func:`frequency_grid`).
    skew : float, optional
        Skew σ.

    Returns
    -------
    dict
        As :func:`disk_margin`.
    """
    fun, n = _mimo_sensitivity(sys)
    w = frequency_grid() if omega is None else np.asarray(omega, float)
    return _multiloop(fun, n, w, skew, _sensitivity_limit(sys))


#: μ is computed at every this many points of the grid first; elsewhere only where a cheap
#: upper bound says the point could beat the largest μ found so far.
_MU_STRIDE = 64
#: Relative slack on that bound, for the tolerance of AB13MD's own optimisation.
_MU_SLACK = 1e-6


def _mu_upper(M: np.ndarray, nblk: np.ndarray, itype: np.ndarray) -> tuple[float, np.ndarray]:
    """(μ upper bound, its scaling d) of one matrix, from SLICOT AB13MD."""
    from slycot import ab13md

    bound, d = ab13md(M, nblk, itype)[:2]
    return float(bound), np.asarray(d, float)


def _scaled_norm(M: np.ndarray, d: np.ndarray) -> np.ndarray:
    """σ̄(D M D⁻¹) per matrix of M (k, n, n), D = diag(d) (one d, or one per matrix)."""
    d = np.maximum(d, 1e-300)
    if d.ndim == 1:
        scaled = d[None, :, None] * M / d[None, None, :]
    else:
        scaled = d[:, :, None] * M / d[:, None, :]
    return np.linalg.svd(scaled, compute_uv=False)[:, 0]


def _grid_mu_peak(M: np.ndarray, w: np.ndarray, nblk, itype) -> tuple[int, float, int]:
    """(index, value, AB13MD calls) of the largest μ upper bound over the grid.

    The result is that of AB13MD at every point, computed at far fewer.  μ is computed at
    every :data:`_MU_STRIDE`-th point first.  Every other point carries an upper bound of
    the value AB13MD would give there: σ̄(D M D⁻¹), which bounds μ for any diagonal D > 0,
    with the scaling D of the nearest point computed on either side (the smaller of the
    two), close to μ where the optimal scaling varies slowly.  Then, repeatedly, AB13MD is
    called at the point of largest bound, and the bounds of the points between its computed
    neighbours are tightened with its scaling, until no bound exceeds the largest μ found
    (up to :data:`_MU_SLACK`, AB13MD's own tolerance).  Every point left out has a bound
    below that μ, so the grid's peak is the one AB13MD at every point would give; a sharp
    resonance between the coarse points has a large bound there, so it is found like any
    other peak.

    Parameters
    ----------
    M : ndarray, shape (k, n, n)
        S(jω) + (σ−1)/2·I at the k frequencies, all finite.
    w : ndarray, shape (k,)
        The frequencies (increasing).
    nblk, itype : ndarray
        The block structure of AB13MD.
    """
    k, n = M.shape[0], M.shape[1]
    coarse = np.unique(np.r_[np.arange(0, k, _MU_STRIDE), k - 1])
    mu = np.full(k, np.nan)
    scale = np.ones((k, n))
    for idx in coarse:
        mu[idx], scale[idx] = _mu_upper(M[idx], nblk, itype)
    calls = coarse.size
    # Each point's bound with the scalings of the coarse points on its two sides.
    right = np.minimum(np.searchsorted(coarse, np.arange(k)), coarse.size - 1)
    left = np.maximum(right - 1, 0)
    bound = np.minimum(_scaled_norm(M, scale[coarse[left]]), _scaled_norm(M, scale[coarse[right]]))
    bound[coarse] = -np.inf  # computed: mu holds the value
    done = np.zeros(k, bool)
    done[coarse] = True
    best = float(np.nanmax(mu))
    while True:
        idx = int(np.argmax(bound))
        if bound[idx] * (1.0 + _MU_SLACK) <= best:
            break
        mu[idx], scale[idx] = _mu_upper(M[idx], nblk, itype)
        calls += 1
        best = max(best, mu[idx])
        bound[idx] = -np.inf
        done[idx] = True
        # The points between idx and its computed neighbours: their bound with its scaling.
        lo = idx - 1
        while lo >= 0 and not done[lo]:
            lo -= 1
        hi = idx + 1
        while hi < k and not done[hi]:
            hi += 1
        seg = np.r_[lo + 1 : idx, idx + 1 : hi]
        if seg.size:
            bound[seg] = np.minimum(bound[seg], _scaled_norm(M[seg], scale[idx]))
    peak = int(np.nanargmax(mu))
    return peak, float(mu[peak]), calls


def _multiloop(
    fun: Response, n: int, w: np.ndarray, skew: float, limit: tuple | None = None
) -> dict:
    shift = 0.5 * (skew - 1.0) * np.eye(n)
    nblk, itype = np.ones(n, dtype=int), 2 * np.ones(n, dtype=int)

    def mu_at(x):
        S = fun(np.atleast_1d(x))[:, :, 0]
        return _mu_upper(S + shift, nblk, itype)[0] if np.all(np.isfinite(S)) else np.inf

    M = fun(w).transpose(2, 0, 1) + shift[None]
    finite = np.all(np.isfinite(M), axis=(1, 2))
    if not np.all(finite):
        # A closed-loop pole on the grid: μ is infinite there (AB13MD is not called).
        k = int(np.argmin(finite))
        peak, wpk = np.inf, float(w[k])
    else:
        k, best, _ = _grid_mu_peak(M, w, nblk, itype)
        values = np.full(w.size, -np.inf)
        values[k] = best
        peak, wpk = _peak(lambda x: float(mu_at(x)), w, values)
        if limit is not None and np.all(np.isfinite(limit[1])):
            end = _mu_upper(limit[1] + shift, nblk, itype)[0]
            if end > peak:
                peak, wpk = end, limit[0]
    alpha = _alpha(peak)
    return {"disk_margin": alpha, "disk_frequency_rad_s": wpk, **disk_gain_phase(alpha, skew)}


def margin_table(
    sys,
    *,
    omega: np.ndarray | None = None,
    skew: float = 0.0,
    multiloop: bool = True,
    channels: Sequence[int] | None = None,
) -> pd.DataFrame:
    """Loop-at-a-time classical and disk margins per channel, plus the multiloop disk margin.

    Parameters
    ----------
    sys : LoopTransfers, DelayResponse, StateSpace or FrequencyResponseData
        The opened loop (L, negative-feedback convention).
    omega : ndarray, optional
        Frequency grid (default :func:`frequency_grid`).
    skew : float, optional
        Skew σ of the disk margins.
    multiloop : bool, optional
        Add a row ``channel='multiloop'`` with the multiloop disk margin.
    channels : sequence of int, optional
        Channels to report (default all).

    Returns
    -------
    DataFrame
        Columns :data:`MARGIN_COLUMNS`; ``robust`` and ``epsilon`` say which smooth robust
        term the linearization went through; ``model`` is the delay model
        (``'pade-<n>'`` or ``'exact-delay'``).
    """
    h = _sample_time(sys)
    if omega is None:
        w = frequency_grid() if h is None else sampled_frequency_grid(h)
    else:
        w = np.asarray(omega, float)
    if h is not None and np.max(w) >= np.pi / h:
        raise ValueError(
            f"a sampled-data loop (h = {h:g} s) has no margins above the Nyquist frequency "
            f"pi/h = {np.pi / h:.6g} rad/s; the grid reaches {np.max(w):.6g} rad/s: use "
            "sampled_frequency_grid(h)"
        )
    fun, n = _mimo_sensitivity(sys)
    fun = _cached(fun)
    limit = _sensitivity_limit(sys)
    info = dict(getattr(sys, "info", {}) or {})
    labels = list(getattr(sys, "channels", [f"ch[{i}]" for i in range(n)]))
    signal = getattr(sys, "signal", "")
    stable = np.nan
    if hasattr(sys, "closed_loop_poles"):
        poles = sys.closed_loop_poles()
        stable = bool(np.max(np.abs(poles)) < 1) if h else bool(np.max(np.real(poles)) < 0)
    model = getattr(sys, "model", None) or info.get("model")
    if model is None:
        order = info.get("pade_order")
        model = f"pade-{order}" if order else "state-space"
    common = {
        "signal": signal,
        "skew": skew,
        "closed_loop_stable": stable,
        "model": model,
        "robust": info.get("robust"),
        "epsilon": info.get("epsilon"),
    }
    rows = []
    for i in range(n) if channels is None else channels:
        if not 0 <= i < n:
            raise ValueError(f"channels must be in 0..{n - 1}; got {i}")
        end = None if limit is None else (limit[0], limit[1][i, i])
        Li = SisoLoop(lambda x, i=i: fun(x)[i, i], end)
        cm = classical_margins(Li, w)
        cm.pop("gain_crossovers")
        cm.pop("phase_margins_deg")
        rows.append({**common, "channel": labels[i], **cm, **disk_margin(Li, w, skew=skew)})
    if multiloop and n > 1:
        rows.append({**common, "channel": "multiloop", **_multiloop(fun, n, w, skew, limit)})
    frame = pd.DataFrame(rows)
    return frame.reindex(columns=list(MARGIN_COLUMNS))


def delay_margins(
    sys,
    *,
    omega: np.ndarray | None = None,
    channels: Sequence[int] | None = None,
) -> pd.DataFrame:
    """Loop-at-a-time delay margin per channel, in seconds (and samples when sampled).

    The delay margin of channel i is the smallest pure delay on that channel alone (the
    others closed) that brings a gain crossover of L_i onto −1: min over crossovers of
    (PM_k mod 360°)/ω_k (:func:`~ftcblocks.linear.margins.classical_margins`).

    Parameters
    ----------
    sys : LoopTransfers, DelayResponse or LTI
        An opened loop, continuous (any delay model) or sampled (discrete L(z)).
    omega : ndarray, optional
        Frequency grid (default: the margins' grid, up to Nyquist when sampled).
    channels : sequence of int, optional
        Channels (default all).

    Returns
    -------
    DataFrame
        ``channel``, ``delay_margin_s``, ``gain_crossover_rad_s``, ``phase_margin_deg``,
        ``h`` (NaN when continuous) and ``delay_margin_samples`` = delay_margin_s / h.
    """
    h = _sample_time(sys)
    if omega is None:
        omega = frequency_grid() if h is None else sampled_frequency_grid(h)
    _, n = _mimo_sensitivity(sys)
    labels = list(getattr(sys, "channels", [f"ch[{i}]" for i in range(n)]))
    rows = []
    for i in range(n) if channels is None else channels:
        cm = classical_margins(loop_at_a_time(sys, i), omega)
        rows.append(
            {
                "channel": labels[i],
                "delay_margin_s": cm["delay_margin_s"],
                "gain_crossover_rad_s": cm["gain_crossover_rad_s"],
                "phase_margin_deg": cm["phase_margin_deg"],
                "h": np.nan if h is None else h,
                "delay_margin_samples": np.nan if h is None else cm["delay_margin_s"] / h,
            }
        )
    return pd.DataFrame(rows)


def snapshot_margins(
    loop,
    response,
    times: Sequence[float],
    *,
    signal: str = "u",
    to: str | Sequence[str] | None = "fault",
    omega: np.ndarray | None = None,
    skew: float = 0.0,
    multiloop: bool = True,
) -> pd.DataFrame:
    """Margins of the loop linearized (frozen) at chosen times of a simulation.

    At each time t the loop is linearized at the simulated state x(t) with every block
    evaluated at t (φ(t), y_d(t), d(t) frozen); this is a frozen-time analysis of a
    time-varying, non-equilibrium loop, not a proof of stability along the trajectory.

    Parameters
    ----------
    loop : InterconnectedSystem
        The continuous loop that was simulated (boundary-layer robust term).
    response : TimeResponseData
        From :func:`ftcblocks.simulate` on ``loop`` with ``return_states=True``.
    times : sequence of float
        Snapshot times [s]; each must be a sample of the response (within half a step).
    signal : str, optional
        Signal to open (default ``'u'``, cut at the fault: the thrusters).
    to : str or sequence of str, optional
        Destinations to cut.
    omega : ndarray, optional
        Frequency grid.
    skew : float, optional
        Skew of the disk margins.
    multiloop : bool, optional
        Include the multiloop disk margin.

    Returns
    -------
    DataFrame
        :func:`margin_table` rows with a ``time`` column first.
    """
    from .openings import loop_transfers

    T = np.asarray(response.time, float)
    X = np.asarray(response.states, float)
    if X.shape[0] != loop.nstates:
        raise ValueError(
            f"the response has {X.shape[0]} states, the loop {loop.nstates}: simulate this loop "
            "with return_states=True"
        )
    step = np.min(np.diff(T)) if T.size > 1 else np.inf
    frames = []
    for t in times:
        k = int(np.argmin(np.abs(T - t)))
        if abs(T[k] - t) > 0.5 * step + 1e-12:
            raise ValueError(
                f"time {t!r} s is not a sample of the response "
                f"({T[0]:g}..{T[-1]:g} s, step {step:g} s)"
            )
        lt = loop_transfers(loop, signal, X[:, k], t=float(T[k]), to=to)
        frame = margin_table(lt, omega=omega, skew=skew, multiloop=multiloop)
        frame.insert(0, "time", float(T[k]))
        frames.append(frame)
    return pd.concat(frames, ignore_index=True)
