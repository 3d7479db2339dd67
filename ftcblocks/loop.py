"""Loop assembly: the paper's closed loop from interchangeable blocks.

Blocks connect by signal name (python-control's implicit interconnection)::

    reference ─ yd, yd_dot, yd_ddot ─┬─────────────► controller ─ u ─┬─► fault ─ ua ─► plant
    disturbance ─ d ─────────────────┼──► fault, plant               └─► observer
    plant ─ chi1, chi2 ──────────────┴──► controller, observer, monitor
    observer ─ dhat ─► controller;   fault ─ d_l (true lumped disturbance, for judging d̂)
    monitor ─ e, bound, bound_lo, bound_hi (tracking error and the prescribed band)

Any block can be replaced by another with the same signals (a TLO for the ILO, the no-PPB
controller, a different fault schedule, an exact plant...).
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from ._validation import TIMEBASES
from .controllers import ControllerGains, backstepping_controller, ppb_controller
from .faults import actuator_fault
from .monitor import tracking_monitor
from .observers import DEFAULT_PADE_ORDER, learning_observer, observer_initial_state
from .performance import PerformanceFunction
from .plant import attitude_plant
from .scenarios import Scenario, get_scenario
from .signals import signal_names
from .sources import disturbance_source, reference_source

__all__ = [
    "closed_loop",
    "paper_loop",
    "loop_initial_state",
    "loop_roles",
    "LoopInfo",
    "LOOP_OUTPUTS",
]

ROLES = ("plant", "fault", "observer", "controller", "reference", "disturbance", "monitor")

#: Signals every assembled loop outputs, by base name (length 3 unless thrust: m).
LOOP_OUTPUTS = (
    "chi1",
    "chi2",
    "e",
    "bound",
    "bound_lo",
    "bound_hi",
    "u",
    "ua",
    "dhat",
    "d_l",
    "chi2hat",
    "yd",
    "d",
)


@dataclass
class LoopInfo:
    """What :func:`closed_loop` knows about the loop it built (attached as ``loop.ftc``).

    Parameters
    ----------
    blocks : dict
        Role → block.
    timebase : str
        ``'sampled'`` or ``'continuous'``.
    dt : float
        python-control ``dt`` (0 continuous, h sampled).
    performance : PerformanceFunction
        The bound the monitor reports.
    x0 : ndarray or None
        Default initial state of the whole loop.
    enforces_bound : bool
        Whether the controller needs the error inside the bound (PPB): then leaving it
        stops the run.
    scenario : Scenario or None
        Scenario the loop was built from.
    labels : dict
        Human-readable names of the variants used (observer, controller...).
    """

    blocks: dict
    timebase: str
    dt: float
    performance: PerformanceFunction
    x0: np.ndarray | None = None
    enforces_bound: bool = False
    scenario: Scenario | None = None
    labels: dict | None = None


def closed_loop(
    *,
    plant: ct.NonlinearIOSystem,
    fault: ct.NonlinearIOSystem,
    observer: ct.NonlinearIOSystem,
    controller: ct.NonlinearIOSystem,
    reference: ct.NonlinearIOSystem,
    disturbance: ct.NonlinearIOSystem,
    monitor: ct.NonlinearIOSystem,
    performance: PerformanceFunction,
    enforces_bound: bool = False,
    name: str = "closed_loop",
    **info,
) -> ct.InterconnectedSystem:
    """Interconnect the blocks of the loop by signal name.

    Parameters
    ----------
    plant, fault, observer, controller, reference, disturbance, monitor : NonlinearIOSystem
        One block per role, all in the same timebase (python-control cannot mix them).
    performance : PerformanceFunction
        The bound the monitor reports (for the loop's metadata).
    enforces_bound : bool, optional
        True when the controller is a PPB law.
    name : str, optional
        Name of the interconnected system.
    **info
        Extra :class:`LoopInfo` fields (``x0``, ``scenario``, ``labels``).

    Returns
    -------
    InterconnectedSystem
        No external inputs; outputs :data:`LOOP_OUTPUTS`.  ``loop.ftc`` holds a
        :class:`LoopInfo`.
    """
    blocks = dict(
        plant=plant,
        fault=fault,
        observer=observer,
        controller=controller,
        reference=reference,
        disturbance=disturbance,
        monitor=monitor,
    )
    dts = {role: sys.dt for role, sys in blocks.items()}
    distinct = {dt for dt in dts.values() if dt is not None}
    if len(distinct) > 1:
        raise ValueError(
            f"all blocks must share one timebase (python-control cannot mix "
            f"continuous and discrete blocks); got dt by role {dts}"
        )
    dt = distinct.pop() if distinct else 0
    _check_shared_defaults(blocks)
    m = plant.ninputs - 3
    outputs = []
    for base in LOOP_OUTPUTS:
        outputs += signal_names(base, m if base in ("u", "ua") else 3)
    loop = ct.interconnect(
        list(blocks.values()), inputs=[], outputs=outputs, name=name, dt=dt, check_unused=False
    )
    loop.ftc = LoopInfo(
        blocks=blocks,
        timebase="continuous" if dt == 0 else "sampled",
        dt=dt,
        performance=performance,
        enforces_bound=enforces_bound,
        **info,
    )
    return loop


def _check_shared_defaults(blocks: dict) -> None:
    """Raise if two blocks give one parameter key different defaults.

    python-control merges the blocks' defaults into one dict, the last block winning: a
    controller and a monitor built from different bounds (``performance.*``) would silently
    run with one of them.
    """
    seen: dict = {}
    for role, sys in blocks.items():
        for key, value in getattr(sys, "params", {}).items():
            if key not in seen:
                seen[key] = (role, value)
                continue
            first, val0 = seen[key]
            a, b = np.asarray(val0), np.asarray(value)
            if a.shape != b.shape or not np.array_equal(a, b):
                raise ValueError(
                    f"blocks {first!r} and {role!r} give parameter {key!r} different defaults "
                    f"({val0!r} vs {value!r}); build them from the same values"
                )


def loop_roles(loop: ct.InterconnectedSystem) -> list[tuple[str, ct.InputOutputSystem]]:
    """(role, block) pairs of an assembled loop, in the order of its state vector.

    Parameters
    ----------
    loop : InterconnectedSystem
        A loop made by :func:`closed_loop` (``loop.ftc.blocks`` holds its blocks by role).

    Raises
    ------
    ValueError
        If the loop has no block table, or a subsystem is not in it.
    """
    info = getattr(loop, "ftc", None)
    if info is None:
        raise ValueError(
            "loop has no block table (loop.ftc): build it with "
            "ftcblocks.loop.closed_loop or paper_loop"
        )
    by_id = {id(sys): role for role, sys in info.blocks.items()}
    pairs = []
    for sys in loop.syslist:
        if id(sys) not in by_id:
            raise ValueError(f"block {sys.name!r} of the loop is not in loop.ftc.blocks")
        pairs.append((by_id[id(sys)], sys))
    return pairs


def loop_initial_state(
    loop: ct.InterconnectedSystem, chi1_0: ArrayLike, chi2_0: ArrayLike
) -> np.ndarray:
    """Initial state of an assembled loop: plant at (χ₁(0), χ₂(0)), observer χ̂₂(0) = χ₂(0).

    Parameters
    ----------
    loop : InterconnectedSystem
        A loop made by :func:`closed_loop`.
    chi1_0, chi2_0 : array_like, shape (3,)
        Initial attitude [rad] and rates [rad/s].
    """
    roles = {id(sys): role for role, sys in loop.ftc.blocks.items()}
    parts = []
    for sys in loop.syslist:
        role = roles.get(id(sys))
        if role == "plant":
            parts.append(np.concatenate([np.asarray(chi1_0, float), np.asarray(chi2_0, float)]))
        elif role == "observer":
            parts.append(observer_initial_state(sys, chi2_0))
        else:
            parts.append(np.zeros(sys.nstates))
    return np.concatenate(parts) if parts else np.zeros(0)


def paper_loop(
    scenario: str | Scenario = "paper",
    *,
    observer: str = "ilo",
    controller: str = "ppb",
    timebase: str = "sampled",
    h: float = 1e-3,
    pade_order: int = DEFAULT_PADE_ORDER,
    robust: str | None = None,
    epsilon: float | None = None,
    substeps: int = 1,
    **blocks,
) -> ct.InterconnectedSystem:
    """Build the paper's closed loop (or a variant) in one call.

    Parameters
    ----------
    scenario : str or Scenario
        ``'paper'`` (default), ``'as-printed'``, a variant name of
        :func:`~ftcblocks.scenarios.scenario_variants`, or a Scenario.
    observer : {'ilo', 'tlo'}
        Improved or traditional learning observer.
    controller : {'ppb', 'backstepping'}
        With or without the prescribed performance bound.
    timebase : {'sampled', 'continuous'}
        Sampled-data model (exact delays, true sgn: the faithful one) or the continuous
        design model (Padé delays, boundary layer by default).
    h : float
        Sample time [s] of the sampled model; Tᵢ must be a whole multiple of it.
    pade_order : int
        Padé order of the continuous observer.
    robust : {'sgn', 'tanh'}, optional
        Robust term; default ``'sgn'`` sampled, ``'tanh'`` continuous (true sgn makes
        adaptive solvers crawl).
    epsilon : float, optional
        Boundary-layer width (default: the scenario's controller gains, 0.05).
    substeps : int
        RK4 sub-steps per sample in the sampled plant.
    **blocks
        Replace any block by role (``plant=``, ``fault=``, ``observer_block=``,
        ``controller_block=``, ``reference=``, ``disturbance=``, ``monitor=``).

    Returns
    -------
    InterconnectedSystem
        The loop, with ``loop.ftc.x0`` set from the scenario.
    """
    sc = get_scenario(scenario)
    if timebase not in TIMEBASES:
        raise ValueError(f"timebase must be one of {TIMEBASES}; got {timebase!r}")
    sc.performance.check_initial_error(sc.initial_error)
    hh = h if timebase == "sampled" else None
    kw = dict(timebase=timebase, h=hh)

    if observer not in ("ilo", "tlo"):
        raise ValueError(f"observer must be 'ilo' or 'tlo'; got {observer!r}")
    if controller not in ("ppb", "backstepping"):
        raise ValueError(f"controller must be 'ppb' or 'backstepping'; got {controller!r}")
    gains = sc.observer_gains if observer == "ilo" else sc.observer_gains.traditional()
    cg = sc.controller_gains
    robust = robust or ("sgn" if timebase == "sampled" else "tanh")
    cg = ControllerGains(
        cg.lambda1, cg.lambda2, cg.nu, robust, cg.epsilon if epsilon is None else epsilon
    )

    unknown = set(blocks) - {
        "plant",
        "fault",
        "observer_block",
        "controller_block",
        "reference",
        "disturbance",
        "monitor",
    }
    if unknown:
        raise ValueError(f"unknown block role(s) {sorted(unknown)}")
    parts = dict(
        plant=blocks.get("plant") or attitude_plant(sc.plant, substeps=substeps, **kw),
        fault=blocks.get("fault") or actuator_fault(sc.fault, J=sc.plant.J, **kw),
        observer=blocks.get("observer_block")
        or learning_observer(gains, plant=sc.plant, pade_order=pade_order, timebase=timebase, h=hh),
        controller=blocks.get("controller_block")
        or (
            ppb_controller(sc.performance, cg, plant=sc.plant, **kw)
            if controller == "ppb"
            else backstepping_controller(cg, plant=sc.plant, **kw)
        ),
        reference=blocks.get("reference") or reference_source(sc.reference, **kw),
        disturbance=blocks.get("disturbance") or disturbance_source(sc.disturbance, **kw),
        monitor=blocks.get("monitor") or tracking_monitor(sc.performance, **kw),
    )
    labels = dict(
        scenario=sc.name,
        observer=observer,
        controller=controller,
        timebase=timebase,
        h=hh,
        robust=robust,
        epsilon=cg.epsilon,
        pade_order=pade_order if timebase == "continuous" else None,
    )
    loop = closed_loop(
        **parts,
        performance=sc.performance,
        enforces_bound=controller == "ppb" and "controller_block" not in blocks,
        name=f"{sc.name}-{observer}-{controller}-{timebase}",
        scenario=sc,
        labels=labels,
    )
    loop.ftc.x0 = loop_initial_state(loop, sc.chi1_0, sc.chi2_0)
    return loop
