"""Frequency grids of the linear tools (continuous loops, and sampled ones up to Nyquist)."""

from __future__ import annotations

import numpy as np

__all__ = ["frequency_grid", "sampled_frequency_grid"]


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


def sampled_frequency_grid(
    h: float, wmin: float = 1e-3, n: int = 4000, *, fraction: float = 0.999
) -> np.ndarray:
    """Logarithmic grid [rad/s] of a sampled-data loop, up to ``fraction`` of Nyquist π/h.

    Parameters
    ----------
    h : float
        Sample time [s].
    wmin : float, optional
        Lowest frequency [rad/s].
    n : int, optional
        Number of points (≥ 10).
    fraction : float, optional
        Highest frequency as a fraction of π/h, in (0, 1).
    """
    if not (np.isfinite(h) and h > 0):
        raise ValueError(f"h must be a sample time > 0 [s]; got {h!r}")
    if not 0 < fraction < 1:
        raise ValueError(f"fraction must be in (0, 1); got {fraction!r}")
    return frequency_grid(wmin, fraction * np.pi / h, n)
