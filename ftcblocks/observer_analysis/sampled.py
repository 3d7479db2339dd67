"""Spectrum of the sampled (forward-Euler, shift-register) learning observer."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .._validation import as_integer
from .gains import check_gains

__all__ = [
    "SampledSpectrum",
    "sampled_characteristic_polynomial",
    "sampled_spectrum",
]


def sampled_characteristic_polynomial(
    q: float, l1: float, l2: float, l3: float, T: float, N: int
) -> np.ndarray:
    r"""Characteristic polynomial of the sampled (forward-Euler, shift-register) observer.

    Parameters
    ----------
    q, l1, l2, l3, T : float
        Observer gains and delay, as in :func:`.characteristic_function`.
    N : int
        Steps per delay, :math:`h = T/N`, integer >= 1.

    Returns
    -------
    ndarray of float, shape (N + 2,)
        Coefficients, highest power first, of
        :math:`z^{N+1} + (hq + hl_2 - 1)z^N - l_1 z + l_1(1 - hq) + hl_3`.
    """
    q, l1, l2, l3, T = check_gains(q, l1, l2, l3, T)
    N = as_integer(N, "N (steps per delay)")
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
        Observer gains and delay, as in :func:`.characteristic_function`.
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
