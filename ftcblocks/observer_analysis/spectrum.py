"""Characteristic function of the error dynamics, its roots and the spectral abscissa.

Root-free regions, multi-start Newton and the argument-principle count are described in the
docstring of :mod:`ftcblocks.observer_analysis`."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_integer, as_real_scalar
from .gains import check_gains, positive

__all__ = [
    "SpectralAbscissa",
    "characteristic_function",
    "characteristic_derivative",
    "chain_abscissa",
    "root_bound",
    "find_roots",
    "count_roots",
    "spectral_abscissa",
]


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
    q, l1, l2, l3, T = check_gains(q, l1, l2, l3, T)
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
    q, l1, l2, l3, T = check_gains(q, l1, l2, l3, T)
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
    l1 = as_real_scalar(l1, "l1")
    T = positive(T, "T (learning delay, s)")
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
    q, l1, l2, l3, T = check_gains(q, l1, l2, l3, T)
    sigma = as_real_scalar(sigma, "sigma")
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
    q, l1, l2, l3, T = check_gains(q, l1, l2, l3, T)
    n_chain = as_integer(n_chain, "n_chain", minimum=0)
    n_re = as_integer(n_re, "n_re", minimum=2)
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
    im_max = positive(im_max, "im_max")
    if im_spacing is None:
        im_spacing = math.pi / (2 * T)
    im_spacing = positive(im_spacing, "im_spacing")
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
    q, l1, l2, l3, T = check_gains(q, l1, l2, l3, T)
    re_min, re_max = as_real_scalar(re_min, "re_min"), as_real_scalar(re_max, "re_max")
    im_min, im_max = as_real_scalar(im_min, "im_min"), as_real_scalar(im_max, "im_max")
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
    q, l1, l2, l3, T = check_gains(q, l1, l2, l3, T)
    margin = positive(margin, "margin")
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
