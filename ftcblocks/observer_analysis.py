r"""Exact spectral and frequency analysis of the learning observers (ILO and TLO).

Per axis the learning observer of the paper (its Eq. (4), spec §4) is

.. math::

    \dot{\hat\chi}_2 = f + Ju + q\tilde\chi_2 + \hat d, \qquad
    \hat d(t) = l_1 \hat d(t-T) + l_2 \tilde\chi_2(t) + l_3 \tilde\chi_2(t-T),
    \qquad \tilde\chi_2 = \chi_2 - \hat\chi_2 ,

so that, with :math:`\dot\chi_2 = f + Ju + d_l`, the estimation error obeys
:math:`\dot{\tilde\chi}_2 = d_l - \hat d - q\tilde\chi_2`.  The *improved* observer (ILO)
has :math:`l_3 \ne 0`; the *traditional* one (TLO) is the same with :math:`l_3 = 0`.

Derivation of the characteristic function
-----------------------------------------
Take Laplace transforms with zero history (:math:`E = \mathcal{L}\tilde\chi_2`,
:math:`z = e^{-sT}`).  The learning law gives :math:`\hat D (1 - l_1 z) = (l_2 + l_3 z) E`,
i.e. :math:`\hat D = K(s) E` with

.. math::  K(s) = \frac{l_2 + l_3 e^{-sT}}{1 - l_1 e^{-sT}} .

The error equation gives :math:`(s + q) E = D_l - \hat D = D_l - K E`, hence
:math:`E = D_l / (s + q + K)`.  Multiplying the denominator by :math:`1 - l_1 z`:

.. math::

    \Delta(s) = (s + q)(1 - l_1 e^{-sT}) + l_2 + l_3 e^{-sT}, \qquad
    \Delta'(s) = 1 - l_1 e^{-sT} + T e^{-sT}\,\bigl(l_1 (s + q) - l_3\bigr).

The estimation transfers are :math:`\hat D / D_l = K/(s + q + K)` and
:math:`\tilde D / D_l = (s + q)(1 - l_1 e^{-sT}) / \Delta(s)`, with
:math:`\tilde d = d_l - \hat d`; at :math:`s = 0` the DC gain of :math:`d_l \to \hat d` is
:math:`1 / (1 + q(1 - l_1)/(l_2 + l_3))`.

Because :math:`s` multiplies :math:`1 - l_1 e^{-sT}`, the equation is *neutral*: besides
finitely many other roots, it has one infinite chain of roots approaching the zeros of
:math:`1 - l_1 e^{-sT}`, namely :math:`s_k = (\ln|l_1| + j(\arg l_1 + 2\pi k))/T`.  Near
:math:`s_k`, :math:`1 - l_1 e^{-sT} \approx -(l_2 + l_3/l_1)/(s + q)`, so the chain members
differ from :math:`s_k` by :math:`O(1/k)` and their real parts tend to
:math:`\ln|l_1|/T`.  The spectral abscissa (the supremum of the real parts of all roots)
is therefore the larger of the rightmost root found and :math:`\ln|l_1|/T`;
:func:`spectral_abscissa` reports both parts.  :math:`|l_1| < 1` is necessary for
stability.

Method for the roots (:func:`find_roots`)
-----------------------------------------
*Root-free regions.*  Let :math:`c = \ln|l_1|/T`.  For :math:`\operatorname{Re}s \ge
\sigma > c` put :math:`\rho = |l_1| e^{-\sigma T} < 1`; then
:math:`|\Delta(s)| \ge |s+q|(1-\rho) - l_2 - |l_3| e^{-\sigma T}`, so every root with
:math:`\operatorname{Re}s \ge \sigma` lies in the disc
:math:`|s + q| \le R_+(\sigma) = (|l_2| + |l_3| e^{-\sigma T}) / (1 - \rho)`.  For
:math:`\operatorname{Re}s \le \sigma < c`, with :math:`\rho' = |l_1| e^{-\sigma T} > 1`,
dividing by :math:`|e^{-sT}|` gives :math:`|s + q| \le R_-(\sigma) = (|l_2| e^{\sigma T} +
|l_3|) / (|l_1| (1 - 1/\rho'))`.  All roots outside the strip :math:`c - 1/T < \operatorname{Re}s
< c + 1/T` are therefore in two bounded sets (:func:`root_bound`).

*(a) Multi-start Newton.*  Newton's iteration :math:`s \leftarrow s - \Delta/\Delta'`
(vectorized numpy, damped step) is started from a grid covering the bounded sets and the
strip up to :math:`|\operatorname{Im}s| \le` ``im_max``, plus the chain asymptotes
:math:`s_k`; converged points with a small residual are clustered into distinct roots
(upper half plane, mirrored; the coefficients are real).

*(b) Argument principle.*  :func:`count_roots` counts the zeros inside a rectangle as the
winding number of :math:`\Delta` along its boundary, with the boundary sampled adaptively
until every phase increment is below ``max_phase_step``.  :func:`spectral_abscissa` uses
it on the rectangle :math:`[\alpha + m, -q + R_+(\alpha+m)] \times [-R_+, R_+]`, which by the
bound above contains *every* root with :math:`\operatorname{Re}s \ge \alpha + m`: a count
of zero proves that no root was missed to the right of the reported abscissa
:math:`\alpha` (up to the margin :math:`m`).

Sampled-data observer (:func:`sampled_spectrum`)
------------------------------------------------
With step :math:`h = T/N`, forward Euler
:math:`\hat\chi_2(k+1) = \hat\chi_2(k) + h(f + Ju + q\tilde\chi_2(k) + \hat d(k))`,
:math:`\hat d(k) = l_1\hat d(k-N) + l_2\tilde\chi_2(k) + l_3\tilde\chi_2(k-N)` and an exact
plant give :math:`e(k+1) = (1 - hq)e(k) - h\hat d(k) + (\text{forcing})`.  The z-transform
gives :math:`(z - 1 + hq)(1 - l_1 z^{-N}) + h(l_2 + l_3 z^{-N}) = 0`, i.e. the degree
:math:`N + 1` polynomial

.. math::

    z^{N+1} + (hq + hl_2 - 1) z^N - l_1 z + l_1(1 - hq) + h l_3 = 0 .

Its roots near :math:`z^N = l_1` are the sampled images of the chain
(:math:`z = e^{s_k h}`), one of them at :math:`z \approx -|l_1|^{1/N}` (the Nyquist
frequency :math:`\pi/h`), which has no continuous-time counterpart.

Sufficient conditions (29)-(31) of the paper (:func:`sufficient_conditions`)
----------------------------------------------------------------------------
Reconstructed from the text copy (lines 125-160; minus signs, fractions and squares lost
there).  The error :math:`\tilde d = l_1\tilde d(\vartheta) - l_2\tilde\chi_2 -
l_3\tilde\chi_2(\vartheta) + k(t)` is squared and its six cross terms bounded by Young's
inequality with constants :math:`c_1, \dots, c_6 > 0`, giving Eq. (23) with

.. math::

    m_1 = 1 + c_1 + c_2 + c_3,\quad m_2 = 1 + 1/c_1 + c_4 + c_5,\quad
    m_3 = 1 + 1/c_2 + 1/c_4 + c_6,\quad m_4 = 1 + 1/c_3 + 1/c_5 + 1/c_6 .

With :math:`V_L = \tfrac12|\tilde\chi_2|^2 + \int_{t-T}^t |\tilde d|^2 + |\tilde\chi_2|^2`,
:math:`\tilde d^T\tilde\chi_2 \le \tfrac{c_7}{2}|\tilde\chi_2|^2 + \tfrac{1}{2c_7}|\tilde d|^2`
and any :math:`\zeta > 0`, and :math:`a = 1 + \zeta + 1/(2c_7)`, the conditions read

.. math::

    k_1 = \lambda_{\min}(Q) - \tfrac{c_7}{2} - a\,m_2 l_2^2 > 0, \qquad
    k_2 = 1 - a\,m_1 l_1^2 \ge 0, \qquad
    k_3 = 1 - a\,m_3 l_3^2 \ge 0 .

(">" survived in (29); the relation lost in (30)-(31) is read as "≥".)  The derivation of
(27) actually yields :math:`\lambda_{\min}(Q) - c_7/2 - 1` before the substitution; the
``-1`` is missing from the printed (28)-(29).  ``variant="printed"`` uses (29) as printed,
``variant="derived"`` includes the ``-1``.  Since :math:`a > 1` and :math:`m_i > 1`,
necessary conditions are :math:`l_2^2 < \lambda_{\min}(Q)`, :math:`l_1^2 < 1`,
:math:`l_3^2 < 1`; at the paper's gains :math:`k_1 < 16 - 81 < 0` and :math:`k_3 < 1 - 169`.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import sys
from collections.abc import Callable, Sequence

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

__all__ = [
    "PAPER_ILO",
    "PAPER_TLO",
    "SpectralAbscissa",
    "SampledSpectrum",
    "ConditionsResult",
    "ErrorSimulation",
    "characteristic_function",
    "characteristic_derivative",
    "chain_abscissa",
    "root_bound",
    "find_roots",
    "count_roots",
    "spectral_abscissa",
    "sampled_characteristic_polynomial",
    "sampled_spectrum",
    "estimation_dc_gain",
    "estimation_bias",
    "estimation_frd",
    "estimation_error_frd",
    "estimation_error_table",
    "sufficient_conditions",
    "check_sufficient_conditions",
    "conditions_margin_reduced",
    "stability_chart",
    "simulate_error_dynamics",
    "fit_decay_rate",
    "pade_error_system",
    "pade_convergence",
    "plot_stability_chart",
    "plot_roots",
    "plot_estimation_error",
]

#: The paper's ILO gains (Section 5): Q = 16, l1 = 0.88, l2 = 9, l3 = 13, T = 0.02 s.
PAPER_ILO: dict[str, float] = {"q": 16.0, "l1": 0.88, "l2": 9.0, "l3": 13.0, "T": 0.02}
#: The TLO used for comparison: the same gains with l3 = 0 (spec §4).
PAPER_TLO: dict[str, float] = {"q": 16.0, "l1": 0.88, "l2": 9.0, "l3": 0.0, "T": 0.02}

_GAIN_NAMES = ("q", "l1", "l2", "l3", "T")


# --------------------------------------------------------------------------- validation
def _real(value, name: str) -> float:
    try:
        val = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number; got {value!r}") from None
    if not math.isfinite(val):
        raise ValueError(f"{name} must be finite; got {value!r}")
    return val


def _positive(value, name: str) -> float:
    val = _real(value, name)
    if val <= 0:
        raise ValueError(f"{name} must be > 0; got {value!r}")
    return val


def _gains(q, l1, l2, l3, T) -> tuple[float, float, float, float, float]:
    return (
        _positive(q, "q (observer gain Q)"),
        _real(l1, "l1"),
        _real(l2, "l2"),
        _real(l3, "l3"),
        _positive(T, "T (learning delay, s)"),
    )


def _integer(value, name: str, *, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be an integer >= {minimum}; got {value!r}")
    if int(value) < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}; got {value!r}")
    return int(value)


def _steps_per_delay(T: float, h: float) -> int:
    ratio = T / h
    n = int(round(ratio))
    if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise ValueError(
            f"the step h = {h!r} must divide the delay T = {T!r} (T/h = {ratio:.6g} is not an "
            "integer); choose h = T/N for an integer N >= 1"
        )
    return n


# ------------------------------------------------------------------ characteristic function
def characteristic_function(
    s: ArrayLike, q: float, l1: float, l2: float, l3: float, T: float
) -> np.ndarray:
    r"""Characteristic function :math:`\Delta(s)` of the learning-observer error dynamics.

    Parameters
    ----------
    s : array_like of complex
        Points of the complex plane [1/s].
    q : float
        Observer gain Q (one axis; Q is diagonal) [1/s], > 0.
    l1 : float
        Learning gain on :math:`\hat d(t - T)` (dimensionless).
    l2 : float
        Learning gain on :math:`\tilde\chi_2(t)` [1/s].
    l3 : float
        Learning gain on :math:`\tilde\chi_2(t - T)` [1/s]; 0 for the TLO.
    T : float
        Learning delay :math:`T_i` [s], > 0.

    Returns
    -------
    ndarray of complex
        :math:`(s + q)(1 - l_1 e^{-sT}) + l_2 + l_3 e^{-sT}`, same shape as ``s``.
    """
    q, l1, l2, l3, T = _gains(q, l1, l2, l3, T)
    return _delta(np.asarray(s, dtype=complex), q, l1, l2, l3, T)


def characteristic_derivative(
    s: ArrayLike, q: float, l1: float, l2: float, l3: float, T: float
) -> np.ndarray:
    r"""Derivative :math:`\Delta'(s)` of :func:`characteristic_function`.

    Parameters
    ----------
    s : array_like of complex
        Points of the complex plane [1/s].
    q, l1, l2, l3, T : float
        Observer gains and delay, as in :func:`characteristic_function`.

    Returns
    -------
    ndarray of complex
        :math:`1 - l_1 e^{-sT} + T e^{-sT}(l_1(s + q) - l_3)`.
    """
    q, l1, l2, l3, T = _gains(q, l1, l2, l3, T)
    return _ddelta(np.asarray(s, dtype=complex), q, l1, l2, l3, T)


def _delta(s, q, l1, l2, l3, T):
    z = np.exp(-s * T)
    return (s + q) * (1.0 - l1 * z) + l2 + l3 * z


def _ddelta(s, q, l1, l2, l3, T):
    z = np.exp(-s * T)
    return 1.0 - l1 * z + T * z * (l1 * (s + q) - l3)


def chain_abscissa(l1: float, T: float) -> float:
    r"""Real part :math:`\ln|l_1|/T` approached by the neutral chain of roots.

    Parameters
    ----------
    l1 : float
        Learning gain on :math:`\hat d(t - T)`.
    T : float
        Learning delay [s], > 0.

    Returns
    -------
    float
        :math:`\ln|l_1|/T` [1/s]; ``-inf`` for ``l1 == 0`` (retarded equation, no
        neutral chain).
    """
    l1 = _real(l1, "l1")
    T = _positive(T, "T (learning delay, s)")
    return -math.inf if l1 == 0 else math.log(abs(l1)) / T


def root_bound(sigma: float, q: float, l1: float, l2: float, l3: float, T: float) -> float:
    r"""Radius of the disc around :math:`-q` that holds every root on one side of ``sigma``.

    For ``sigma`` > :math:`\ln|l_1|/T` every root with :math:`\operatorname{Re}s \ge \sigma`
    satisfies :math:`|s + q| \le R_+(\sigma)`; for ``sigma`` < :math:`\ln|l_1|/T` every root
    with :math:`\operatorname{Re}s \le \sigma` satisfies :math:`|s + q| \le R_-(\sigma)`
    (formulas in the module docstring).

    Parameters
    ----------
    sigma : float
        Abscissa of the half plane [1/s]; must differ from :math:`\ln|l_1|/T`.
    q, l1, l2, l3, T : float
        Observer gains and delay, as in :func:`characteristic_function`.

    Returns
    -------
    float
        The radius [1/s].
    """
    q, l1, l2, l3, T = _gains(q, l1, l2, l3, T)
    sigma = _real(sigma, "sigma")
    c = chain_abscissa(l1, T)
    if sigma > c:
        rho = abs(l1) * math.exp(-sigma * T)
        return (abs(l2) + abs(l3) * math.exp(-sigma * T)) / (1.0 - rho)
    if sigma < c:
        rho = abs(l1) * math.exp(-sigma * T)
        return (abs(l2) * math.exp(sigma * T) + abs(l3)) / (abs(l1) * (1.0 - 1.0 / rho))
    raise ValueError(
        f"sigma = {sigma!r} equals the chain abscissa ln|l1|/T; no bound exists there, pass "
        "a sigma on either side of it"
    )


# ------------------------------------------------------------------------- root finding
def _newton(s, q, l1, l2, l3, T, *, re_lo, re_hi, max_step, n_iter=80):
    """Damped vectorized Newton; returns final points and relative residuals."""
    s = np.array(s, dtype=complex)
    with np.errstate(all="ignore"):
        for _ in range(n_iter):
            step = _delta(s, q, l1, l2, l3, T) / _ddelta(s, q, l1, l2, l3, T)
            step = np.where(np.isfinite(step), step, 0.0)
            mag = np.abs(step)
            # A clipped step keeps starts from jumping across many chain members at once.
            step = np.where(mag > max_step, step * (max_step / np.maximum(mag, 1e-300)), step)
            s = s - step
            s = np.clip(s.real, re_lo, re_hi) + 1j * s.imag
        z = np.exp(-s * T)
        scale = np.abs(s + q) * (1.0 + abs(l1) * np.abs(z)) + abs(l2) + abs(l3) * np.abs(z)
        resid = np.abs(_delta(s, q, l1, l2, l3, T)) / scale
    return s, resid


def _cluster(roots: np.ndarray, tol: float) -> np.ndarray:
    if roots.size == 0:
        return roots
    roots = roots[np.lexsort((roots.imag, roots.real))]
    keep = [roots[0]]
    for r in roots[1:]:
        if np.min(np.abs(np.asarray(keep) - r)) > tol * (1.0 + abs(r)):
            keep.append(r)
    return np.asarray(keep)


def find_roots(
    q: float,
    l1: float,
    l2: float,
    l3: float,
    T: float,
    *,
    im_max: float | None = None,
    re_min: float | None = None,
    n_chain: int = 8,
    n_re: int = 24,
    im_spacing: float | None = None,
    tol: float = 1e-10,
) -> np.ndarray:
    r"""Roots of :math:`\Delta(s)` in a window, by multi-start Newton (method (a)).

    Parameters
    ----------
    q, l1, l2, l3, T : float
        Observer gains and delay, as in :func:`characteristic_function`.
    im_max : float, optional
        Search roots with :math:`|\operatorname{Im}s| \le` ``im_max`` [rad/s]. Default:
        the larger of the root bounds :math:`R_\pm` at :math:`c \pm 1/T` (capped) and
        :math:`(2\pi` ``n_chain`` :math:`+ \pi)/T`, so that ``n_chain`` chain members are
        included.
    re_min : float, optional
        Discard roots left of this abscissa [1/s].  Default: the left edge of the search
        grid, :math:`\min(c - 1/T, -q - R_-(c - 1/T))`.
    n_chain : int, default 8
        Number of chain asymptotes :math:`s_k`, :math:`k = 0..` ``n_chain``, used as starts.
    n_re : int, default 24
        Number of grid columns (real parts) of Newton starts.
    im_spacing : float, optional
        Spacing of grid rows [rad/s]; default :math:`\pi/(2T)` (a quarter of the chain
        spacing :math:`2\pi/T`).
    tol : float, default 1e-10
        Accepted relative residual :math:`|\Delta|/(|s+q|(1+|l_1 z|) + |l_2| + |l_3 z|)`.

    Returns
    -------
    ndarray of complex
        Distinct roots (both conjugates), sorted by decreasing real part.
    """
    q, l1, l2, l3, T = _gains(q, l1, l2, l3, T)
    n_chain = _integer(n_chain, "n_chain", minimum=0)
    n_re = _integer(n_re, "n_re", minimum=2)
    c = chain_abscissa(l1, T)
    if math.isfinite(c):
        sig_r, sig_l = c + 1.0 / T, c - 1.0 / T
        r_right = root_bound(sig_r, q, l1, l2, l3, T)
        r_left = root_bound(sig_l, q, l1, l2, l3, T)
        re_hi = max(sig_r, -q + r_right)
        re_lo = min(sig_l, -q - r_left)
        im_bound = max(r_right, r_left)
    else:
        # Retarded case: right of sigma0 = -q - |l2| - |l3| every root is within R+.
        sig0 = -q - abs(l2) - abs(l3)
        r_right = root_bound(sig0, q, l1, l2, l3, T)
        re_hi = -q + r_right
        re_lo = sig0 - 2.0 / T
        im_bound = r_right
    if im_max is None:
        im_max = max(min(im_bound, 200.0 / T), (2 * math.pi * n_chain + math.pi) / T)
    im_max = _positive(im_max, "im_max")
    if im_spacing is None:
        im_spacing = math.pi / (2 * T)
    im_spacing = _positive(im_spacing, "im_spacing")
    n_im = int(min(np.ceil(im_max / im_spacing), 4000)) + 1
    re_grid = np.linspace(re_lo, re_hi, n_re)
    im_grid = np.linspace(0.0, im_max, n_im)
    starts = (re_grid[:, None] + 1j * im_grid[None, :]).ravel()
    if math.isfinite(c):
        arg = 0.0 if l1 > 0 else math.pi
        k = np.arange(n_chain + 1)
        sk = (math.log(abs(l1)) + 1j * (arg + 2 * math.pi * k)) / T
        starts = np.concatenate([starts, sk, sk + 0.5j / T])
    margin = 4.0 / T
    s, resid = _newton(
        starts, q, l1, l2, l3, T, re_lo=re_lo - margin, re_hi=re_hi + margin, max_step=1.0 / T
    )
    ok = np.isfinite(s) & (resid < tol) & (s.imag > -1e-8 * (1 + np.abs(s)))
    ok &= np.abs(s.imag) <= im_max * (1 + 1e-9)
    if re_min is None:
        re_min = re_lo
    ok &= s.real >= re_min
    roots = s[ok]
    roots = np.where(np.abs(roots.imag) < 1e-9 * (1 + np.abs(roots)), roots.real + 0j, roots)
    roots = _cluster(roots, 1e-7)
    roots = np.concatenate([roots, np.conj(roots[roots.imag > 0])])
    return roots[np.lexsort((-roots.imag, -roots.real))]


def count_roots(
    q: float,
    l1: float,
    l2: float,
    l3: float,
    T: float,
    *,
    re_min: float,
    re_max: float,
    im_min: float,
    im_max: float,
    max_phase_step: float = math.pi / 8,
    n_initial: int = 400,
    max_points: int = 2_000_000,
) -> int:
    r"""Number of roots of :math:`\Delta` inside a rectangle, by the argument principle.

    The boundary is traversed counter-clockwise; segments are bisected until the phase of
    :math:`\Delta` changes by less than ``max_phase_step`` between neighbouring samples;
    the winding number is the sum of the phase increments over :math:`2\pi` (method (b)).

    Parameters
    ----------
    q, l1, l2, l3, T : float
        Observer gains and delay, as in :func:`characteristic_function`.
    re_min, re_max : float
        Real extent of the rectangle [1/s], ``re_min < re_max``.
    im_min, im_max : float
        Imaginary extent of the rectangle [rad/s], ``im_min < im_max``.
    max_phase_step : float, default pi/8
        Largest accepted phase increment between boundary samples [rad].
    n_initial : int, default 400
        Initial samples per side (plus one per :math:`\pi/(4T)` of side length).
    max_points : int, default 2_000_000
        Refinement stops with a ValueError beyond this many samples.

    Returns
    -------
    int
        The number of zeros (with multiplicity) inside the rectangle.

    Raises
    ------
    ValueError
        If a root lies on (or numerically at) the boundary, or the refinement does not
        converge; move the rectangle slightly.
    """
    q, l1, l2, l3, T = _gains(q, l1, l2, l3, T)
    re_min, re_max = _real(re_min, "re_min"), _real(re_max, "re_max")
    im_min, im_max = _real(im_min, "im_min"), _real(im_max, "im_max")
    if not (re_min < re_max and im_min < im_max):
        raise ValueError(
            f"the rectangle must have re_min < re_max and im_min < im_max; got "
            f"[{re_min}, {re_max}] x [{im_min}, {im_max}]"
        )
    corners = np.array(
        [
            re_min + 1j * im_min,
            re_max + 1j * im_min,
            re_max + 1j * im_max,
            re_min + 1j * im_max,
            re_min + 1j * im_min,
        ]
    )
    pieces = []
    for a, b in zip(corners[:-1], corners[1:], strict=True):
        n = n_initial + int(abs(b - a) * T * 4 / math.pi)
        pieces.append(np.linspace(0.0, 1.0, n, endpoint=False) * (b - a) + a)
    pts = np.concatenate(pieces + [corners[-1:]])
    vals = _delta(pts, q, l1, l2, l3, T)
    scale = np.abs(pts + q) * (1 + abs(l1) * np.abs(np.exp(-pts * T))) + abs(l2)
    for _ in range(60):
        if np.any(np.abs(vals) < 1e-13 * scale.max()) or not np.all(np.isfinite(vals)):
            raise ValueError(
                "a root lies on the contour (|Delta| ~ 0 there); shift the rectangle edges slightly"
            )
        dphi = np.angle(vals[1:] / vals[:-1])
        bad = np.flatnonzero(np.abs(dphi) > max_phase_step)
        if bad.size == 0:
            winding = dphi.sum() / (2 * math.pi)
            count = int(round(winding))
            if abs(winding - count) > 1e-6:
                raise ValueError(f"winding number {winding} is not an integer; refine the contour")
            return count
        if pts.size + bad.size > max_points:
            raise ValueError(
                f"argument-principle contour needs more than max_points = {max_points} samples; "
                "a root is probably very close to the boundary, move the rectangle"
            )
        mid = 0.5 * (pts[bad] + pts[bad + 1])
        pts = np.insert(pts, bad + 1, mid)
        vals = np.insert(vals, bad + 1, _delta(mid, q, l1, l2, l3, T))
    raise ValueError("argument-principle refinement did not converge in 60 bisections")


@dataclasses.dataclass(frozen=True)
class SpectralAbscissa:
    """Result of :func:`spectral_abscissa`.

    Attributes
    ----------
    abscissa : float
        Spectral abscissa [1/s]: ``max(rightmost_root.real, chain_abscissa)``.
    chain_abscissa : float
        :math:`\\ln|l_1|/T` [1/s], the limit of the neutral chain (``-inf`` if ``l1 = 0``).
    rightmost_root : complex
        Root with the largest real part among those found (upper-half-plane member).
    attained : bool
        True if a root attains the abscissa (``rightmost_root.real >= chain_abscissa``);
        False if it is only the limit of the chain.
    low_frequency_roots : ndarray of complex
        Roots with :math:`|\\operatorname{Im}s| < \\pi/T` (below the first chain member).
    roots : ndarray of complex
        All roots found, sorted by decreasing real part.
    verified_margin : float or None
        Margin m of the argument-principle check (None if not run).
    roots_right_of_abscissa : int or None
        Root count in the rectangle that holds every root with Re s >= abscissa + m; 0
        confirms that none was missed (None if not run).
    """

    abscissa: float
    chain_abscissa: float
    rightmost_root: complex
    attained: bool
    low_frequency_roots: np.ndarray
    roots: np.ndarray
    verified_margin: float | None
    roots_right_of_abscissa: int | None

    @property
    def stable(self) -> bool:
        """True if the abscissa is negative (exponential stability)."""
        return self.abscissa < 0


def spectral_abscissa(
    q: float,
    l1: float,
    l2: float,
    l3: float,
    T: float,
    *,
    verify: bool = True,
    margin: float = 0.1,
    **find_kw,
) -> SpectralAbscissa:
    r"""Spectral abscissa of the learning-observer error dynamics, with its two parts.

    Parameters
    ----------
    q, l1, l2, l3, T : float
        Observer gains and delay, as in :func:`characteristic_function`.
    verify : bool, default True
        Count, by the argument principle, the roots with real part >= abscissa + margin
        (there must be none).
    margin : float, default 0.1
        Margin m of that check [1/s], > 0.
    **find_kw
        Passed to :func:`find_roots`.

    Returns
    -------
    SpectralAbscissa
    """
    q, l1, l2, l3, T = _gains(q, l1, l2, l3, T)
    margin = _positive(margin, "margin")
    roots = find_roots(q, l1, l2, l3, T, **find_kw)
    c = chain_abscissa(l1, T)
    upper = roots[roots.imag >= 0]
    if upper.size:
        rightmost = complex(upper[np.argmax(upper.real)])
    else:
        rightmost = complex(-math.inf, 0.0)
    alpha = max(rightmost.real, c)
    count = None
    if verify:
        sig = alpha + margin
        r = root_bound(sig, q, l1, l2, l3, T)
        # Half-integer multiples of the chain spacing keep the horizontal edges away from roots.
        im_edge = (math.ceil(r * T / (2 * math.pi)) + 0.5) * 2 * math.pi / T
        count = count_roots(
            q,
            l1,
            l2,
            l3,
            T,
            re_min=sig,
            re_max=max(-q + r, sig) + 1.0,
            im_min=-im_edge,
            im_max=im_edge,
        )
    low = roots[np.abs(roots.imag) < math.pi / T]
    return SpectralAbscissa(
        abscissa=float(alpha),
        chain_abscissa=float(c),
        rightmost_root=rightmost,
        attained=bool(rightmost.real >= c),
        low_frequency_roots=low,
        roots=roots,
        verified_margin=margin if verify else None,
        roots_right_of_abscissa=count,
    )


# ------------------------------------------------------------------------ sampled data
def sampled_characteristic_polynomial(
    q: float, l1: float, l2: float, l3: float, T: float, N: int
) -> np.ndarray:
    r"""Characteristic polynomial of the sampled (forward-Euler, shift-register) observer.

    Parameters
    ----------
    q, l1, l2, l3, T : float
        Observer gains and delay, as in :func:`characteristic_function`.
    N : int
        Steps per delay, :math:`h = T/N`, integer >= 1.

    Returns
    -------
    ndarray of float, shape (N + 2,)
        Coefficients, highest power first, of
        :math:`z^{N+1} + (hq + hl_2 - 1)z^N - l_1 z + l_1(1 - hq) + hl_3`.
    """
    q, l1, l2, l3, T = _gains(q, l1, l2, l3, T)
    N = _integer(N, "N (steps per delay)")
    h = T / N
    coef = np.zeros(N + 2)
    coef[0] = 1.0
    coef[1] += h * (q + l2) - 1.0
    coef[N] += -l1
    coef[N + 1] += l1 * (1.0 - h * q) + h * l3
    return coef


@dataclasses.dataclass(frozen=True)
class SampledSpectrum:
    """Result of :func:`sampled_spectrum`.

    Attributes
    ----------
    roots : ndarray of complex
        Roots of the characteristic polynomial, sorted by decreasing modulus.
    spectral_radius : float
        Largest root modulus; < 1 means stable.
    dominant_root : complex
        A root of largest modulus (the one with non-negative imaginary part).
    equivalent_rate : float
        :math:`\\ln\\rho/h` [1/s], to compare with the continuous spectral abscissa.
    dominant_frequency : float
        :math:`|\\arg z|/h` [rad/s] of the dominant root; :math:`\\pi/h` is Nyquist.
    h : float
        Step [s].
    N : int
        Steps per delay.
    """

    roots: np.ndarray
    spectral_radius: float
    dominant_root: complex
    equivalent_rate: float
    dominant_frequency: float
    h: float
    N: int

    @property
    def nyquist_frequency(self) -> float:
        """:math:`\\pi/h` [rad/s]."""
        return math.pi / self.h

    @property
    def stable(self) -> bool:
        """True if the spectral radius is < 1."""
        return self.spectral_radius < 1.0


def sampled_spectrum(
    q: float, l1: float, l2: float, l3: float, T: float, N: int
) -> SampledSpectrum:
    """Roots and spectral radius of the sampled observer at step ``h = T/N``.

    Parameters
    ----------
    q, l1, l2, l3, T : float
        Observer gains and delay, as in :func:`characteristic_function`.
    N : int
        Steps per delay (integer >= 1).

    Returns
    -------
    SampledSpectrum
        Roots from :func:`numpy.roots` (eigenvalues of the companion matrix).
    """
    coef = sampled_characteristic_polynomial(q, l1, l2, l3, T, N)
    h = float(T) / N
    roots = np.roots(coef)
    roots = roots[np.argsort(-np.abs(roots), kind="stable")]
    rho = float(np.abs(roots).max())
    top = roots[np.abs(roots) >= rho * (1 - 1e-12)]
    dom = complex(top[np.argmax(top.imag)])
    return SampledSpectrum(
        roots=roots,
        spectral_radius=rho,
        dominant_root=dom,
        equivalent_rate=math.log(rho) / h,
        dominant_frequency=abs(np.angle(dom)) / h,
        h=h,
        N=int(N),
    )


# --------------------------------------------------------------------- estimation transfer
def estimation_dc_gain(q: float, l1: float, l2: float, l3: float) -> float:
    r"""DC gain of :math:`d_l \to \hat d`: :math:`1/(1 + q(1 - l_1)/(l_2 + l_3))`.

    Parameters
    ----------
    q, l1, l2, l3 : float
        Observer gains (the delay does not enter at DC).

    Returns
    -------
    float
        :math:`(l_2 + l_3) / (l_2 + l_3 + q(1 - l_1))`.
    """
    q, l1, l2, l3, _ = _gains(q, l1, l2, l3, 1.0)
    den = l2 + l3 + q * (1 - l1)
    if den == 0:
        raise ValueError("l2 + l3 + q(1 - l1) = 0: s = 0 is a root, the DC gain is undefined")
    return (l2 + l3) / den


def estimation_bias(q: float, l1: float, l2: float, l3: float) -> float:
    r"""Relative steady-state bias :math:`\tilde d/d_l` for a constant disturbance.

    Parameters
    ----------
    q, l1, l2, l3 : float
        Observer gains.

    Returns
    -------
    float
        :math:`1 -` :func:`estimation_dc_gain` :math:`= q(1-l_1)/(l_2 + l_3 + q(1-l_1))`.
    """
    return 1.0 - estimation_dc_gain(q, l1, l2, l3)


def _omega(omega) -> np.ndarray:
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    if w.ndim != 1 or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ValueError(
            f"omega must be a 1-D array of finite frequencies >= 0 rad/s; got {omega!r}"
        )
    return w


def _error_ratio(w, q, l1, l2, l3, T):
    s = 1j * w
    z = np.exp(-s * T)
    return (s + q) * (1 - l1 * z) / _delta(s, q, l1, l2, l3, T)


def estimation_error_frd(
    q: float,
    l1: float,
    l2: float,
    l3: float,
    T: float,
    omega: ArrayLike,
    *,
    name: str | None = None,
):
    r"""Exact frequency response of :math:`d_l \to \tilde d = d_l - \hat d`.

    Parameters
    ----------
    q, l1, l2, l3, T : float
        Observer gains and delay, as in :func:`characteristic_function`.
    omega : array_like
        Frequencies [rad/s], >= 0.
    name : str, optional
        System name of the returned object.

    Returns
    -------
    control.FrequencyResponseData
        :math:`(j\omega + q)(1 - l_1 e^{-j\omega T})/\Delta(j\omega)`, input ``d``, output
        ``dtilde``.
    """
    import control as ct

    q, l1, l2, l3, T = _gains(q, l1, l2, l3, T)
    w = _omega(omega)
    return ct.frd(_error_ratio(w, q, l1, l2, l3, T), w, name=name, inputs="d", outputs="dtilde")


def estimation_frd(
    q: float,
    l1: float,
    l2: float,
    l3: float,
    T: float,
    omega: ArrayLike,
    *,
    name: str | None = None,
):
    r"""Exact frequency response of :math:`d_l \to \hat d`, :math:`K/(s + q + K)`.

    Parameters
    ----------
    q, l1, l2, l3, T : float
        Observer gains and delay, as in :func:`characteristic_function`.
    omega : array_like
        Frequencies [rad/s], >= 0.
    name : str, optional
        System name of the returned object.

    Returns
    -------
    control.FrequencyResponseData
        Input ``d``, output ``dhat``.
    """
    import control as ct

    q, l1, l2, l3, T = _gains(q, l1, l2, l3, T)
    w = _omega(omega)
    return ct.frd(1.0 - _error_ratio(w, q, l1, l2, l3, T), w, name=name, inputs="d", outputs="dhat")


def estimation_error_table(
    omega: ArrayLike = (0.0, 0.5, 1.0, 1.5), *, observers: dict[str, dict[str, float]] | None = None
) -> pd.DataFrame:
    r"""Table of :math:`|\tilde d/d|` and :math:`\hat d/d` at given frequencies.

    Parameters
    ----------
    omega : array_like, default (0, 0.5, 1, 1.5)
        Frequencies [rad/s]; the paper's disturbances are at 0.5, 1 and 1.5 rad/s (the
        last through the reference :math:`0.6\cos 1.5t`), and 0 for the constant part.
    observers : dict of str to dict, optional
        Observer name -> gains dict with keys q, l1, l2, l3, T.  Default
        ``{"ILO": PAPER_ILO, "TLO": PAPER_TLO}``.

    Returns
    -------
    pandas.DataFrame
        One row per (observer, omega): ``error_gain`` = :math:`|\tilde d/d|`,
        ``error_gain_db``, ``estimate_gain`` = :math:`|\hat d/d|`, ``estimate_phase_deg``.
    """
    observers = observers or {"ILO": PAPER_ILO, "TLO": PAPER_TLO}
    w = _omega(omega)
    rows = []
    for name, g in observers.items():
        q, l1, l2, l3, T = _gains(*(g[k] for k in _GAIN_NAMES))
        err = _error_ratio(w, q, l1, l2, l3, T)
        for wi, ei in zip(w, err, strict=True):
            rows.append(
                {
                    "observer": name,
                    "omega": wi,
                    "error_gain": abs(ei),
                    "error_gain_db": 20 * math.log10(abs(ei)),
                    "estimate_gain": abs(1 - ei),
                    "estimate_phase_deg": math.degrees(np.angle(1 - ei)),
                }
            )
    return pd.DataFrame(rows)


# ------------------------------------------------------------------ sufficient conditions
_COND_NAMES = ("c1", "c2", "c3", "c4", "c5", "c6", "c7", "zeta")


def sufficient_conditions(
    q: float, l1: float, l2: float, l3: float, constants: ArrayLike, *, variant: str = "printed"
) -> np.ndarray:
    r"""The paper's :math:`k_1, k_2, k_3` of Eqs. (29)-(31) (reconstruction in module doc).

    Parameters
    ----------
    q : float
        :math:`\lambda_{\min}(Q)` [1/s], > 0.
    l1, l2, l3 : float
        Learning gains.
    constants : array_like, shape (8,) or (8, B)
        :math:`c_1, \dots, c_7, \zeta`, all > 0 (a trailing batch axis is allowed).
    variant : {"printed", "derived"}, default "printed"
        ``"printed"``: :math:`k_1` exactly as Eq. (29); ``"derived"``: with the ``-1`` that
        the derivation of Eq. (27) produces.

    Returns
    -------
    ndarray, shape (3,) or (3, B)
        :math:`k_1, k_2, k_3`.  The conditions hold if :math:`k_1 > 0, k_2 \ge 0, k_3 \ge 0`.
    """
    q, l1, l2, l3, _ = _gains(q, l1, l2, l3, 1.0)
    if variant not in ("printed", "derived"):
        raise ValueError(f"variant must be 'printed' or 'derived'; got {variant!r}")
    c = np.asarray(constants, dtype=float)
    if c.shape[:1] != (8,):
        raise ValueError(f"constants must have shape (8,) or (8, B) (c1..c7, zeta); got {c.shape}")
    if np.any(~(c > 0)):
        raise ValueError("constants c1..c7 and zeta must all be > 0")
    c1, c2, c3, c4, c5, c6, c7, zeta = c
    m1 = 1 + c1 + c2 + c3
    m2 = 1 + 1 / c1 + c4 + c5
    m3 = 1 + 1 / c2 + 1 / c4 + c6
    a = 1 + zeta + 1 / (2 * c7)
    k1 = q - c7 / 2 - a * m2 * l2**2 - (1.0 if variant == "derived" else 0.0)
    k2 = 1 - a * m1 * l1**2
    k3 = 1 - a * m3 * l3**2
    return np.stack([k1, k2, k3])


@dataclasses.dataclass(frozen=True)
class ConditionsResult:
    """Result of :func:`check_sufficient_conditions`.

    Attributes
    ----------
    feasible : bool
        Some constants satisfy k1 > 0, k2 >= 0, k3 >= 0.
    margin : float
        Best min(k1, k2, k3) found by the log-space search.
    constants : dict
        The maximizing c1..c7, zeta.
    k : ndarray, shape (3,)
        k1, k2, k3 at those constants.
    reduced_margin : float
        Best k1 (with k2, k3 >= 0) of the reduced two-parameter search
        (:func:`conditions_margin_reduced`), an independent check: only its sign is
        comparable with ``margin``.
    necessary_violations : list of str
        Violated necessary conditions (l2**2 < q - [1 if derived], l1**2 < 1, l3**2 < 1).
    variant : str
        "printed" or "derived".
    """

    feasible: bool
    margin: float
    constants: dict
    k: np.ndarray
    reduced_margin: float
    necessary_violations: list
    variant: str


def conditions_margin_reduced(
    q: ArrayLike,
    l1: ArrayLike,
    l2: ArrayLike,
    l3: ArrayLike,
    *,
    variant: str = "printed",
    n_grid: int = 60,
    log10_range: tuple[float, float] = (-4.0, 4.0),
) -> np.ndarray:
    r"""Best :math:`\min(k_1, k_2, k_3)` after eliminating all constants but two.

    :math:`c_3, c_5, c_6, \zeta` only enlarge :math:`m_1, m_2, m_3, a`, so they go to
    :math:`0^+`.  For fixed :math:`c_7` (hence :math:`a = 1 + 1/(2c_7)`) and :math:`c_2`,
    feasibility of :math:`k_2 \ge 0` leaves :math:`c_1 \le 1/(a l_1^2) - 1 - c_2`, and
    :math:`k_1` is largest at the largest such :math:`c_1`; :math:`k_3 \ge 0` needs
    :math:`1/c_4 \le 1/(a l_3^2) - 1 - 1/c_2` and :math:`k_1` is largest at the smallest such
    :math:`c_4`.  Then only :math:`(c_2, c_7)` remain, searched on a log grid.  The
    returned value is the largest :math:`k_1` over the grid points where :math:`k_2 \ge 0`
    and :math:`k_3 \ge 0` can be met (``-inf`` if there are none).  It is a different
    objective from the ``min(k1, k2, k3)`` of :func:`check_sufficient_conditions`; only its
    sign is comparable (feasible iff > 0).  Vectorized over broadcast gains.

    Parameters
    ----------
    q, l1, l2, l3 : array_like
        Gains (broadcast together).
    variant : {"printed", "derived"}, default "printed"
        As in :func:`sufficient_conditions`.
    n_grid : int, default 60
        Grid points per constant.
    log10_range : tuple of float, default (-4, 4)
        Range of :math:`\log_{10} c_2` and :math:`\log_{10} c_7`.

    Returns
    -------
    ndarray
        Best :math:`k_1`; > 0 means the conditions can be satisfied (with the eliminated
        constants small enough and positive, and :math:`c_1` slightly below its limit,
        by continuity).
    """
    if variant not in ("printed", "derived"):
        raise ValueError(f"variant must be 'printed' or 'derived'; got {variant!r}")
    n_grid = _integer(n_grid, "n_grid", minimum=2)
    q, l1, l2, l3 = (np.asarray(v, dtype=float) for v in (q, l1, l2, l3))
    if np.any(~(q > 0)):
        raise ValueError("q must be > 0")
    shape = np.broadcast_shapes(q.shape, l1.shape, l2.shape, l3.shape)
    q, l1, l2, l3 = (np.broadcast_to(v, shape)[..., None, None] for v in (q, l1, l2, l3))
    g = 10.0 ** np.linspace(*log10_range, n_grid)
    c2 = g[:, None]
    c7 = g[None, :]
    a = 1 + 1 / (2 * c7)
    with np.errstate(divide="ignore", invalid="ignore"):
        b1 = np.where(l1 == 0, np.inf, 1 / (a * l1**2)) - 1 - c2  # room left for c1
        b3 = np.where(l3 == 0, np.inf, 1 / (a * l3**2)) - 1 - 1 / c2  # room left for 1/c4
        inv_c1 = np.where(b1 > 0, 1 / b1, np.inf)
        c4 = np.where(l3 == 0, 0.0, np.where(b3 > 0, 1 / b3, np.inf))
        k1 = q - c7 / 2 - a * (1 + inv_c1 + c4) * l2**2 - (1.0 if variant == "derived" else 0.0)
        k1 = np.where(l2 == 0, q - c7 / 2 - (1.0 if variant == "derived" else 0.0), k1)
        feasible23 = (b1 > 0) & ((b3 > 0) | (l3 == 0))
        margin = np.where(feasible23 & np.isfinite(k1), k1, -np.inf)
    return margin.max(axis=(-2, -1))


def _necessary(q, l1, l2, l3, variant):
    out = []
    qq = q - (1.0 if variant == "derived" else 0.0)
    if l2**2 >= qq:
        out.append(
            f"l2^2 = {l2**2:g} >= lambda_min(Q){' - 1' if variant == 'derived' else ''}"
            f" = {qq:g} (k1 < {qq:g} - {l2**2:g})"
        )
    if l1**2 >= 1:
        out.append(f"l1^2 = {l1**2:g} >= 1 (k2 < 0)")
    if l3**2 >= 1:
        out.append(f"l3^2 = {l3**2:g} >= 1 (k3 < 1 - {l3**2:g})")
    return out


def check_sufficient_conditions(
    q: float,
    l1: float,
    l2: float,
    l3: float,
    *,
    variant: str = "printed",
    seed: int = 0,
    log10_bounds: tuple[float, float] = (-6.0, 6.0),
    maxiter: int = 300,
) -> ConditionsResult:
    r"""Search :math:`c_1..c_7, \zeta > 0` for which the paper's (29)-(31) hold.

    Maximizes :math:`\min(k_1, k_2, k_3)` over :math:`\log_{10}` of the eight constants with
    :func:`scipy.optimize.differential_evolution` (vectorized), polished by Nelder-Mead, and
    cross-checks with :func:`conditions_margin_reduced`.

    Parameters
    ----------
    q, l1, l2, l3 : float
        Gains (q = :math:`\lambda_{\min}(Q)` > 0).
    variant : {"printed", "derived"}, default "printed"
        As in :func:`sufficient_conditions`.
    seed : int, default 0
        Seed of the evolutionary search.
    log10_bounds : tuple of float, default (-6, 6)
        Box for :math:`\log_{10}` of every constant.
    maxiter : int, default 300
        Generations of the evolutionary search.

    Returns
    -------
    ConditionsResult
    """
    from scipy import optimize

    q, l1, l2, l3, _ = _gains(q, l1, l2, l3, 1.0)
    if variant not in ("printed", "derived"):
        raise ValueError(f"variant must be 'printed' or 'derived'; got {variant!r}")

    def neg_margin(x):
        k = sufficient_conditions(q, l1, l2, l3, 10.0 ** np.asarray(x), variant=variant)
        return -k.min(axis=0)

    res = optimize.differential_evolution(
        neg_margin,
        [log10_bounds] * 8,
        seed=seed,
        maxiter=maxiter,
        tol=1e-10,
        vectorized=True,
        updating="deferred",
        polish=False,
    )
    res2 = optimize.minimize(
        neg_margin,
        res.x,
        method="Nelder-Mead",
        bounds=[log10_bounds] * 8,
        options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 4000},
    )
    x = res2.x if res2.fun < res.fun else res.x
    x = np.clip(x, *log10_bounds)
    consts = 10.0**x
    k = sufficient_conditions(q, l1, l2, l3, consts, variant=variant)
    feasible = bool(k[0] > 0 and k[1] >= 0 and k[2] >= 0)
    reduced = float(conditions_margin_reduced(q, l1, l2, l3, variant=variant))
    return ConditionsResult(
        feasible=feasible,
        margin=float(k.min()),
        constants=dict(zip(_COND_NAMES, consts, strict=True)),
        k=k,
        reduced_margin=reduced,
        necessary_violations=_necessary(q, l1, l2, l3, variant),
        variant=variant,
    )


# ----------------------------------------------------------------------- stability charts
def _progress(iterable, total, progress, desc):
    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return iterable
    from tqdm.auto import tqdm

    return tqdm(iterable, total=total, desc=desc)


def stability_chart(
    x: str,
    x_values: ArrayLike,
    y: str,
    y_values: ArrayLike,
    *,
    base: dict[str, float] | None = None,
    conditions: bool = True,
    variant: str = "printed",
    progress: bool | None = None,
    n_chain: int = 4,
) -> pd.DataFrame:
    """Spectral abscissa and sufficient-condition feasibility over a grid of two gains.

    Parameters
    ----------
    x, y : str
        Names of the swept gains, each one of "q", "l1", "l2", "l3", "T".
    x_values, y_values : array_like
        Values of the swept gains.
    base : dict, optional
        Values of the other gains; default :data:`PAPER_ILO`.
    conditions : bool, default True
        Also evaluate the paper's conditions (29)-(31) at every point
        (:func:`conditions_margin_reduced`, whose grid is independent of the delay).
    variant : {"printed", "derived"}, default "printed"
        Variant of the conditions.
    progress : bool, optional
        Show a tqdm progress bar; default only when stderr is a terminal.
    n_chain : int, default 4
        Chain members started from in :func:`find_roots` (the chain approaches
        ln|l1|/T, which is added exactly).

    Returns
    -------
    pandas.DataFrame
        Columns ``x``, ``y`` (named after the gains), ``abscissa``, ``chain_abscissa``,
        ``rightmost_real``, ``stable`` and, if requested, ``conditions_margin``,
        ``conditions_feasible``.  ``df.attrs`` holds ``x``, ``y`` and ``base``.
    """
    if x not in _GAIN_NAMES or y not in _GAIN_NAMES or x == y:
        raise ValueError(
            f"x and y must be two different names among {_GAIN_NAMES}; got {x!r}, {y!r}"
        )
    base = dict(PAPER_ILO if base is None else base)
    missing = set(_GAIN_NAMES) - set(base)
    if missing:
        raise ValueError(f"base is missing gains {sorted(missing)}; give all of {_GAIN_NAMES}")
    xv = np.atleast_1d(np.asarray(x_values, dtype=float))
    yv = np.atleast_1d(np.asarray(y_values, dtype=float))
    rows = []
    pairs = [(xi, yi) for yi in yv for xi in xv]
    for xi, yi in _progress(pairs, len(pairs), progress, f"{x}-{y} chart"):
        g = dict(base, **{x: xi, y: yi})
        args = tuple(g[k] for k in _GAIN_NAMES)
        res = spectral_abscissa(*args, verify=False, n_chain=n_chain, n_re=12)
        rows.append(
            {
                x: xi,
                y: yi,
                "abscissa": res.abscissa,
                "chain_abscissa": res.chain_abscissa,
                "rightmost_real": res.rightmost_root.real,
                "stable": res.stable,
            }
        )
    df = pd.DataFrame(rows)
    if conditions:
        g = {k: np.full(len(df), base[k], dtype=float) for k in _GAIN_NAMES}
        g[x] = df[x].to_numpy()
        g[y] = df[y].to_numpy()
        m = conditions_margin_reduced(g["q"], g["l1"], g["l2"], g["l3"], variant=variant)
        df["conditions_margin"] = m
        df["conditions_feasible"] = m > 0
    df.attrs.update({"x": x, "y": y, "base": base, "variant": variant})
    return df


# ------------------------------------------------------------------ time-domain simulation
@dataclasses.dataclass(frozen=True)
class ErrorSimulation:
    """Result of :func:`simulate_error_dynamics`.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Time grid [s].
    error : ndarray, shape (n,) or (n, B)
        :math:`\\tilde\\chi_2` at the grid points.
    dhat : ndarray
        :math:`\\hat d` at the grid points (right limits at the jumps at multiples of T).
    d : ndarray
        :math:`d_l` at the grid points.
    """

    t: np.ndarray
    error: np.ndarray
    dhat: np.ndarray
    d: np.ndarray

    @property
    def dtilde(self) -> np.ndarray:
        """Estimation error :math:`\\tilde d = d_l - \\hat d`."""
        return self.d - self.dhat


def simulate_error_dynamics(
    q: ArrayLike,
    l1: ArrayLike,
    l2: ArrayLike,
    l3: ArrayLike,
    T: float,
    *,
    t_final: float,
    N: int = 20,
    e0: ArrayLike = 1.0,
    d: float | Callable[[float], ArrayLike] = 0.0,
) -> ErrorSimulation:
    r"""Simulate the per-axis error dynamics with an exact delay buffer.

    Solves :math:`\dot e = -(q + l_2)e + g(t)`,
    :math:`g = d_l - l_1\hat d(t-T) - l_3 e(t-T)`,
    :math:`\hat d = l_1\hat d(t-T) + l_2 e + l_3 e(t-T)` on the grid :math:`h = T/N`.  On
    every step the delayed values come from the buffer of the step exactly :math:`N` steps
    earlier, stored with both end values (right limit at its start, left limit at its end),
    so the jumps of :math:`\hat d` at multiples of T are carried exactly; :math:`g` is taken
    linear on the step and the linear ODE is integrated exactly (first-order-hold exponential
    integrator, local error :math:`O(h^3)`).  Zero history for :math:`t < 0`.
    Gains may be arrays (a batch, trailing axis), sharing the delay T.

    Parameters
    ----------
    q, l1, l2, l3 : array_like
        Gains; scalars or 1-D arrays of a common length B (batch).
    T : float
        Delay [s], > 0.
    t_final : float
        End time [s], > 0.
    N : int, default 20
        Steps per delay (h = T/N).
    e0 : array_like, default 1.0
        Initial error :math:`\tilde\chi_2(0)`.
    d : float or callable, default 0.0
        Lumped disturbance :math:`d_l`: a constant or a function of t returning a scalar or
        a (B,) array.

    Returns
    -------
    ErrorSimulation
    """
    T = _positive(T, "T (learning delay, s)")
    t_final = _positive(t_final, "t_final")
    N = _integer(N, "N (steps per delay)")
    q, l1, l2, l3, e = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (q, l1, l2, l3, e0))
    )
    if q.ndim > 1:
        raise ValueError(f"gains must be scalars or 1-D arrays; got shape {q.shape}")
    if np.any(~(q > 0)):
        raise ValueError("q must be > 0 in every entry")
    h = T / N
    n_steps = int(math.ceil(t_final / h - 1e-9))
    t = np.arange(n_steps + 1) * h
    dfun = d if callable(d) else (lambda _t, _c=float(d): _c)
    a = q + l2
    E = np.exp(-a * h)
    phi1 = np.where(a != 0, -np.expm1(-a * h) / np.where(a != 0, a, 1), h)
    phi2 = np.where(a != 0, (h - phi1) / (np.where(a != 0, a, 1) * h), h / 2)
    shape = (N,) + q.shape
    # Ring buffers for the last N steps: value at the step start (right limit) and end.
    dh_s, dh_e = np.zeros(shape), np.zeros(shape)
    e_s, e_e = np.zeros(shape), np.zeros(shape)
    e = e.astype(float).copy()
    out_e = np.empty((n_steps + 1,) + q.shape)
    out_dh = np.empty_like(out_e)
    out_d = np.empty_like(out_e)
    d_now = np.broadcast_to(np.asarray(dfun(0.0), dtype=float), q.shape)
    for n in range(n_steps):
        i = n % N
        d_next = np.broadcast_to(np.asarray(dfun(t[n + 1]), dtype=float), q.shape)
        g0 = d_now - l1 * dh_s[i] - l3 * e_s[i]
        g1 = d_next - l1 * dh_e[i] - l3 * e_e[i]
        e_new = E * e + phi1 * g0 + phi2 * (g1 - g0)
        dhs = l1 * dh_s[i] + l2 * e + l3 * e_s[i]
        dhe = l1 * dh_e[i] + l2 * e_new + l3 * e_e[i]
        out_e[n], out_dh[n], out_d[n] = e, dhs, d_now
        dh_s[i], dh_e[i], e_s[i], e_e[i] = dhs, dhe, e, e_new
        e, d_now = e_new, d_next
    i = n_steps % N
    out_e[-1] = e
    out_dh[-1] = l1 * dh_s[i] + l2 * e + l3 * e_s[i]
    out_d[-1] = d_now
    return ErrorSimulation(t=t, error=out_e, dhat=out_dh, d=out_d)


def fit_decay_rate(
    t: ArrayLike,
    y: ArrayLike,
    *,
    t_min: float = 0.0,
    t_max: float | None = None,
    floor: float = 1e-11,
) -> float:
    """Exponential rate of the envelope of a signal, by a log-linear least-squares fit.

    Two monotone upper envelopes are formed on the window: the backward running maximum
    :math:`\\max_{\\tau \\ge t}|y(\\tau)|` (tight for a decaying signal) and the forward
    running maximum :math:`\\max_{\\tau \\le t}|y(\\tau)|` (tight for a growing one).  Each
    is fitted as :math:`\\log` envelope :math:`\\approx a + \\sigma t`; the loose envelope
    is nearly flat, so the fit with the larger :math:`|\\sigma|` is returned.  Samples below
    ``floor`` times the largest value in the window are ignored (round-off).

    Parameters
    ----------
    t : array_like, shape (n,)
        Times [s].
    y : array_like, shape (n,)
        Signal.
    t_min : float, default 0
        Start of the fit window [s].
    t_max : float, optional
        End of the fit window [s]; default the end of the data.
    floor : float, default 1e-11
        Relative level below which samples are ignored.

    Returns
    -------
    float
        Fitted rate :math:`\\sigma` [1/s] (negative for decay, positive for growth).
    """
    t = np.asarray(t, dtype=float)
    y = np.abs(np.asarray(y, dtype=float))
    if t.shape != y.shape or t.ndim != 1:
        raise ValueError(f"t and y must be 1-D of equal length; got {t.shape} and {y.shape}")
    t_max = t[-1] if t_max is None else float(t_max)
    win = (t >= t_min) & (t <= t_max)
    tw, yw = t[win], y[win]
    if tw.size < 3 or not np.any(yw > 0):
        raise ValueError("fewer than 3 samples (or only zeros) in the fit window; widen it")
    slopes = []
    for env in (np.maximum.accumulate(yw[::-1])[::-1], np.maximum.accumulate(yw)):
        sel = env > floor * yw.max()
        if sel.sum() >= 3:
            slopes.append(np.polyfit(tw[sel], np.log(env[sel]), 1)[0])
    if not slopes:
        raise ValueError("fewer than 3 samples in the fit window above the floor; widen it")
    return float(max(slopes, key=abs))


# ---------------------------------------------------------------------------- Padé model
def pade_error_system(q: float, l1: float, l2: float, l3: float, T: float, n: int):
    r"""Delay-free error system with both delays replaced by order-``n`` Padé approximants.

    States: :math:`e = \tilde\chi_2`, the Padé states :math:`x_1` of
    :math:`\hat d(t - T)` and :math:`x_2` of :math:`e(t - T)`.  With the Padé realization
    :math:`(A_p, B_p, C_p, D_p)` of :func:`control.pade`, the learning law is solved for
    :math:`\hat d` in closed form (no algebraic loop):
    :math:`\hat d = (l_1 C_p x_1 + l_3 C_p x_2 + (l_2 + l_3 D_p)e)/(1 - l_1 D_p)`.

    Parameters
    ----------
    q, l1, l2, l3, T : float
        Observer gains and delay, as in :func:`characteristic_function`.
    n : int
        Padé order (>= 1).

    Returns
    -------
    control.StateSpace
        Input ``d`` (:math:`d_l`), outputs ``dtilde`` and ``dhat``; order :math:`2n + 1`.
        Its eigenvalues are the roots of the Padé characteristic function plus the
        :math:`n` poles of the approximant (the copy on :math:`e` is unobservable in
        :math:`\Delta`).
    """
    import control as ct

    q, l1, l2, l3, T = _gains(q, l1, l2, l3, T)
    n = _integer(n, "n (Pade order)")
    num, den = ct.pade(T, n)
    p = ct.tf2ss(ct.tf(num, den))
    Ap, Bp, Cp, Dp = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (p.A, p.B, p.C, p.D))
    dp = float(Dp[0, 0])
    if abs(1 - l1 * dp) < 1e-12:
        raise ValueError(
            "1 - l1*D_pade = 0: the Pade learning loop is algebraically singular "
            "(|l1| = 1); use |l1| != 1"
        )
    k = Ap.shape[0]
    G = np.hstack([[[l2 + l3 * dp]], l1 * Cp, l3 * Cp]) / (1 - l1 * dp)
    A = np.zeros((2 * k + 1, 2 * k + 1))
    A[0, 0] = -q
    A[1 : k + 1, 1 : k + 1] = Ap
    A[k + 1 :, k + 1 :] = Ap
    A[k + 1 :, :1] = Bp
    A += np.vstack([[[-1.0]], Bp, np.zeros((k, 1))]) @ G
    B = np.zeros((2 * k + 1, 1))
    B[0, 0] = 1.0
    C = np.vstack([-G, G])
    D = np.array([[1.0], [0.0]])
    return ct.ss(A, B, C, D, inputs="d", outputs=["dtilde", "dhat"], name=f"pade{n}_error")


def pade_convergence(
    q: float,
    l1: float,
    l2: float,
    l3: float,
    T: float,
    *,
    orders: Sequence[int] = (1, 2, 3, 4, 6, 8, 10),
    n_targets: int = 3,
    exact: SpectralAbscissa | None = None,
) -> pd.DataFrame:
    """Distance from the exact rightmost roots to the Padé model's nearest eigenvalues.

    Parameters
    ----------
    q, l1, l2, l3, T : float
        Observer gains and delay, as in :func:`characteristic_function`.
    orders : sequence of int, default (1, 2, 3, 4, 6, 8, 10)
        Padé orders.
    n_targets : int, default 3
        Number of exact upper-half-plane roots compared: the low-frequency roots first,
        then the chain members by increasing frequency.
    exact : SpectralAbscissa, optional
        Precomputed exact result (else computed).

    Returns
    -------
    pandas.DataFrame
        One row per (order, target): ``order``, ``target`` (exact root), ``nearest``
        (Padé eigenvalue), ``error`` (absolute distance), ``rel_error``, and
        ``pade_abscissa`` (max real part of the Padé eigenvalues).
    """
    if exact is None:
        exact = spectral_abscissa(q, l1, l2, l3, T, verify=False)
    up = exact.roots[exact.roots.imag >= 0]
    up = up[np.argsort(np.abs(up.imag), kind="stable")][:n_targets]
    rows = []
    for n in orders:
        eig = np.linalg.eigvals(pade_error_system(q, l1, l2, l3, T, n).A)
        for tgt in up:
            j = np.argmin(np.abs(eig - tgt))
            err = abs(eig[j] - tgt)
            rows.append(
                {
                    "order": int(n),
                    "target": tgt,
                    "nearest": eig[j],
                    "error": err,
                    "rel_error": err / abs(tgt),
                    "pade_abscissa": eig.real.max(),
                }
            )
    return pd.DataFrame(rows)


# ------------------------------------------------------------------------------ plotting
def plot_stability_chart(
    chart: pd.DataFrame,
    *,
    ax=None,
    marks: dict | None = None,
    vmin: float | None = None,
    vmax: float | None = None,
    title=None,
):
    """Draw a stability chart from :func:`stability_chart`.

    Filled contours of the spectral abscissa, the exact boundary (abscissa = 0, black),
    and the region where the paper's conditions (29)-(31) can hold (hatched, red edge).

    Parameters
    ----------
    chart : pandas.DataFrame
        Output of :func:`stability_chart`.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into; default a new figure.
    marks : dict of str to (float, float), optional
        Labelled points to mark, e.g. ``{"paper ILO": (0.88, 13)}``.
    vmin, vmax : float, optional
        Colour limits of the abscissa [1/s].
    title : str, optional
        Axes title.

    Returns
    -------
    matplotlib.axes.Axes
    """
    import matplotlib.pyplot as plt

    x, y = chart.attrs["x"], chart.attrs["y"]
    if ax is None:
        _, ax = plt.subplots(figsize=(5, 4))
    piv = chart.pivot(index=y, columns=x, values="abscissa")
    X, Y = np.meshgrid(piv.columns.to_numpy(), piv.index.to_numpy())
    Z = np.clip(
        piv.to_numpy(), vmin if vmin is not None else -np.inf, vmax if vmax is not None else np.inf
    )
    cs = ax.contourf(X, Y, Z, levels=20, cmap="viridis")
    ax.figure.colorbar(cs, ax=ax, label="spectral abscissa [1/s]")
    if np.nanmin(Z) < 0 < np.nanmax(Z):
        ax.contour(X, Y, Z, levels=[0.0], colors="k", linewidths=2)
    ax.plot([], [], "k-", lw=2, label="exact boundary (abscissa = 0)")
    if "conditions_margin" in chart:
        C = chart.pivot(index=y, columns=x, values="conditions_margin").to_numpy()
        if np.any(C > 0):
            ax.contourf(
                X, Y, (C > 0).astype(float), levels=[0.5, 1.5], colors="none", hatches=["//"]
            )
            ax.contour(X, Y, (C > 0).astype(float), levels=[0.5], colors="r", linewidths=1.5)
        ax.plot(
            [],
            [],
            "r-",
            label="(29)-(31) satisfiable" + ("" if np.any(C > 0) else " (nowhere here)"),
        )
    for label, (mx, my) in (marks or {}).items():
        ax.plot(mx, my, "*", ms=14, mec="w", label=label)
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_title(title or f"{y} vs {x}")
    ax.legend(fontsize=7, loc="best")
    return ax


def plot_roots(results: dict[str, SpectralAbscissa], *, ax=None, im_max: float | None = None):
    """Plot roots and the chain abscissa of several :class:`SpectralAbscissa` results.

    Parameters
    ----------
    results : dict of str to SpectralAbscissa
        Label -> result.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into.
    im_max : float, optional
        Upper limit of the imaginary axis shown [rad/s].

    Returns
    -------
    matplotlib.axes.Axes
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4))
    for (label, res), mk in zip(results.items(), "ox^sv", strict=False):
        r = res.roots[res.roots.imag >= 0]
        (line,) = ax.plot(r.real, r.imag, mk, mfc="none", label=f"{label} roots")
        if math.isfinite(res.chain_abscissa):
            ax.axvline(
                res.chain_abscissa,
                color=line.get_color(),
                ls="--",
                label=f"{label} ln|l1|/T = {res.chain_abscissa:.3f}",
            )
    if im_max is not None:
        ax.set_ylim(0, im_max)
    ax.set_xlabel("Re s [1/s]")
    ax.set_ylabel("Im s [rad/s]")
    ax.legend(fontsize=7)
    return ax


def plot_estimation_error(frds: dict, *, ax=None, marks: ArrayLike = (0.5, 1.0, 1.5)):
    """Plot :math:`|\\tilde d/d|(j\\omega)` of several observers.

    Parameters
    ----------
    frds : dict of str to control.FrequencyResponseData
        Label -> output of :func:`estimation_error_frd`.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into.
    marks : array_like, default (0.5, 1, 1.5)
        Frequencies [rad/s] to mark with vertical lines.

    Returns
    -------
    matplotlib.axes.Axes
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4))
    for label, frd in frds.items():
        w = np.asarray(frd.omega)
        mag = np.abs(np.asarray(frd.frdata)).reshape(-1)
        ax.loglog(w, mag, label=label)
    for wm in np.atleast_1d(marks):
        ax.axvline(wm, color="0.7", lw=0.8)
    ax.set_xlabel("frequency ω [rad/s]")
    ax.set_ylabel("|d̃/d|(jω)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return ax
