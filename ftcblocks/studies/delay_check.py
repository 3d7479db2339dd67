"""Linear vs nonlinear: the thruster delay that destabilizes the sampled loop.

A transport delay of N samples is inserted on one thruster channel, between the controller
and the fault only (the observer keeps the commanded thrust), in the nonlinear sampled loop
with the boundary layer tanh(z₂/ε) (the term the linearization goes through).  The loop
starts at its equilibrium (the steady scenario trimmed, the delay line full of the
equilibrium thrust) plus a small perturbation of the rates, so that it stays in the range the
linearization describes.  The smallest destabilizing N is found by bisection on whole
samples and set beside the loop-at-a-time delay margins of the linear tools on the
continuous design model and on the sampled-data linearization
(:func:`~ftcblocks.linear.margins.delay_margins`).

Instability criterion (stated, not tuned): the run stops (bound lost or diverged), or the
peak-to-peak swing of the commanded thrust on the delayed channel about its equilibrium over
the last second exceeds that over [settle, settle + 1 s].  A large perturbation would test
something else: the saturating tanh lowers the loop gain, and the same loop with a large
transient decays at delays where its equilibrium is unstable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..blocks.actuators import transport_delay
from ..engines.api import simulate, trajectory_frame
from ..linear.margins import delay_margins, frequency_grid, sampled_frequency_grid
from ..linear.openings import loop_transfers, signal_value
from ..linear.trim import trim_loop
from .paper_linear import steady_loop

__all__ = [
    "DelayCheck",
    "linear_delay_margins",
    "swing_growth",
    "destabilizing_delay",
    "delay_check",
]


def linear_delay_margins(
    channel: int = 0,
    *,
    scenario: str = "paper",
    observer: str = "ilo",
    h: float = 1e-3,
    models: tuple = ("continuous", "sampled"),
    n_freq: int = 1500,
) -> dict[str, float]:
    """Loop-at-a-time delay margins [s] at thruster ``channel`` (opened at u, to the fault).

    Parameters
    ----------
    channel : int, optional
        Thruster channel.
    scenario : str, optional
        Scenario, made steady.
    observer : {'ilo', 'tlo'}, optional
        Observer variant.
    h : float, optional
        Sample time of the sampled-data linearization [s].
    models : tuple of {'continuous', 'sampled'}, optional
        The continuous design model (Padé delays in the observer) and/or the sampled-data
        linearization (delays exactly z⁻ᴺ, ZOH included).
    n_freq : int, optional
        Frequency grid points.

    Returns
    -------
    dict
        Model → margin [s].
    """
    bad = set(models) - {"continuous", "sampled"}
    if bad or not models:
        raise ValueError(f"models must be 'continuous' and/or 'sampled'; got {models!r}")
    out = {}
    for model in models:
        if model == "continuous":
            loop, grid = steady_loop(scenario, observer=observer), frequency_grid(n=n_freq)
        else:
            loop = steady_loop(scenario, observer=observer, timebase="sampled", h=h)
            grid = sampled_frequency_grid(h, n=n_freq)
        lt = loop_transfers(loop, "u", trim_loop(loop), to="fault")
        table = delay_margins(lt, omega=grid, channels=[channel])
        out[model] = float(table["delay_margin_s"].iloc[0])
    return out


@lru_cache(maxsize=8)
def _at_rest(scenario: str, observer: str, h: float):
    loop = steady_loop(scenario, observer=observer, controller="ppb", timebase="sampled", h=h)
    point = trim_loop(loop)
    return loop, point, signal_value(loop, "u", point.x, point.t)


def swing_growth(steps: int, channel: int = 0, *, scenario: str = "paper",
                 observer: str = "ilo", h: float = 1e-3, t_final: float = 4.0,
                 settle: float = 0.5, amplitude: float = 1e-4) -> float:  # fmt: skip
    """Ratio of the late to the early thrust swing with an N-sample delay on ``channel``.

    Parameters
    ----------
    steps : int
        Delay N [samples] on the channel.
    channel : int, optional
        Thruster channel.
    scenario : str, optional
        Scenario, made steady.
    observer : {'ilo', 'tlo'}, optional
        Observer variant.
    h : float, optional
        Sample time [s].
    t_final : float, optional
        Horizon [s] (> settle + 2).
    settle : float, optional
        Start of the early window [s].
    amplitude : float, optional
        Initial perturbation of each body rate [rad/s] from the equilibrium.

    Returns
    -------
    float
        swing(last second) / swing([settle, settle + 1]); ``inf`` if the run stopped.
    """
    base, point, u_eq = _at_rest(scenario, observer, float(h))
    n = u_eq.size
    N = [0] * n
    N[channel] = int(steps)
    loop = base.insert(transport_delay(steps=N, n=n, h=h), "u", to="fault")
    x0 = np.zeros(loop.nstates)
    slices = loop.state_slices()
    for role, sl in base.state_slices().items():
        x0[slices[role]] = point.x[sl]
    # The delay line at equilibrium holds the equilibrium thrust (channel-major).
    x0[slices["delay"]] = np.repeat(u_eq, loop.info.blocks["delay"].nstates // n)
    x0[slices["plant"].start + 3 : slices["plant"].start + 6] += amplitude
    resp = simulate(loop, t_final, x0=x0, on_violation="truncate")
    if resp.violation is not None:
        return math.inf
    frame = trajectory_frame(resp)
    t = frame["time"].to_numpy()
    u = frame[f"u[{channel}]"].to_numpy() - u_eq[channel]
    early = np.ptp(u[(t >= settle) & (t < settle + 1)])
    late = np.ptp(u[t >= t_final - 1])
    return float(late / early)


def destabilizing_delay(channel: int = 0, *, low: int = 0, high: int = 64, **kwargs) -> int:
    """Smallest delay [samples] on ``channel`` that destabilizes the loop, by bisection.

    Parameters
    ----------
    channel : int, optional
        Thruster channel.
    low, high : int, optional
        A stable and an unstable delay [samples] bracketing the answer (checked).
    **kwargs
        Passed to :func:`swing_growth`.
    """
    if swing_growth(low, channel, **kwargs) > 1:
        raise ValueError(f"the loop is already unstable with a delay of {low} samples")
    if not swing_growth(high, channel, **kwargs) > 1:
        raise ValueError(f"the loop is still stable with {high} samples: give a larger high=")
    while high - low > 1:
        mid = (low + high) // 2
        if swing_growth(mid, channel, **kwargs) > 1:
            high = mid
        else:
            low = mid
    return high


@dataclass(frozen=True)
class DelayCheck:
    """Result of :func:`delay_check`.

    Parameters
    ----------
    channel : int
        Thruster channel.
    h : float
        Sample time [s].
    steps : int
        Smallest destabilizing delay found by simulation [samples].
    margins : dict
        Linear delay margins [s] by model (:func:`linear_delay_margins`).
    """

    channel: int
    h: float
    steps: int
    margins: dict

    @property
    def simulated(self) -> float:
        """Smallest destabilizing delay [s]."""
        return self.steps * self.h

    def tolerance(self, model: str) -> float:
        """Allowed disagreement [s]: one sample, plus the ZOH's half sample for a
        continuous model.

        Parameters
        ----------
        model : str
            A key of :attr:`margins`.
        """
        return self.h if model == "sampled" else 1.5 * self.h

    def agrees(self, model: str) -> bool:
        """Whether the simulated delay agrees with ``model``'s margin within its tolerance.

        Parameters
        ----------
        model : str
            A key of :attr:`margins`.
        """
        return abs(self.simulated - self.margins[model]) <= self.tolerance(model)


def delay_check(
    channel: int = 0,
    *,
    h: float = 1e-3,
    models: tuple = ("continuous", "sampled"),
    n_freq: int = 1500,
    **kwargs,
) -> DelayCheck:
    """The linear delay margins against the simulated destabilizing delay (bisection).

    Parameters
    ----------
    channel : int, optional
        Thruster channel.
    h : float, optional
        Sample time [s].
    models : tuple of {'continuous', 'sampled'}, optional
        Linear models to compare with (:func:`linear_delay_margins`).
    n_freq : int, optional
        Frequency grid points of the margins.
    **kwargs
        Passed to :func:`destabilizing_delay` (``low``, ``high``, ``t_final``...).
    """
    margins = linear_delay_margins(channel, h=h, models=models, n_freq=n_freq)
    steps = destabilizing_delay(channel, h=h, **kwargs)
    return DelayCheck(channel, h, steps, margins)
