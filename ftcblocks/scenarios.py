"""Named scenarios: the paper's Section 5 study (:doc:`/model`) and the interpretations it forced.

Every [G] judgement of :doc:`/model` is a field here with its default, so that each interpretation
can be switched one at a time (see :func:`scenario_variants`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike

from ._validation import as_positive_scalar, as_vector
from .blocks.controllers import ControllerGains
from .blocks.faults import ActuatorFault
from .blocks.observers import LearningObserverGains
from .blocks.performance import PerformanceFunction
from .blocks.plant import LEO_OMEGA0, PlantModel
from .blocks.sources import DisturbanceSignal, ReferenceSignal
from .names import PLANTS, SCENARIO_NAMES

__all__ = [
    "Scenario",
    "paper_scenario",
    "as_printed_scenario",
    "scenario_variants",
    "SCENARIOS",
    "get_scenario",
    "flight_scenario",
    "TRUTH_PLANTS",
    "FLIGHT_INERTIA",
]

#: Truth plants a scenario can name (:attr:`Scenario.truth`).
TRUTH_PLANTS = PLANTS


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
    thrust_limit : float or array_like, shape (m,), optional
        Magnitude limit of each thruster's delivered thrust (the fault block's
        ``fault.thrust_limit``; ``inf``, the default: unlimited, the paper's assumption).
    truth : {'paper', 'rigid-body'}, optional
        The truth plant :func:`~ftcblocks.paper.paper_loop` builds unless told otherwise.
    inertia : array_like, shape (3, 3), optional
        Inertia tensor of the rigid-body truth, products of inertia allowed [kg m²] (None:
        ``diag(plant.inertia)``).
    actuator_lag : float, optional
        Time constant τ of a first-order thruster lag between the command and the thrust
        [s] (0: none).  The observer keeps reading the commanded thrust.
    angle_noise, rate_noise : float or array_like, shape (3,), optional
        Standard deviation per sample of white noise on the measured attitude [rad] and
        rates [rad/s] that the controller and observer read (0: exact).
    noise_seed : int, optional
        Seed of the sensor noise (the rate channel uses ``noise_seed + 1``).
    measurement_delay : float, optional
        Delay of the measured attitude and rates [s], a whole multiple of the sample time
        (0: none).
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
    thrust_limit: ArrayLike = np.inf
    truth: str = "paper"
    inertia: ArrayLike | None = None
    actuator_lag: float = 0.0
    angle_noise: ArrayLike = 0.0
    rate_noise: ArrayLike = 0.0
    noise_seed: int = 0
    measurement_delay: float = 0.0

    def __post_init__(self):
        self._check_flight_fields()
        object.__setattr__(self, "chi1_0", as_vector(self.chi1_0, 3, "chi1_0"))
        object.__setattr__(self, "chi2_0", as_vector(self.chi2_0, 3, "chi2_0"))
        object.__setattr__(self, "t_final", as_positive_scalar(self.t_final, "t_final"))
        if self.fault.n_thrusters != self.plant.n_thrusters:
            raise ValueError(
                f"the fault has {self.fault.n_thrusters} thrusters, the plant's J "
                f"{self.plant.n_thrusters}"
            )

    def _check_flight_fields(self):
        m = self.plant.n_thrusters
        limit = np.broadcast_to(np.asarray(self.thrust_limit, dtype=float), (m,)).copy()
        if np.any(np.isnan(limit)) or np.any(limit <= 0):
            raise ValueError(
                f"thrust_limit must be > 0 per thruster (inf for none); got {self.thrust_limit!r}"
            )
        object.__setattr__(self, "thrust_limit", limit)
        if self.truth not in TRUTH_PLANTS:
            raise ValueError(f"truth must be one of {TRUTH_PLANTS}; got {self.truth!r}")
        if self.inertia is not None:
            from .blocks.rigid_body import validate_inertia

            object.__setattr__(self, "inertia", validate_inertia(self.inertia, name="inertia"))
        for key in ("actuator_lag", "measurement_delay"):
            v = float(getattr(self, key))
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"{key} must be a time >= 0 [s] (0: none); got {v!r}")
            object.__setattr__(self, key, v)
        for key in ("angle_noise", "rate_noise"):
            object.__setattr__(self, key, as_vector(getattr(self, key), 3, key, nonnegative=True))
        seed = self.noise_seed
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"noise_seed must be an integer >= 0; got {seed!r}")

    @property
    def truth_inertia(self) -> np.ndarray:
        """The rigid-body truth's inertia tensor (``inertia``, else diag(plant.inertia))."""
        return np.diag(self.plant.inertia) if self.inertia is None else np.asarray(self.inertia)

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


