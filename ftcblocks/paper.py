"""The paper's closed loop as one call: :func:`paper_loop` builds the loop of Chen et al.

The generic assembly (:mod:`ftcblocks.loop`) knows no paper; this module binds the paper's
scenario, its blocks and their variant names to it.  The paper's loop has seven roles
(:data:`PAPER_ROLES`)::

    reference ─ yd, yd_dot, yd_ddot ─┬─────────────► controller ─ u ─┬─► fault ─ ua ─► plant
    disturbance ─ d ─────────────────┼──► fault, plant               └─► observer
    plant ─ chi1, chi2 ──────────────┴──► controller, observer, monitor
    observer ─ dhat ─► controller;   fault ─ d_l (true lumped disturbance, for judging d̂)
    monitor ─ e, bound, bound_lo, bound_hi (tracking error and the prescribed band)

and outputs :data:`PAPER_OUTPUTS`, then the outputs of any block added or inserted later.
The controller's and observer's nominal model and the fault's true J are bound to the plant
block explicitly (``loop.info.bindings``).
"""

from __future__ import annotations

from collections.abc import Sequence

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from . import names
from .blocks.actuators import actuator_lag, transport_delay
from .blocks.affine_model import MODELS
from .blocks.controllers import (
    SATURATION_MODES,
    ControllerGains,
    backstepping_controller,
    ppb_controller,
)
from .blocks.diagnosis import DiagnosisSettings, fault_diagnosis, reconfiguring_allocator
from .blocks.faults import actuator_fault
from .blocks.monitor import tracking_monitor
from .blocks.observers import DEFAULT_PADE_ORDER, learning_observer, observer_initial_state
from .blocks.plant import attitude_plant
from .blocks.rigid_body import RigidBodyModel, rigid_body_plant
from .blocks.sensors import sensor_noise
from .blocks.sources import disturbance_source, reference_source
from .kernels import kernel_of
from .loop import Insertion, Loop, closed_loop
from .scenarios import Scenario, get_scenario
from .validation import TIMEBASES

__all__ = [
    "PAPER_ROLES",
    "PAPER_OUTPUTS",
    "PLANTS",
    "MODELS",
    "OBSERVERS",
    "CONTROLLERS",
    "paper_loop",
    "scenario_insertions",
    "loop_initial_state",
]

#: The roles of the paper's loop, in the order of the loop's state vector.
PAPER_ROLES = ("plant", "fault", "observer", "controller", "reference", "disturbance", "monitor")

#: Signals the paper's loop outputs, by base name (length 3 unless thrust: m), in this order;
#: blocks added or inserted later follow with all their outputs.  The lists of this module
#: are defined once, in :mod:`ftcblocks.names`, where the commands' ``--help`` reads them.
PAPER_OUTPUTS = names.PAPER_OUTPUTS

#: Plant variants :func:`paper_loop` builds by name.
PLANTS = names.PLANTS
#: Observer variants (improved / traditional learning observer).
OBSERVERS = names.OBSERVERS
#: Controller variants (with / without the prescribed performance bound).
CONTROLLERS = names.CONTROLLERS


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


