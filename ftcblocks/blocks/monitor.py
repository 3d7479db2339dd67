"""The tracking monitor: the tracking error and the prescribed band, for plots and checks.

    e = χ₁ − y_d,    bound = φ(t),    bound_lo = −ϕ̲ φ(t),    bound_hi = ϕ̄ φ(t).

It reads the bound from the same ``performance.*`` keys as the PPB controller, so the band
it reports is the one the controller enforces (one home for the bound's parameters).
"""

from __future__ import annotations

import control as ct

from .._validation import timebase_dt
from ..kernels import OK, Kernel, ParamLayout, kernel, kernel_system
from ..signals import signal_names
from .performance import (
    PERF_DELTA,
    PERF_LOWER,
    PERF_PHI0,
    PERF_PHI_INF,
    PERF_UPPER,
    PerformanceFunction,
    band_edges,
    decay_factors,
    performance_params,
    phi_terms_of,
)

__all__ = ["tracking_monitor", "monitor_output"]


@kernel
def monitor_output(t, x, u, p, y, info):
    """Monitor kernel: y = (e, φ, −ϕ̲φ, ϕ̄φ) from u = (χ₁, y_d)."""
    factors = decay_factors(t, p[PERF_DELTA], p[PERF_DELTA + 1], p[PERF_DELTA + 2])
    for i in range(3):
        phi = phi_terms_of(factors[i], p[PERF_PHI0 + i], p[PERF_PHI_INF + i], p[PERF_DELTA + i])[0]
        lo, hi = band_edges(phi, p[PERF_LOWER + i], p[PERF_UPPER + i])
        y[i] = u[i] - u[3 + i]
        y[3 + i] = phi
        y[6 + i] = lo
        y[9 + i] = hi
    return OK


def tracking_monitor(
    performance: PerformanceFunction | None = None,
    *,
    timebase: str = "sampled",
    h: float | None = 1e-3,
    name: str = "monitor",
) -> ct.NonlinearIOSystem:
    """Tracking error and prescribed band, for plots and checks.

    Parameters
    ----------
    performance : PerformanceFunction, optional
        The bound (the paper's if omitted): defaults of the ``performance.*`` keys.
    timebase : {'sampled', 'continuous'}
        Timebase of the block.
    h : float, optional
        Sample time [s] for ``'sampled'``.
    name : str, optional
        Block name.

    Returns
    -------
    KernelBlock
        Inputs ``chi1``, ``yd``; outputs ``e`` (= chi1 − yd), ``bound`` (φ(t)),
        ``bound_lo`` (−ϕ̲φ), ``bound_hi`` (ϕ̄φ), 3 each.
    """
    perf = PerformanceFunction() if performance is None else performance
    kern = Kernel(name, 0, 6, 12, ParamLayout(performance_params()), monitor_output)
    return kernel_system(
        kern,
        inputs=signal_names("chi1", 3) + signal_names("yd", 3),
        outputs=signal_names("e", 3)
        + signal_names("bound", 3)
        + signal_names("bound_lo", 3)
        + signal_names("bound_hi", 3),
        params=perf.params(),
        dt=timebase_dt(timebase, h),
    )
