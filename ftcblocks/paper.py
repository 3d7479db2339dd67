"""The paper's closed loop as one call: :func:`paper_loop` builds the loop of Chen et al.

The generic assembly (:mod:`ftcblocks.loop`) knows no paper; this module binds the paper's
scenario, its blocks and their variant names to it.
"""

from __future__ import annotations

from collections.abc import Sequence

import control as ct

from ._validation import TIMEBASES
from .affine_model import MODELS
from .controllers import (
    SATURATION_MODES,
    ControllerGains,
    backstepping_controller,
    ppb_controller,
)
from .faults import actuator_fault
from .loop import Insertion, Loop, closed_loop, loop_initial_state
from .monitor import tracking_monitor
from .observers import DEFAULT_PADE_ORDER, learning_observer
from .plant import attitude_plant
from .rigid_body import RigidBodyModel, rigid_body_plant
from .scenarios import Scenario, get_scenario
from .sources import disturbance_source, reference_source

__all__ = ["PLANTS", "MODELS", "OBSERVERS", "CONTROLLERS", "paper_loop"]

#: Plant variants :func:`paper_loop` builds by name.
PLANTS = ("paper", "rigid-body")
#: Observer variants (improved / traditional learning observer).
OBSERVERS = ("ilo", "tlo")
#: Controller variants (with / without the prescribed performance bound).
CONTROLLERS = ("ppb", "backstepping")


def _variant(value, valid: tuple, role: str):
    """(name, None) for a variant name, (None, block) for a block."""
    if isinstance(value, str):
        if value not in valid:
            raise ValueError(f"{role} must be one of {valid} or a block; got {value!r}")
        return value, None
    if not isinstance(value, ct.InputOutputSystem):
        raise ValueError(
            f"{role} must be one of {valid} or a python-control block; got {type(value).__name__}"
        )
    return None, value


