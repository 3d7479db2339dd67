"""Stability margins of opened loops: loop-at-a-time classical and disk margins, the
multiloop disk margin, and snapshots along a trajectory.

All margins are computed from the frequency response on a grid, then refined by a scalar
root / peak search on the response itself (so they work unchanged for state-space models,
for the exact-delay response of :mod:`~ftcblocks.linear.delays`, and for any callable).

Loop-at-a-time: the loop seen at channel i with every other loop closed is

.. math::  L_i(j\\omega) = 1 / [S(j\\omega)]_{ii} - 1, \\qquad S = (I + L)^{-1}.

Classical margins of a SISO loop: gain margin GM = −1/Re L(jω_pc) at a phase crossover
(Im L = 0, Re L < 0; the crossover with abs(log GM) smallest is reported), phase margin
PM = 180° + ∠L(jω_gc) at a gain crossover (abs(L) = 1; the smallest is reported), delay margin
DM = min over gain crossovers of PM_k [rad] / ω_gc,k (0 if some PM_k ≤ 0).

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

__all__ = [
    "frequency_grid",
    "classical_margins",
    "disk_margin",
    "disk_gain_phase",
    "multiloop_disk_margin",
    "loop_at_a_time",
    "margin_table",
    "snapshot_margins",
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


def frequency_grid(wmin: float = 1e-3, wmax: float = 1e4, n: int = 4000) -> np.ndarray:
    """Logarithmic frequency grid [rad/s].

    The default reaches 1e4 rad/s with ~0.9 rad/s spacing near 2π/Tᵢ ≈ 314 rad/s, enough to
    resolve the peaks of the learning observer's neutral delay loop (width ≈ (1−l₁)/Tᵢ).

    Parameters
    ----------
    wmin, wmax : float
        Range [rad/s], 0 < wmin < wmax.
    n : int
        Number of points (≥ 10).
    """
    if not (0 < wmin < wmax) or not np.isfinite(wmax):
        raise ValueError(f"need 0 < wmin < wmax < inf; got wmin={wmin!r}, wmax={wmax!r}")
    if int(n) != n or n < 10:
        raise ValueError(f"n must be an integer >= 10; got {n!r}")
    return np.logspace(np.log10(wmin), np.log10(wmax), int(n))


Response = Callable[[np.ndarray], np.ndarray]


def _siso(fun) -> Response:
    """Accept a SISO LTI or a callable ω ↦ L(jω) (complex, shape of ω)."""
    if isinstance(fun, ct.FrequencyResponseData):
        return _frd_interpolant(fun, 0, 0)
    if isinstance(fun, ct.LTI):
        if not fun.issiso():
            raise ValueError("a SISO loop is needed here; use margin_table for MIMO loops")
        return lambda w: np.asarray(fun(1j * np.atleast_1d(w)), complex).ravel()
    if callable(fun):
        return lambda w: np.asarray(fun(np.atleast_1d(np.asarray(w, float))), complex).ravel()
    raise ValueError(
        f"expected a SISO LTI system or a callable omega -> L(j omega); got {type(fun).__name__}"
    )


def _frd_interpolant(frd: ct.FrequencyResponseData, i: int, j: int) -> Response:
    w0 = np.asarray(frd.omega, float)
    data = np.asarray(frd.complex if hasattr(frd, "complex") else frd.fresp)
    data = data.reshape(frd.noutputs, frd.ninputs, w0.size)[i, j]
    logw = np.log(w0)

    def fun(w):
        lw = np.log(np.atleast_1d(w))
        return np.interp(lw, logw, data.real) + 1j * np.interp(lw, logw, data.imag)

    return fun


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


def classical_margins(loop, omega: np.ndarray | None = None) -> dict:
    """Gain, phase and delay margins of a SISO loop (negative feedback).

    Parameters
    ----------
    loop : LTI or callable
        SISO loop transfer L (StateSpace, TransferFunction, FrequencyResponseData) or a
        callable ``omega -> L(j omega)``.
    omega : ndarray, optional
        Grid used to bracket the crossovers (default :func:`frequency_grid`).

    Returns
    -------
    dict
        ``gain_margin`` (factor; inf without phase crossover), ``gain_margin_db``,
        ``phase_crossover_rad_s``, ``phase_margin_deg`` (inf without gain crossover),
        ``gain_crossover_rad_s``, ``delay_margin_s`` (inf without gain crossover),
        ``gain_crossovers`` and ``phase_margins_deg`` (all of them).
    """
    fun = _siso(loop)
    w = frequency_grid() if omega is None else np.asarray(omega, float)
    Lw = fun(w)
    with np.errstate(divide="ignore"):
        mag_log = np.log(np.abs(Lw))
    gc = _roots(lambda x: float(np.log(np.abs(fun(x)[0]))), w, mag_log)
    pc = [x for x in _roots(lambda x: float(fun(x)[0].imag), w, Lw.imag) if fun(x)[0].real < 0]
    gms = [-1.0 / float(fun(x)[0].real) for x in pc]
    if gms:
        k = int(np.argmin(np.abs(np.log(gms))))
        gm, wpc = gms[k], pc[k]
    else:
        gm, wpc = np.inf, np.nan
    pms = []
    for x in gc:
        pm = 180.0 + np.degrees(np.angle(fun(x)[0]))
        pms.append(pm - 360.0 if pm > 180.0 else pm)
    if pms:
        k = int(np.argmin(pms))
        pm, wgc = pms[k], gc[k]
        dm = 0.0 if min(pms) <= 0 else min(np.radians(p) / x for p, x in zip(pms, gc, strict=True))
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
    hi = (1 + 0.5 * alpha * (1 - skew)) / den if den > 0 else np.inf
    with np.errstate(divide="ignore"):
        gm_db = 20 * np.log10(min(1 / lo if lo > 0 else np.inf, hi))
    if not np.isfinite(hi):
        pm = 90.0 if lo <= 0 else np.degrees(np.arccos(min(1.0, lo)))
        pm = 90.0 if lo <= 0 else pm
    else:
        c = (1 + lo * hi) / (lo + hi)
        pm = np.degrees(np.arccos(c)) if abs(c) < 1 else np.inf
    return {
        "disk_gain_low": lo,
        "disk_gain_high": hi,
        "disk_gain_margin_db": gm_db,
        "disk_phase_margin_deg": pm,
    }


def _peak(
    h: Callable[[float], float], omega: np.ndarray, values: np.ndarray
) -> tuple[float, float]:
    """Max of ``values`` on the grid, refined by a bounded search between neighbours."""
    k = int(np.argmax(values))
    best_w, best = float(omega[k]), float(values[k])
    if 0 < k < len(omega) - 1:
        res = minimize_scalar(
            lambda lw: -h(np.exp(lw)),
            bounds=(np.log(omega[k - 1]), np.log(omega[k + 1])),
            method="bounded",
            options={"xatol": 1e-10},
        )
        if -res.fun > best:
            best, best_w = float(-res.fun), float(np.exp(res.x))
    return best, best_w


def disk_margin(loop, omega: np.ndarray | None = None, *, skew: float = 0.0) -> dict:
    """SISO disk margin α = 1/‖S + (σ−1)/2‖∞ of a loop L, S = 1/(1 + L).

    Parameters
    ----------
    loop : LTI or callable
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
    fun = _siso(loop)
    w = frequency_grid() if omega is None else np.asarray(omega, float)
    shift = 0.5 * (skew - 1.0)

    def h(x):
        return np.abs(1.0 / (1.0 + fun(x)) + shift)

    peak, wpk = _peak(lambda x: float(h(x)[0]), w, h(w))
    alpha = 1.0 / peak
    return {"disk_margin": alpha, "disk_frequency_rad_s": wpk, **disk_gain_phase(alpha, skew)}


