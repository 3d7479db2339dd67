"""The paper's loop made time-invariant for the linear tools (trim, openings, margins).

The generic tools of :mod:`ftcblocks.linear` take any assembled loop; the builders here
are the paper-specific part: a steady copy of a scenario (constant y_d and d, φ = φ∞), the
paper's loop built from it in the continuous design model with the boundary layer, and the
Padé-order study of the observer's delay model on that loop.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import control as ct
import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

from ..blocks.sources import DisturbanceSignal, ReferenceSignal
from ..linear.delays import exact_delay_response
from ..linear.margins import delay_margins, frequency_grid, margin_table, sampled_frequency_grid
from ..linear.openings import loop_transfers
from ..linear.trim import trim_loop
from ..paper import paper_loop
from ..scenarios import Scenario, get_scenario

__all__ = ["steady_scenario", "steady_loop", "compare_delay_models", "paper_delay_margins"]


def steady_scenario(
    scenario: str | Scenario = "paper",
    *,
    t_ref: float = 0.0,
    attitude: ArrayLike | None = None,
    disturbance: ArrayLike | None = None,
) -> Scenario:
    """A time-invariant copy of a scenario, for trimming.

    The reference and the disturbance are frozen at their values at ``t_ref`` (or given),
    the faults are kept (they are constant in the paper's scenario; a schedule is evaluated
    as given by the fault block), the performance function starts at its steady value
    (φ₀ = φ∞, so φ̇ = 0), and the initial state is the reference at rest.

    Parameters
    ----------
    scenario : str or Scenario
        Base scenario.
    t_ref : float, optional
        Time at which y_d and d are frozen [s].
    attitude : array_like, shape (3,), optional
        Constant reference [rad] (default y_d(t_ref)).
    disturbance : array_like, shape (3,), optional
        Constant disturbance [rad/s²] (default d(t_ref)).

    Returns
    -------
    Scenario
        Named ``'<name>-steady'``.
    """
    sc = get_scenario(scenario)
    yd = np.asarray(sc.reference.value(t_ref), float) if attitude is None else attitude
    d = np.asarray(sc.disturbance.value(t_ref), float) if disturbance is None else disturbance
    ref = ReferenceSignal.constant(yd)
    dist = DisturbanceSignal.constant(d)
    perf = replace(sc.performance, phi0=sc.performance.phi_inf)
    return sc.with_(
        name=f"{sc.name}-steady",
        description=(
            f"{sc.name} made time-invariant for trimming: "
            f"{ref.description}, {dist.description}, phi = phi_inf"
        ),
        reference=ref,
        disturbance=dist,
        performance=perf,
        chi1_0=ref.value(0.0),
        chi2_0=np.zeros(3),
    )


def steady_loop(
    scenario: str | Scenario = "paper",
    *,
    observer: str = "ilo",
    controller: str = "ppb",
    epsilon: float | None = None,
    pade_order: int | None = None,
    t_ref: float = 0.0,
    timebase: str = "continuous",
    h: float = 1e-3,
) -> ct.InterconnectedSystem:
    """The paper's loop made time-invariant (boundary layer tanh(z₂/ε)).

    ``timebase='continuous'`` is the design model (Padé delays) of the continuous linear
    tools; ``'sampled'`` the loop as simulated (exact shift-register delays, step h), for
    :mod:`ftcblocks.linear.sampled`.

    Parameters
    ----------
    scenario : str or Scenario
        Base scenario, made steady by :func:`steady_scenario`.
    observer : {'ilo', 'tlo'}
        Observer variant.
    controller : {'ppb', 'backstepping'}
        Controller variant.
    epsilon : float, optional
        Boundary-layer width ε of tanh(z₂/ε) (default: the scenario's, 0.05).
    pade_order : int, optional
        Padé order of the observer's delays (default: the library's).
    t_ref : float, optional
        Time at which y_d and d are frozen [s].
    timebase : {'continuous', 'sampled'}, optional
        Design model or sampled-data loop.
    h : float, optional
        Sample time [s] of the sampled loop.
    """
    kw = {} if pade_order is None else {"pade_order": pade_order}
    if timebase == "sampled":
        kw = {"h": h}
    return paper_loop(
        steady_scenario(scenario, t_ref=t_ref),
        observer=observer,
        controller=controller,
        timebase=timebase,
        robust="tanh",
        epsilon=epsilon,
        **kw,
    )


def compare_delay_models(
    scenario="paper",
    *,
    observer: str = "ilo",
    controller: str = "ppb",
    signal: str = "u",
    to: str | Sequence[str] | None = "fault",
    orders: Sequence[int] = (1, 2, 3, 4, 5, 6, 8),
    omega: np.ndarray | None = None,
    skew: float = 0.0,
    epsilon: float | None = None,
) -> pd.DataFrame:
    """Margins of the steady loop with Padé delays of each order and with the exact delay.

    For each order n the steady loop is built with Padé order n, trimmed and linearized
    (state space); the exact-delay margins come from :func:`exact_delay_response` at the
    trim point of the highest order.

    Parameters
    ----------
    scenario : str or Scenario
        Base scenario (made steady by :func:`steady_scenario`).
    observer : {'ilo', 'tlo'}
        Observer variant.
    controller : {'ppb', 'backstepping'}
        Controller variant.
    signal : str, optional
        Signal to open.
    to : str or sequence of str, optional
        Destinations to cut.
    orders : sequence of int, optional
        Padé orders.
    omega : ndarray, optional
        Frequency grid.
    skew : float, optional
        Disk-margin skew.
    epsilon : float, optional
        Boundary-layer width.

    Returns
    -------
    DataFrame
        :func:`~ftcblocks.linear.margins.margin_table` rows with ``observer``,
        ``controller`` and ``model`` (``'pade-<n>'``, ``'exact-delay'``).
    """
    frames = []
    op = loop = None
    for n in orders:
        loop = steady_loop(
            scenario, observer=observer, controller=controller, epsilon=epsilon, pade_order=int(n)
        )
        op = trim_loop(loop)
        frames.append(margin_table(loop_transfers(loop, signal, op, to=to), omega=omega, skew=skew))
    exact = exact_delay_response(loop, signal, op, to=to, omega=omega)
    frames.append(margin_table(exact, omega=omega, skew=skew))
    frame = pd.concat(frames, ignore_index=True)
    frame.insert(0, "controller", controller)
    frame.insert(0, "observer", observer)
    return frame


def paper_delay_margins(
    scenario: str | Scenario = "paper",
    *,
    observer: str = "ilo",
    controller: str = "ppb",
    h: float = 1e-3,
    epsilon: float | None = None,
    pade_order: int | None = None,
    n_freq: int = 1500,
) -> pd.DataFrame:
    """Per-thruster delay margin [s] of the steady paper loop, continuous and sampled-data.

    Loop-at-a-time at the thrusters (``u`` cut at the fault): the smallest pure delay on one
    thruster channel, the others closed, that brings a gain crossover onto −1.  For a later
    check against simulation (a transport delay inserted on one channel of the nonlinear
    sampled loop): the sampled-data value is the one to compare within a sample; the
    continuous value lacks the sampling's own lag (about 0.5-0.8 h here).

    Parameters
    ----------
    scenario : str or Scenario
        Base scenario (made steady by :func:`steady_scenario`).
    observer : {'ilo', 'tlo'}
        Observer variant.
    controller : {'ppb', 'backstepping'}
        Controller variant.
    h : float
        Sample time of the sampled-data loop [s].
    epsilon : float, optional
        Boundary-layer width.
    pade_order : int, optional
        Padé order of the continuous model (the exact-delay row does not depend on it).
    n_freq : int
        Grid points.

    Returns
    -------
    DataFrame
        One row per (model, channel): ``model`` (``'pade-<n>'``, ``'exact-delay'``,
        ``'sampled h=<h>'``), ``channel``, ``delay_margin_s``, ``delay_margin_samples``
        (DM/h, also for the continuous models, against the same h), ``gain_crossover_rad_s``,
        ``phase_margin_deg``.
    """
    kw = dict(observer=observer, controller=controller, epsilon=epsilon)
    cont = steady_loop(scenario, pade_order=pade_order, **kw)
    op = trim_loop(cont)
    omega = frequency_grid(n=n_freq)
    lt = loop_transfers(cont, "u", op, to="fault")
    models = [
        (lt.info["model"], lt, omega),
        ("exact-delay", exact_delay_response(cont, "u", op, to="fault", omega=omega), omega),
    ]
    sampled = steady_loop(scenario, timebase="sampled", h=h, **kw)
    lt_s = loop_transfers(sampled, "u", trim_loop(sampled), to="fault")
    models.append((lt_s.info["model"], lt_s, sampled_frequency_grid(h, n=n_freq)))
    frames = []
    for name, sys, grid in models:
        frame = delay_margins(sys, omega=grid)
        frame["delay_margin_samples"] = frame["delay_margin_s"] / h
        frame["h"] = h
        frame.insert(0, "model", name)
        frames.append(frame)
    return pd.concat(frames, ignore_index=True)