def scenario_insertions(sc: Scenario, *, timebase: str, h: float | None) -> list[Insertion]:
    """The blocks a scenario's actuator and sensor fields put into the loop.

    - ``actuator_lag`` τ > 0: :func:`~ftcblocks.blocks.actuators.actuator_lag` on ``u`` for the
      fault block only (role ``lag``: the thrusters follow the command with a first-order
      lag; the observer keeps the commanded thrust, which it knows);
    - ``measurement_delay`` > 0: :func:`~ftcblocks.blocks.actuators.transport_delay` on ``chi1``
      and ``chi2`` for the controller and observer (roles ``delay_chi1``, ``delay_chi2``);
    - ``angle_noise`` / ``rate_noise`` > 0: :func:`~ftcblocks.blocks.sensors.sensor_noise` on the
      (delayed) attitude and rates they read (roles ``noise_chi1``, ``noise_chi2``; seeds
      ``noise_seed`` and ``noise_seed + 1``; sampled timebase only).

    The monitor always reads the true attitude, so ``e`` is the true tracking error.

    Parameters
    ----------
    sc : Scenario
        The scenario.
    timebase : {'sampled', 'continuous'}
        The loop's timebase.
    h : float or None
        Sample time [s] (sampled).
    """
    readers = ("controller", "observer")
    out: list[Insertion] = []
    m = sc.plant.n_thrusters
    if sc.actuator_lag > 0:
        lag = actuator_lag(sc.actuator_lag, m, timebase=timebase, h=h, name="lag")
        out.append(Insertion(lag, "u", to="fault", output="u_lag", role="lag"))
    noisy = bool(np.any(sc.angle_noise > 0) or np.any(sc.rate_noise > 0))
    if noisy and timebase != "sampled":
        raise ValueError(
            f"scenario {sc.name!r} has sensor noise, which is drawn per sample: build the "
            "loop with timebase='sampled' (or set angle_noise = rate_noise = 0)"
        )
    for k, sig in enumerate(("chi1", "chi2")):
        source = sig
        if sc.measurement_delay > 0:
            name = f"delay_{sig}"
            block = transport_delay(sc.measurement_delay, 3, timebase=timebase, h=h,
                                    signal=source, output=f"{sig}_del", name=name)  # fmt: skip
            out.append(Insertion(block, source, to=readers, output=f"{sig}_del", role=name))
            source = f"{sig}_del"
        sigma = sc.angle_noise if sig == "chi1" else sc.rate_noise
        if noisy:
            name = f"noise_{sig}"
            block = sensor_noise(3, sigma=sigma, seed=sc.noise_seed + k, h=h, signal=source,
                                 output=f"{sig}_meas", name=name)  # fmt: skip
            out.append(Insertion(block, source, to=readers, output=f"{sig}_meas", role=name))
    return out


