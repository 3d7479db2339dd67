"""Small open-loop test benches built from the library's blocks.

:func:`observer_bench` isolates a learning observer: a plant with f ≡ 0 (equal inertias,
ω₀ = 0), no thrust and a chosen disturbance, so that d_l = d and the estimation error obeys
exactly the observer's error dynamics χ̃̇₂ = d − d̂ − Qχ̃₂.
"""

from __future__ import annotations

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from ._validation import timebase_dt
from .blocks.observers import (
    DEFAULT_PADE_ORDER,
    LearningObserverGains,
    learning_observer,
    observer_initial_state,
)
from .blocks.plant import PlantModel, attitude_plant
from .blocks.sources import DisturbanceSignal, disturbance_source
from .signals import signal_names

__all__ = ["observer_bench", "observer_bench_initial_state"]


def observer_bench(
    gains: LearningObserverGains | None = None,
    disturbance: DisturbanceSignal | None = None,
    *,
    timebase: str = "sampled",
    h: float | None = 1e-3,
    pade_order: int = DEFAULT_PADE_ORDER,
) -> ct.InterconnectedSystem:
    """A plant (f ≡ 0, u = 0) driven by ``disturbance`` and watched by a learning observer.

    Parameters
    ----------
    gains : LearningObserverGains, optional
        Observer gains (the paper's ILO if omitted).
    disturbance : DisturbanceSignal, optional
        The disturbance d(t), equal to d_l here (the paper's if omitted).
    timebase : {'sampled', 'continuous'}
        Timebase of every block.
    h : float, optional
        Sample time [s] for ``'sampled'``.
    pade_order : int, optional
        Padé order of a continuous observer.

    Returns
    -------
    InterconnectedSystem
        Outputs ``d[0..2]``, ``dhat[0..2]``, ``chi2[0..2]``, ``chi2hat[0..2]``.
    """
    model = PlantModel(inertia=(1.0, 1.0, 1.0), omega0=0.0)
    hh = h if timebase == "sampled" else None
    plant = attitude_plant(model, timebase=timebase, h=hh)
    obs = learning_observer(gains, plant=model, timebase=timebase, h=hh, pade_order=pade_order)
    src = disturbance_source(disturbance, timebase=timebase, h=hh)
    m = model.n_thrusters
    zero_thrust = ct.nlsys(
        None,
        lambda t, x, u, p: np.zeros(m),
        inputs=0,
        outputs=signal_names("u", m),
        name="zero_thrust",
        dt=timebase_dt(timebase, hh),
    )
    # The plant reads ua; with no fault the delivered thrust is the commanded one.
    ua = ct.nlsys(
        None,
        lambda t, x, u, p: u,
        inputs=signal_names("u", m),
        outputs=signal_names("ua", m),
        name="ideal_actuator",
        dt=timebase_dt(timebase, hh),
    )
    return ct.interconnect(
        [plant, obs, src, zero_thrust, ua],
        inputs=[],
        outputs=signal_names("d", 3)
        + signal_names("dhat", 3)
        + signal_names("chi2", 3)
        + signal_names("chi2hat", 3),
        name=f"observer_bench_{timebase}",
        check_unused=False,
    )


def observer_bench_initial_state(
    bench: ct.InterconnectedSystem, chi2_0: ArrayLike = (0.5, 1.0, 0.7)
) -> np.ndarray:
    """Initial state of :func:`observer_bench`: χ₁(0) = 0, χ₂(0) = χ̂₂(0) = ``chi2_0``.

    Parameters
    ----------
    bench : InterconnectedSystem
        From :func:`observer_bench`.
    chi2_0 : array_like, shape (3,)
        Initial rates [rad/s].
    """
    plant, obs = bench.syslist[0], bench.syslist[1]
    return np.concatenate(
        [
            np.zeros(3),
            np.asarray(chi2_0, float),
            observer_initial_state(obs, chi2_0),
            np.zeros(bench.nstates - plant.nstates - obs.nstates),
        ]
    )