def _mimo(sys) -> tuple[Callable[[np.ndarray], np.ndarray], int]:
    if hasattr(sys, "evaluate"):
        n = len(sys.channels)
        return sys.evaluate, n
    if isinstance(sys, ct.FrequencyResponseData):
        n = sys.ninputs
        funs = [[_frd_interpolant(sys, i, j) for j in range(n)] for i in range(n)]
        return (lambda w: np.array([[funs[i][j](w) for j in range(n)] for i in range(n)]), n)
    if isinstance(sys, ct.LTI):
        if sys.ninputs != sys.noutputs:
            raise ValueError(
                f"the loop transfer must be square; got {sys.noutputs} outputs x "
                f"{sys.ninputs} inputs"
            )
        n = sys.ninputs
        return (
            lambda w: np.asarray(sys(1j * np.atleast_1d(w)), complex).reshape(n, n, np.size(w)),
            n,
        )
    raise ValueError(
        f"expected LoopTransfers, DelayResponse, StateSpace or FRD; got {type(sys).__name__}"
    )


def _sensitivity(Lw: np.ndarray) -> np.ndarray:
    n = Lw.shape[0]
    M = np.eye(n)[:, :, None] + Lw
    return np.linalg.inv(M.transpose(2, 0, 1)).transpose(1, 2, 0)