#: Inertia tensor of the flight scenario [kg m²]: moments (210, 400, 210) and products of
#: inertia of 1.5-4 % of them (a small satellite's as-built tensor differs from its design
#: axes by a few percent: harness, propellant, deployables).  The paper's (200, 400, 200) is
#: a flat plate (I_y = I_x + I_z, the triangle-inequality limit), which no body with products
#: of inertia can keep; 5 % is added to I_x and I_z.
FLIGHT_INERTIA = np.array([[210.0, -6.0, 4.0], [-6.0, 400.0, -8.0], [4.0, -8.0, 210.0]])


def flight_scenario() -> Scenario:
    """The paper's Section 5 case on flight-like physics and hardware.

    Every value and its reason:

    - truth ``'rigid-body'`` with :data:`FLIGHT_INERTIA` (products of inertia 1.5-4 % of
      the moments, the size of a small satellite's as-built tensor against its design
      axes); the design model (``plant.inertia``) takes its diagonal (210, 400, 210), the
      paper's flat plate made physical;
    - ``thrust_limit`` 30 thrust units per thruster: the healthy paper-model run asks at
      most about 21 units (``max_abs_u``), and thrusters are sized with about 50 % margin
      over the nominal manoeuvre's peak demand; the faults' effectiveness losses eat into
      that margin, as they would in flight;
    - ``actuator_lag`` 20 ms: the thrust rise time of small cold-gas and monopropellant
      thrusters (valve opening plus chamber pressure build-up) is 10-50 ms; 20 ms is
      the middle of that range;
    - ``angle_noise`` 1e-4 rad (about 20 arcsec, 1σ) on every axis: a small-satellite star
      tracker reaches 5-10 arcsec across its boresight and 30-60 arcsec about it; drawn
      white at the loop rate (a real tracker reports at 1-10 Hz and is fused with the gyro,
      which this does not model);
    - ``rate_noise`` 1.4e-3 rad/s (1σ per 1 ms sample): white rate noise of a navigation-
      grade MEMS gyro with an angle random walk of 0.15 °/√h (4.4e-5 rad/√s), sampled at
      1 kHz: σ = ARW/√h;
    - ``measurement_delay`` 4 ms on attitude and rates: sensor processing and bus latency of
      a few ms (a whole number of 1 ms steps);
    - the paper's faults (loss-factor reading), reference, disturbance, gains and bound.
    """
    base = paper_scenario()
    return base.with_(
        name="flight",
        description=(
            "Paper Sec. 5 case on a rigid body with products of inertia (1.5-4 %), "
            "thrust limit 30, 20 ms thruster lag, 4 ms measurement delay, "
            "star-tracker noise 1e-4 rad and gyro noise 1.4e-3 rad/s per 1 ms sample"
        ),
        truth="rigid-body",
        plant=replace(base.plant, inertia=np.diag(FLIGHT_INERTIA)),
        inertia=FLIGHT_INERTIA,
        thrust_limit=30.0,
        actuator_lag=0.02,
        angle_noise=1e-4,
        rate_noise=1.4e-3,
        measurement_delay=0.004,
    )


def scenario_variants() -> dict[str, Scenario]:
    """The paper scenario and one variant per interpretation the paper forced (:doc:`/model`).

    Returns
    -------
    dict
        ``'paper'``, ``'as-printed'`` (faults literal), ``'alt-bias'`` (Δu = [2, 0, 0, 3]),
        ``'leo-omega0'`` (ω₀ = 1.0312e-3 rad/s), ``'sigma+1'`` (derived sign of f₃'s last
        term), ``'flight'`` (:func:`flight_scenario`).  Halving h is a simulation
        setting, not a scenario.
    """
    base = paper_scenario()
    # Keyed by the names of ftcblocks.names (one list, which the commands' --help reads);
    # each scenario carries its name, which the tests hold to its key.
    variants = (
        base,
        as_printed_scenario(),
        base.with_(
            name="alt-bias",
            description="Bias on the faulty thrusters: du = [2, 0, 0, 3]",
            fault=ActuatorFault([0.5, 1.0, 1.0, 0.7], [2.0, 0.0, 0.0, 3.0]),
        ),
        base.with_(
            name="leo-omega0",
            description="Physical LEO orbit rate omega0 = 1.0312e-3 rad/s",
            plant=replace(base.plant, omega0=LEO_OMEGA0),
        ),
        base.with_(
            name="sigma+1",
            description="Last term of f3 with the derived sign sigma = +1",
            plant=replace(base.plant, sigma=1.0),
        ),
        flight_scenario(),
    )
    return dict(zip(SCENARIO_NAMES, variants, strict=True))


#: Named presets for the command line.
SCENARIOS = {
    "paper": paper_scenario,
    "as-printed": as_printed_scenario,
    "flight": flight_scenario,
}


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