def paper_loop(
    scenario: str | Scenario = "paper",
    *,
    plant: str | ct.InputOutputSystem = "paper",
    model: str = "paper",
    saturation: str = "none",
    fault: ct.InputOutputSystem | None = None,
    observer: str | ct.InputOutputSystem = "ilo",
    controller: str | ct.InputOutputSystem = "ppb",
    reference: ct.InputOutputSystem | None = None,
    disturbance: ct.InputOutputSystem | None = None,
    monitor: ct.InputOutputSystem | None = None,
    timebase: str = "sampled",
    h: float = 1e-3,
    pade_order: int = DEFAULT_PADE_ORDER,
    robust: str | None = None,
    epsilon: float | None = None,
    substeps: int = 1,
    insertions: Sequence[Insertion] = (),
) -> Loop:
    """Build the paper's closed loop (or a variant) in one call.

    Every role of :data:`ROLES` is a keyword taking either a variant name or a block of
    one's own with the same signals.

    Parameters
    ----------
    scenario : str or Scenario
        ``'paper'`` (default), ``'as-printed'``, a variant name of
        :func:`~ftcblocks.scenarios.scenario_variants`, or a Scenario.
    plant : {'paper', 'rigid-body'} or block
        The truth plant: the paper's model f (``'paper'``) or the exact rigid body
        (:func:`~ftcblocks.rigid_body.rigid_body_plant`, principal inertias, ω₀ and J of the
        scenario).
    model : {'paper', 'rigid-body'}
        The nominal model the observer and the controller assume (:data:`MODELS`): the
        paper's f with J u_a as the Euler-angle acceleration (default, the paper's scheme),
        or the exact rigid body in control-affine form χ̈₁ = F + G (J u_a + d)
        (:mod:`ftcblocks.affine_model`; keys ``model.inertia``, ``model.omega0``,
        ``model.J``, falling back to the truth plant's ``plant.*``).  Either model runs on
        either truth plant.
    saturation : {'none', 'auxiliary'}
        The paper's law, or the saturation-aware law (auxiliary compensator of Chen, Ge &
        Ren 2011, observer fed with sat(u)) at the per-thruster limit ``fault.thrust_limit``.
    fault : block, optional
        Fault block (default: the scenario's :func:`~ftcblocks.faults.actuator_fault`).
    observer : {'ilo', 'tlo'} or block
        Improved or traditional learning observer.
    controller : {'ppb', 'backstepping'} or block
        With or without the prescribed performance bound.
    reference, disturbance, monitor : block, optional
        Replacements for the scenario's sources and the tracking monitor.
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
    insertions : sequence of Insertion, optional
        Blocks inserted on named signals (see :meth:`Loop.insert`).

    Returns
    -------
    Loop
        The loop, with ``loop.info.x0`` set from the scenario.
    """
    sc = get_scenario(scenario)
    if timebase not in TIMEBASES:
        raise ValueError(f"timebase must be one of {TIMEBASES}; got {timebase!r}")
    sc.performance.check_initial_error(sc.initial_error)
    hh = h if timebase == "sampled" else None
    kw = dict(timebase=timebase, h=hh)
    plant_name, plant_block = _variant(plant, PLANTS, "plant")
    if model not in MODELS:
        raise ValueError(f"model must be one of {MODELS}; got {model!r}")
    if saturation not in SATURATION_MODES:
        raise ValueError(f"saturation must be one of {SATURATION_MODES}; got {saturation!r}")
    design = dict(model=model, rigid_body=RigidBodyModel.from_plant_model(sc.plant))
    obs_name, obs_block = _variant(observer, OBSERVERS, "observer")
    ctrl_name, ctrl_block = _variant(controller, CONTROLLERS, "controller")
    for role, value in (("fault", fault), ("reference", reference),
                        ("disturbance", disturbance), ("monitor", monitor)):  # fmt: skip
        if value is not None and not isinstance(value, ct.InputOutputSystem):
            raise ValueError(f"{role} must be a python-control block; got {type(value).__name__}")
    cg = sc.controller_gains
    robust = robust or ("sgn" if timebase == "sampled" else "tanh")
    cg = ControllerGains(
        cg.lambda1, cg.lambda2, cg.nu, robust, cg.epsilon if epsilon is None else epsilon
    )
    if plant_block is None:
        if plant_name == "paper":
            plant_block = attitude_plant(sc.plant, substeps=substeps, **kw)
        else:
            plant_block = rigid_body_plant(design["rigid_body"], substeps=substeps, **kw)
    if obs_block is None:
        gains = sc.observer_gains if obs_name == "ilo" else sc.observer_gains.traditional()
        obs_block = learning_observer(
            gains, plant=sc.plant, pade_order=pade_order, timebase=timebase, h=hh,
            saturated_input=saturation == "auxiliary", **design,
        )  # fmt: skip
    if ctrl_block is None:
        ctrl_block = (
            ppb_controller(sc.performance, cg, plant=sc.plant, saturation=saturation, **design,
                           **kw)
            if ctrl_name == "ppb"
            else backstepping_controller(cg, plant=sc.plant, saturation=saturation, **design,
                                         **kw)
        )  # fmt: skip
    parts = dict(
        plant=plant_block,
        fault=fault or actuator_fault(sc.fault, J=sc.plant.J, **kw),
        observer=obs_block,
        controller=ctrl_block,
        reference=reference or reference_source(sc.reference, **kw),
        disturbance=disturbance or disturbance_source(sc.disturbance, **kw),
        monitor=monitor or tracking_monitor(sc.performance, **kw),
    )
    labels = dict(
        scenario=sc.name,
        plant=plant_name or plant_block.name,
        model=model,
        saturation=saturation,
        observer=obs_name or obs_block.name,
        controller=ctrl_name or ctrl_block.name,
        timebase=timebase,
        h=hh,
        robust=robust,
        epsilon=cg.epsilon,
        pade_order=pade_order if timebase == "continuous" else None,
    )
    loop = closed_loop(
        **parts,
        insertions=insertions,
        performance=sc.performance,
        enforces_bound=ctrl_name == "ppb",
        name=f"{sc.name}-{labels['observer']}-{labels['controller']}-{timebase}",
        scenario=sc,
        labels=labels,
    )
    loop.info.x0 = loop_initial_state(loop, sc.chi1_0, sc.chi2_0)
    return loop