def loop_at_a_time(sys, channel: int) -> Response:
    """The SISO loop at ``channel`` with the others closed: ω ↦ 1/S_ii(jω) − 1.

    Parameters
    ----------
    sys : LoopTransfers, DelayResponse, StateSpace or FrequencyResponseData
        Square MIMO loop transfer L.
    channel : int
        Channel index.
    """
    fun, n = _mimo(sys)
    if not 0 <= channel < n:
        raise ValueError(f"channel must be in 0..{n - 1}; got {channel}")
    return lambda w: 1.0 / _sensitivity(fun(w))[channel, channel] - 1.0


def multiloop_disk_margin(sys, omega: np.ndarray | None = None, *, skew: float = 0.0) -> dict:
    """Multiloop disk margin: simultaneous, independent disk perturbations in all loops.

    α = 1 / max_ω μ_Δ(S + (σ−1)/2·I), Δ diagonal complex; μ's upper bound from SLICOT
    AB13MD (the same computation as :func:`control.disk_margins`, refined at the peak).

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
    from slycot import ab13md

    fun, n = _mimo(sys)
    w = frequency_grid() if omega is None else np.asarray(omega, float)
    shift = 0.5 * (skew - 1.0) * np.eye(n)
    nblk, itype = np.ones(n, dtype=int), 2 * np.ones(n, dtype=int)

    def mu(x):
        S = _sensitivity(fun(np.atleast_1d(x)))
        return np.array([ab13md(S[:, :, k] + shift, nblk, itype)[0] for k in range(S.shape[2])])

    peak, wpk = _peak(lambda x: float(mu(x)[0]), w, mu(w))
    alpha = 1.0 / peak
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
    w = frequency_grid() if omega is None else np.asarray(omega, float)
    _, n = _mimo(sys)
    info = dict(getattr(sys, "info", {}) or {})
    labels = list(getattr(sys, "channels", [f"ch[{i}]" for i in range(n)]))
    signal = getattr(sys, "signal", "")
    stable = np.nan
    if hasattr(sys, "closed_loop_poles"):
        stable = bool(np.max(np.real(sys.closed_loop_poles())) < 0)
    model = getattr(sys, "model", None)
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
        Li = loop_at_a_time(sys, i)
        cm = classical_margins(Li, w)
        cm.pop("gain_crossovers")
        cm.pop("phase_margins_deg")
        rows.append({**common, "channel": labels[i], **cm, **disk_margin(Li, w, skew=skew)})
    if multiloop and n > 1:
        rows.append({**common, "channel": "multiloop", **multiloop_disk_margin(sys, w, skew=skew)})
    frame = pd.DataFrame(rows)
    return frame.reindex(columns=list(MARGIN_COLUMNS))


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
        From :func:`ftcblocks.simulate.simulate` on ``loop`` (needs ``states``).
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
            f"the response has {X.shape[0]} states, the loop {loop.nstates}: simulate this loop"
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
