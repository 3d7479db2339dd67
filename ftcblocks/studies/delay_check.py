"""Linear vs nonlinear: the thruster delay that destabilizes the sampled loop.

A transport delay of N samples is inserted on one thruster channel, between the controller
and the fault only (the observer keeps the commanded thrust), in the nonlinear sampled loop
with the boundary layer tanh(z₂/ε) (the term the linearization goes through).  The smallest
destabilizing N is found by bisection on whole samples and set beside the loop-at-a-time
delay margin the linear tools predict for that channel on the continuous design model.

Instability criterion (stated, not tuned): the loop is taken as unstable when the run stops
(bound lost or diverged) or when the peak-to-peak swing of the commanded thrust on the
delayed channel over the last second is larger than over the second after the first
``settle`` seconds.  Near the margin the unstable loop grows into a tanh-limited limit
cycle, the stable one decays, so the swing's trend separates them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..actuators import transport_delay
from ..linear.margins import margin_table
from ..linear.openings import loop_transfers
from ..linear.trim import steady_loop, steady_scenario, trim_loop
from ..loop import paper_loop
from ..simulate import simulate, trajectory_frame

__all__ = [
    "DelayCheck",
    "linear_delay_margin",
    "swing_growth",
    "destabilizing_delay",
    "delay_check",
]


def linear_delay_margin(
    channel: int = 0, *, scenario: str = "paper", observer: str = "ilo"
) -> float:
    """Loop-at-a-time delay margin [s] at thruster ``channel`` (opened at u, to the fault).

    Parameters
    ----------
    channel : int, optional
        Thruster channel.
    scenario : str, optional
        Scenario, made steady (:func:`~ftcblocks.linear.trim.steady_scenario`).
    observer : {'ilo', 'tlo'}, optional
        Observer variant.
    """
    loop = steady_loop(scenario, observer=observer, controller="ppb")
    lt = loop_transfers(loop, "u", trim_loop(loop), to="fault")
    table = margin_table(lt, multiloop=False, channels=[channel])
    return float(table["delay_margin_s"].iloc[0])


def swing_growth(steps: int, channel: int = 0, *, scenario: str = "paper",
                 observer: str = "ilo", h: float = 1e-3, t_final: float = 4.0,
                 settle: float = 1.0) -> float:  # fmt: skip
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

    Returns
    -------
    float
        swing(last second) / swing([settle, settle + 1]); ``inf`` if the run stopped.
    """
    base = paper_loop(steady_scenario(scenario), observer=observer, timebase="sampled",
                      robust="tanh", h=h)  # fmt: skip
    n = base.info.blocks["controller"].noutputs
    N = [0] * n
    N[channel] = int(steps)
    loop = base.insert(transport_delay(steps=N, n=n, h=h), "u", to="fault")
    resp = simulate(loop, t_final, engine="fast", on_violation="truncate")
    if resp.violation is not None:
        return math.inf
    frame = trajectory_frame(resp)
    t, u = frame["time"].to_numpy(), frame[f"u[{channel}]"].to_numpy()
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
    linear_margin : float
        Continuous-model delay margin [s].
    tolerance : float
        Allowed disagreement [s]: one sample plus the ZOH's half sample.
    """

    channel: int
    h: float
    steps: int
    linear_margin: float
    tolerance: float

    @property
    def simulated(self) -> float:
        """Smallest destabilizing delay [s]."""
        return self.steps * self.h

    @property
    def agrees(self) -> bool:
        """Whether the simulated and predicted delays agree within the tolerance."""
        return abs(self.simulated - self.linear_margin) <= self.tolerance


def delay_check(channel: int = 0, *, h: float = 1e-3, **kwargs) -> DelayCheck:
    """The linear delay margin against the simulated destabilizing delay (bisection).

    Parameters
    ----------
    channel : int, optional
        Thruster channel.
    h : float, optional
        Sample time [s].
    **kwargs
        Passed to :func:`destabilizing_delay` (``low``, ``high``, ``t_final``...).
    """
    margin = linear_delay_margin(channel)
    steps = destabilizing_delay(channel, h=h, **kwargs)
    return DelayCheck(channel, h, steps, margin, 1.5 * h)