def paper_loop(
    scenario: str | Scenario = "paper",
    *,
    plant: str | ct.InputOutputSystem | None = None,
    model: str = "paper",
    saturation: str = "none",
    fault: ct.InputOutputSystem | None = None,
    lock_in_place: bool | None = None,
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
    fdi: bool = False,
    reconfigure: bool = False,
    diagnosis: DiagnosisSettings | None = None,
    exogenous: Sequence[str] = (),
) -> Loop:
    """Build the paper's closed loop (or a variant) in one call.

    Every role of :data:`PAPER_ROLES` is a keyword taking either a variant name or a block of
    one's own with the same signals.

    Parameters
    ----------
    scenario : str or Scenario
        ``'paper'`` (default), ``'as-printed'``, a variant name of
        :func:`~ftcblocks.scenarios.scenario_variants`, or a Scenario.
    plant : {'paper', 'rigid-body'} or block, optional
        The truth plant: the paper's model f (``'paper'``) or the exact rigid body
        (:func:`~ftcblocks.blocks.rigid_body.rigid_body_plant`, the scenario's
        :attr:`~ftcblocks.scenarios.Scenario.truth_inertia`, ω₀ and J).  Default: the
        scenario's ``truth``.
    model : {'paper', 'rigid-body'}
        The nominal model the observer and the controller assume (:data:`MODELS`): the
        paper's f with J u_a as the Euler-angle acceleration (default, the paper's scheme),
        or the exact rigid body in control-affine form χ̈₁ = F + G (J u_a + d)
        (:mod:`ftcblocks.blocks.affine_model`; keys ``model.inertia``, ``model.omega0``,
        ``model.J``, falling back to the truth plant's ``plant.*``).  Either model runs on
        either truth plant.
    saturation : {'none', 'auxiliary'}
        The paper's law, or the saturation-aware law (auxiliary compensator of Chen, Ge &
        Ren 2011, observer fed with sat(u)) at the per-thruster limit ``fault.thrust_limit``.
    fault : block, optional
        Fault block (default: the scenario's :func:`~ftcblocks.blocks.faults.actuator_fault`).
    lock_in_place : bool, optional
        Build the default fault block with the lock-in-place states (each thruster's held
        thrust and locked flag), so that ``fault.stuck`` can be set or dispersed (a campaign
        drawing stuck thrusters); sampled timebase only.  Default: whether the scenario's
        fault schedule has a stuck thruster.  With no thruster stuck the states stay zero and
        the results are those of the block without them, bit for bit.  Not with ``fault=``
        (build that block with :func:`~ftcblocks.blocks.faults.actuator_fault`'s own
        ``lock_in_place``).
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
        Blocks inserted on named signals (see :meth:`Loop.insert`), after the scenario's own
        (:func:`scenario_insertions`: thruster lag, measurement delay, sensor noise).
    fdi : bool, optional
        Add the fault diagnosis (:func:`~ftcblocks.blocks.diagnosis.fault_diagnosis`, role
        ``'diagnosis'``) reading d̂ and u; sampled timebase only.
    reconfigure : bool, optional
        Add the allocator (:func:`~ftcblocks.blocks.diagnosis.reconfiguring_allocator`, role
        ``'allocator'``): on the diagnosis's alarm the fault (the thrusters) reads its
        reallocated ``u_alloc``; the observer keeps the controller's ``u`` (it then
        estimates only what the reallocation leaves uncompensated).  Needs ``fdi=True``.
    diagnosis : DiagnosisSettings, optional
        Tuning of the diagnosis (its defaults if omitted).
    exogenous : sequence of str, optional
        ``('reference', 'disturbance')`` or one of them: those signals become loop inputs
        (see :func:`~ftcblocks.loop.closed_loop` and :mod:`ftcblocks.exogenous`).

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
    plant_name, plant_block = _variant(sc.truth if plant is None else plant, PLANTS, "plant")
    if model not in MODELS:
        raise ValueError(f"model must be one of {MODELS}; got {model!r}")
    if saturation not in SATURATION_MODES:
        raise ValueError(f"saturation must be one of {SATURATION_MODES}; got {saturation!r}")
    # The scenario's nominal rigid body (its inertia tensor, products included).
    nominal = RigidBodyModel(sc.truth_inertia, omega0=sc.plant.omega0, J=sc.plant.J)
    design = dict(model=model, rigid_body=nominal)
    obs_name, obs_block = _variant(observer, OBSERVERS, "observer")
    ctrl_name, ctrl_block = _variant(controller, CONTROLLERS, "controller")
    for role, value in (("fault", fault), ("reference", reference),
                        ("disturbance", disturbance), ("monitor", monitor)):  # fmt: skip
        if value is not None and not isinstance(value, ct.InputOutputSystem):
            raise ValueError(f"{role} must be a python-control block; got {type(value).__name__}")
    if lock_in_place is not None:
        if not isinstance(lock_in_place, (bool, np.bool_)):
            raise ValueError(
                f"lock_in_place must be True or False (or None: the scenario's fault decides); "
                f"got {lock_in_place!r}"
            )
        if fault is not None:
            raise ValueError(
                "lock_in_place applies to the default fault block; with fault= given, build "
                "that block with actuator_fault(..., lock_in_place=...) instead"
            )
        if lock_in_place and timebase != "sampled":
            raise ValueError(
                "lock_in_place=True needs timebase='sampled' (the held thrust is a sampled "
                f"state); got timebase={timebase!r}"
            )
    cg = sc.controller_gains
    robust = robust or ("sgn" if timebase == "sampled" else "tanh")
    cg = ControllerGains(
        cg.lambda1, cg.lambda2, cg.nu, robust, cg.epsilon if epsilon is None else epsilon
    )
    if plant_block is None:
        if plant_name == "paper":
            plant_block = attitude_plant(sc.plant, substeps=substeps, **kw)
        else:
            plant_block = rigid_body_plant(nominal, substeps=substeps, **kw)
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
        fault=fault or actuator_fault(sc.fault, J=sc.plant.J, limit=sc.thrust_limit,
                                      lock_in_place=lock_in_place, **kw),  # fmt: skip
        observer=obs_block,
        controller=ctrl_block,
        reference=reference or reference_source(sc.reference, **kw),
        disturbance=disturbance or disturbance_source(sc.disturbance, **kw),
        monitor=monitor or tracking_monitor(sc.performance, **kw),
    )
    if reconfigure and not fdi:
        raise ValueError("reconfigure=True needs fdi=True (the allocator acts on its alarm)")
    if fdi:
        if timebase != "sampled":
            raise ValueError("fdi=True needs timebase='sampled' (the diagnosis is sampled)")
        parts["diagnosis"] = fault_diagnosis(
            diagnosis,
            observer_gains=sc.observer_gains if obs_name != "tlo" else
            sc.observer_gains.traditional(),
            J=sc.plant.J, h=hh, applied=reconfigure,
        )  # fmt: skip
    if reconfigure:
        parts["allocator"] = reconfiguring_allocator(J=sc.plant.J)
        thrusters = parts["fault"].copy(name=parts["fault"].name)
        m = sc.plant.J.shape[1]
        thrusters.update_names(
            inputs=[lab.replace("u[", "u_alloc[", 1) if lab.startswith("u[") else lab
                    for lab in thrusters.input_labels]  # fmt: skip
        )
        assert sum(lab.startswith("u_alloc[") for lab in thrusters.input_labels) == m
        parts["fault"] = thrusters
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
        fdi=bool(fdi),
        reconfigure=bool(reconfigure),
    )
    # The nominal model reads the truth plant's keys if it has the paper model's; a plant
    # without them (the exact rigid body has no k or sigma) leaves the model the paper's.
    has_model = all(f"{plant_block.name}.{k}" in plant_block.params
                    for k in ("k", "omega0", "sigma", "J"))  # fmt: skip
    model = plant_block.name if has_model else None
    bindings = {
        "controller": {"plant": model},
        "observer": {"plant": model},
        "fault": {"plant": plant_block.name},
    }
    loop = closed_loop(
        **parts,
        insertions=(*scenario_insertions(sc, timebase=timebase, h=hh), *insertions),
        performance=sc.performance,
        enforces_bound=ctrl_name == "ppb",
        name=f"{sc.name}-{labels['observer']}-{labels['controller']}-{timebase}",
        scenario=sc,
        labels=labels,
        outputs=PAPER_OUTPUTS,
        logged=tuple(r for r in parts if r not in PAPER_ROLES),  # diagnosis, allocator
        bindings={r: b for r, b in bindings.items() if kernel_of(parts[r]) is not None},
        exogenous=exogenous,
    )
    loop.info.x0 = loop_initial_state(loop, sc.chi1_0, sc.chi2_0)
    return loop


def loop_initial_state(loop: Loop, chi1_0: ArrayLike, chi2_0: ArrayLike) -> np.ndarray:
    """Initial state of an attitude loop: plant at (χ₁(0), χ₂(0)), observer χ̂₂(0) = χ₂(0).

    :meth:`~ftcblocks.loop.Loop.initial_state` with the conditions ``chi1`` and ``chi2``
    (recorded in ``loop.info.conditions``): every block follows its own rule (the library's
    observers declare χ̂₂(0) = χ₂(0) in their kernels), else starts at zero; only a block
    without a kernel under the role ``'observer'`` (a user's Python block) is started as a
    learning observer is (:func:`~ftcblocks.blocks.observers.observer_initial_state`).

    Parameters
    ----------
    loop : Loop
        A loop made by :func:`~ftcblocks.loop.closed_loop`.
    chi1_0, chi2_0 : array_like, shape (3,)
        Initial attitude [rad] and rates [rad/s].
    """
    conditions = {"chi1": np.asarray(chi1_0, float), "chi2": np.asarray(chi2_0, float)}
    overrides = {}
    obs = loop.info.blocks.get("observer")
    kern = None if obs is None else kernel_of(obs)
    if obs is not None and "observer" not in loop.info.initial and (
        kern is None or kern.initial_state is None
    ):
        overrides["observer"] = observer_initial_state(obs, chi2_0)
    loop.info.conditions = conditions
    return loop.initial_state(overrides, **conditions)
