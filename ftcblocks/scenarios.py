"""Named scenarios: the paper's Section 5 study (:doc:`/model`) and the interpretations it forced.

Every [G] judgement of :doc:`/model` is a field here with its default, so that each interpretation
can be switched one at a time (see :func:`scenario_variants`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike

from ._validation import as_positive_scalar, as_vector
from .controllers import ControllerGains
from .faults import ActuatorFault
from .observers import LearningObserverGains
from .performance import PerformanceFunction
from .plant import LEO_OMEGA0, PlantModel
from .sources import DisturbanceSignal, ReferenceSignal

__all__ = [
    "Scenario",
    "paper_scenario",
    "as_printed_scenario",
    "scenario_variants",
    "SCENARIOS",
    "get_scenario",
]


@dataclass(frozen=True)
class Scenario:
    """Everything that defines one simulation study of the closed loop.

    Parameters
    ----------
    name : str
        Short identifier.
    description : str
        What the scenario is and where its numbers come from.
    chi1_0, chi2_0 : array_like, shape (3,)
        Initial attitude [rad] and rates [rad/s].
    reference : ReferenceSignal
        Desired attitude.
    disturbance : DisturbanceSignal
        External disturbance.
    fault : ActuatorFault
        Actuator fault schedule.
    plant : PlantModel
        The true plant (the controller and observer use it as their nominal model too).
    performance : PerformanceFunction
        The prescribed bound.
    observer_gains : LearningObserverGains
        ILO gains (the TLO uses the same with l₃ = 0).
    controller_gains : ControllerGains
        Λ₁, Λ₂, ν, robust term.
    t_final : float
        Horizon [s].
    """

    name: str
    description: str
    chi1_0: ArrayLike = (0.5, 0.15, 1.2)
    chi2_0: ArrayLike = (0.5, 1.0, 0.7)
    reference: ReferenceSignal = field(default_factory=ReferenceSignal.paper)
    disturbance: DisturbanceSignal = field(default_factory=DisturbanceSignal.paper)
    fault: ActuatorFault = field(default_factory=lambda: ActuatorFault.healthy(4))
    plant: PlantModel = field(default_factory=PlantModel)
    performance: PerformanceFunction = field(default_factory=PerformanceFunction)
    observer_gains: LearningObserverGains = field(default_factory=LearningObserverGains)
    controller_gains: ControllerGains = field(default_factory=ControllerGains)
    t_final: float = 20.0

    def __post_init__(self):
        object.__setattr__(self, "chi1_0", as_vector(self.chi1_0, 3, "chi1_0"))
        object.__setattr__(self, "chi2_0", as_vector(self.chi2_0, 3, "chi2_0"))
        object.__setattr__(self, "t_final", as_positive_scalar(self.t_final, "t_final"))
        if self.fault.n_thrusters != self.plant.n_thrusters:
            raise ValueError(
                f"the fault has {self.fault.n_thrusters} thrusters, the plant's J "
                f"{self.plant.n_thrusters}"
            )

    @property
    def initial_state(self) -> np.ndarray:
        """Plant initial state [χ₁(0), χ₂(0)]."""
        return np.concatenate([self.chi1_0, self.chi2_0])

    @property
    def initial_error(self) -> np.ndarray:
        """e₁(0) = χ₁(0) − y_d(0)."""
        return self.chi1_0 - np.asarray(self.reference.value(0.0))

    def with_(self, **changes) -> Scenario:
        """A copy with fields replaced (``dataclasses.replace``)."""
        return replace(self, **changes)


def paper_scenario() -> Scenario:
    """The paper's Section 5 scenario with the project's [G] defaults (:doc:`/model`).

    Faults read as loss factors: effectiveness Λ = diag(0.5, 1, 1, 0.7), bias
    Δu = [2, 3, 0, 0], active from t = 0; Λ₁ = 0.6 I, Λ₂ = 10 I, ν = 0.5; 20 s.
    """
    return Scenario(
        name="paper",
        description=(
            "Paper Sec. 5: faults read as loss factors, "
            "Lambda = diag(0.5, 1, 1, 0.7), du = [2, 3, 0, 0] from t = 0; "
            "Lambda1 = 0.6 I, Lambda2 = 10 I, nu = 0.5 [G]"
        ),
        fault=ActuatorFault(effectiveness=[0.5, 1.0, 1.0, 0.7], bias=[2.0, 3.0, 0.0, 0.0]),
    )


def as_printed_scenario() -> Scenario:
    """The paper's fault numbers taken literally: effectiveness Λ = diag(0.5, 0, 0, 0.3).

    Thrusters 2 and 3 deliver nothing, rank(JΛ) = 2; the loop leaves the bound
    (:doc:`/model`, interpretation 6).
    """
    return paper_scenario().with_(
        name="as-printed",
        description=(
            "Faults exactly as printed: effectiveness Lambda = diag(0.5, 0, 0, 0.3), "
            "du = [2, 3, 0, 0]; thrusters 2 and 3 deliver nothing"
        ),
        fault=ActuatorFault(effectiveness=[0.5, 0.0, 0.0, 0.3], bias=[2.0, 3.0, 0.0, 0.0]),
    )


def scenario_variants() -> dict[str, Scenario]:
    """The paper scenario and one variant per interpretation the paper forced (:doc:`/model`).

    Returns
    -------
    dict
        ``'paper'``, ``'as-printed'`` (faults literal), ``'alt-bias'`` (Δu = [2, 0, 0, 3]),
        ``'leo-omega0'`` (ω₀ = 1.0312e-3 rad/s), ``'sigma+1'`` (derived sign of f₃'s last
        term).  Halving h is a simulation setting, not a scenario.
    """
    base = paper_scenario()
    return {
        "paper": base,
        "as-printed": as_printed_scenario(),
        "alt-bias": base.with_(
            name="alt-bias",
            description="Bias on the faulty thrusters: du = [2, 0, 0, 3]",
            fault=ActuatorFault([0.5, 1.0, 1.0, 0.7], [2.0, 0.0, 0.0, 3.0]),
        ),
        "leo-omega0": base.with_(
            name="leo-omega0",
            description="Physical LEO orbit rate omega0 = 1.0312e-3 rad/s",
            plant=replace(base.plant, omega0=LEO_OMEGA0),
        ),
        "sigma+1": base.with_(
            name="sigma+1",
            description="Last term of f3 with the derived sign sigma = +1",
            plant=replace(base.plant, sigma=1.0),
        ),
    }


#: Named presets for the command line.
SCENARIOS = {"paper": paper_scenario, "as-printed": as_printed_scenario}


def get_scenario(name: str | Scenario) -> Scenario:
    """Return a scenario by name (``'paper'``, ``'as-printed'``, or a variant name).

    Parameters
    ----------
    name : str or Scenario
        Preset name, or a Scenario returned unchanged.
    """
    if isinstance(name, Scenario):
        return name
    variants = scenario_variants()
    if name not in variants:
        raise ValueError(f"unknown scenario {name!r}; choose one of {sorted(variants)}")
    return variants[name]
