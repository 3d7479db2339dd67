"""Scenarios written as TOML files (``ftcblocks simulate --scenario FILE.toml``).

A file starts from a named scenario (``base``, default ``'paper'``) and replaces what it
lists; every value goes through the same dataclass as in Python, so a bad value gets the
same ValueError, prefixed with the file and the table it came from.  An unknown key is
rejected by name, with the keys that are allowed there.  Example (all keys optional)::

    base = "paper"                  # a name of ftcblocks.scenarios.scenario_variants()
    name = "half-thrust"
    description = "Thruster 1 at half effectiveness from t = 5 s"
    chi1_0 = [0.5, 0.15, 1.2]       # initial attitude [rad]
    chi2_0 = [0.5, 1.0, 0.7]        # initial rates [rad/s]
    t_final = 20.0                  # horizon [s]
    truth = "rigid-body"            # the truth plant: "paper" | "rigid-body"
    inertia = [[210, -6, 4], [-6, 400, -8], [4, -8, 210]]   # rigid-body inertia [kg m^2]
    thrust_limit = 30.0             # per-thruster limit (fault.thrust_limit; inf: none)
    actuator_lag = 0.02             # thruster time constant [s] (0: none)
    angle_noise = 1e-4              # attitude noise, 1 sigma per sample [rad]
    rate_noise = 1.4e-3             # rate noise, 1 sigma per sample [rad/s]
    noise_seed = 0
    measurement_delay = 0.004       # [s], a whole number of steps

    [fault]                         # ActuatorFault
    effectiveness = [0.5, 1.0, 1.0, 0.7]
    bias = [2.0, 3.0, 0.0, 0.0]
    onset = [5.0, 0.0, 0.0, 0.0]
    ramp = 0.0

    [plant]                         # PlantModel: inertia, omega0, sigma, J
    [performance]                   # PerformanceFunction: phi0, phi_inf, delta, lower, upper
    [observer_gains]                # LearningObserverGains: q, l1, l2, l3, delay
    [controller_gains]              # ControllerGains: lambda1, lambda2, nu, robust, epsilon

    [reference]                     # kind = "paper" | "constant" | "harmonic"
    kind = "constant"
    value = [0.0, 0.0, 0.0]         # constant: the attitude [rad]

    [disturbance]                   # kind = "paper" | "zero" | "constant" | "harmonic"
    kind = "harmonic"               # offset + cos·cos(ωt + phase) + sin·sin(ωt + phase)
    offset = [0.0, 0.0, 1.0]        # harmonic: the fields of ftcblocks.blocks.sources.Harmonic,
    sin = [1.5, 0.0, 0.0]           # each a scalar or 3 values (0 if left out)
    frequency = [1.0, 0.5, 0.0]

A table's keys are the fields of its dataclass; fields the file leaves out keep the base
scenario's values.  A ``reference`` or ``disturbance`` table replaces the whole signal.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from .blocks.controllers import ControllerGains
from .blocks.faults import ActuatorFault
from .blocks.observers import LearningObserverGains
from .blocks.performance import PerformanceFunction
from .blocks.plant import PlantModel
from .blocks.sources import DisturbanceSignal, Harmonic, ReferenceSignal
from .overrides import did_you_mean
from .scenarios import Scenario, get_scenario, scenario_variants

__all__ = ["load_scenario", "scenario_from_dict", "resolve_scenario", "TOP_LEVEL_KEYS"]

#: Tables holding one parameter dataclass each: table name → dataclass.
_PARAMETER_TABLES = {
    "fault": ActuatorFault,
    "plant": PlantModel,
    "performance": PerformanceFunction,
    "observer_gains": LearningObserverGains,
    "controller_gains": ControllerGains,
}
#: Tables naming a signal (functions of time cannot be written in TOML): kind → builder.
_SIGNAL_KINDS = {
    "reference": {
        "paper": ReferenceSignal.paper,
        "constant": ReferenceSignal.constant,
        "harmonic": ReferenceSignal.from_harmonic,
    },
    "disturbance": {
        "paper": DisturbanceSignal.paper,
        "zero": DisturbanceSignal.zero,
        "constant": DisturbanceSignal.constant,
        "harmonic": DisturbanceSignal.from_harmonic,
    },
}
_HARMONIC_FIELDS = tuple(f.name for f in dataclasses.fields(Harmonic))
#: Scenario fields of the truth plant, the thrusters and the sensors (see :class:`Scenario`).
_HARDWARE_KEYS = (
    "truth",
    "inertia",
    "thrust_limit",
    "actuator_lag",
    "angle_noise",
    "rate_noise",
    "noise_seed",
    "measurement_delay",
)
#: Keys a signal table takes besides ``kind``, by kind.
_SIGNAL_KEYS = {"paper": (), "zero": (), "constant": ("value",), "harmonic": _HARMONIC_FIELDS}
_SCALAR_KEYS = ("base", "name", "description", "chi1_0", "chi2_0", "t_final", *_HARDWARE_KEYS)

#: Every key allowed at the top of a scenario file.
TOP_LEVEL_KEYS = (*_SCALAR_KEYS, *_PARAMETER_TABLES, *_SIGNAL_KINDS)


def table_fields(table: str) -> tuple[str, ...]:
    """The fields a parameter table of a scenario file accepts.

    Parameters
    ----------
    table : str
        One of the parameter tables (``'controller_gains'``, ``'observer_gains'``, ...).
    """
    return tuple(f.name for f in dataclasses.fields(_PARAMETER_TABLES[table]) if f.init)


def _reject_unknown(keys, allowed, where: str) -> None:
    unknown = sorted(set(keys) - set(allowed))
    if unknown:
        raise ValueError(
            f"{where}: unknown key(s) {unknown}; allowed: {', '.join(sorted(allowed))}"
            + did_you_mean(unknown, allowed)
        )


def _check_sizes(table: dict, base_obj, where: str) -> None:
    """Blame a vector of the wrong length on itself, not on a field the file left out.

    A table that gives ``effectiveness`` with 3 values over a base with 4 thrusters would
    otherwise be refused by the dataclass for the base's ``bias`` (4 values), which the
    file does not mention.
    """
    import numpy as np

    for name, value in table.items():
        try:
            given = np.shape(np.asarray(value, dtype=float))
        except (TypeError, ValueError):
            continue  # not numbers: the dataclass says what is wrong
        base_shape = np.shape(getattr(base_obj, name, None))
        if len(given) != 1 or len(base_shape) != 1 or given == base_shape:
            continue  # only a vector's length: other shapes may be another valid form
        left_out = [
            f.name
            for f in dataclasses.fields(base_obj)
            if f.name not in table and np.shape(getattr(base_obj, f.name)) == base_shape
        ]
        if left_out:
            raise ValueError(
                f"{where}: {name} has shape {given}, the base scenario's has {base_shape} "
                f"(like its {', '.join(left_out)}, which the file leaves as they are); give "
                f"{name} {base_shape[0]} values, or give {', '.join(left_out)} with "
                f"{given[0]} too"
            )


def _table(data: dict, key: str, where: str) -> dict:
    table = data[key]
    if not isinstance(table, dict):
        raise ValueError(f"{where}: {key} must be a table ([{key}]); got {table!r}")
    return table


def _signal(data: dict, key: str, where: str):
    table = _table(data, key, where)
    kinds = _SIGNAL_KINDS[key]
    kind = table.get("kind")
    if kind not in kinds:
        raise ValueError(f"{where} [{key}]: kind must be one of {sorted(kinds)}; got {kind!r}")
    _reject_unknown(table, ("kind", *_SIGNAL_KEYS[kind]), f"{where} [{key}] (kind = {kind!r})")
    try:
        if kind == "constant":
            if "value" not in table:
                raise ValueError("kind = 'constant' needs value = [3 numbers]")
            return kinds[kind](table["value"])
        if kind == "harmonic":
            harmonic = Harmonic(**{k: v for k, v in table.items() if k != "kind"})
            return kinds[kind](harmonic, f"harmonic {key} from {where}")
        return kinds[kind]()
    except (TypeError, ValueError) as err:
        raise ValueError(f"{where} [{key}]: {err}") from None


def scenario_from_dict(data: dict[str, Any], *, source: str = "scenario") -> Scenario:
    """Build a Scenario from the contents of a scenario file (see the module docstring).

    Parameters
    ----------
    data : dict
        Parsed TOML: top-level keys :data:`TOP_LEVEL_KEYS`.
    source : str, optional
        Where the data came from, to start error messages with.

    Returns
    -------
    Scenario
        The ``base`` scenario with the listed values replaced.
    """
    _reject_unknown(data, TOP_LEVEL_KEYS, source)
    base_name = data.get("base", "paper")
    if base_name not in scenario_variants():
        raise ValueError(
            f"{source}: base must be one of {sorted(scenario_variants())}; got {base_name!r}"
        )
    base = get_scenario(base_name)
    changes: dict[str, Any] = {}
    try:
        for key in _PARAMETER_TABLES:
            if key in data:
                table = _table(data, key, source)
                _reject_unknown(table, table_fields(key), f"{source} [{key}]")
                _check_sizes(table, getattr(base, key), f"{source} [{key}]")
                try:
                    changes[key] = dataclasses.replace(getattr(base, key), **table)
                except (TypeError, ValueError) as err:
                    raise ValueError(f"{source} [{key}]: {err}") from None
        for key in _SIGNAL_KINDS:
            if key in data:
                changes[key] = _signal(data, key, source)
        for key in _SCALAR_KEYS[1:]:
            if key in data:
                changes[key] = data[key]
        if "name" not in data:
            changes["name"] = Path(source).stem
        return base.with_(**changes)
    except (TypeError, ValueError) as err:
        msg = str(err)
        raise ValueError(msg if msg.startswith(source) else f"{source}: {msg}") from None


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario from a TOML file.

    Parameters
    ----------
    path : str or Path
        The file (schema: :mod:`ftcblocks.scenario_files`).

    Returns
    -------
    Scenario
        The scenario it describes.
    """
    from ._toml import tomllib

    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{path}: not valid TOML: {err}") from None
    except FileNotFoundError:
        raise ValueError(f"scenario file {str(path)!r} does not exist") from None
    return scenario_from_dict(data, source=str(path))


def resolve_scenario(spec: str | Path | Scenario) -> Scenario:
    """A scenario from a preset name, a ``.toml`` file, or a Scenario (returned unchanged).

    Parameters
    ----------
    spec : str, Path or Scenario
        A name of :func:`~ftcblocks.scenarios.scenario_variants`, or a path ending in
        ``.toml``.

    Returns
    -------
    Scenario
        The scenario.
    """
    if isinstance(spec, Scenario):
        return spec
    if isinstance(spec, Path) or str(spec).endswith(".toml"):
        return load_scenario(spec)
    if spec not in scenario_variants():
        raise ValueError(
            f"unknown scenario {spec!r}; give a file ending in .toml or one of "
            f"{sorted(scenario_variants())}"
        )
    return get_scenario(spec)
