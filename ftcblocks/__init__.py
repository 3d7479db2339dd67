"""ftcblocks: fault-tolerant spacecraft attitude control as python-control blocks.

The main names are available from the package itself::

    import ftcblocks as ftc

    loop = ftc.paper_loop("paper", observer="tlo")
    resp = ftc.simulate(loop, 20.0, engine="fast")

They are imported on first use (PEP 562), so ``import ftcblocks`` stays fast and does not
load python-control, SciPy or matplotlib until a name that needs them is touched.
"""

from __future__ import annotations

import importlib
import inspect
import sys
import types

__version__ = "0.1.0"

#: Public name → module that defines it.  One table, so that a renamed or moved name fails
#: ``tests/test_namespace.py`` instead of failing a user at first use.
_NAMES: dict[str, str] = {
    # assembly
    "paper_loop": "ftcblocks.paper",
    "closed_loop": "ftcblocks.loop",
    "tracking_monitor": "ftcblocks.monitor",
    "loop_initial_state": "ftcblocks.loop",
    "LoopInfo": "ftcblocks.loop",
    # engines and results
    "simulate": "ftcblocks.simulate",
    "trajectory_frame": "ftcblocks.simulate",
    "simulate_batch": "ftcblocks.simulate",
    "BatchResult": "ftcblocks.fastsim",
    "tracking_metrics": "ftcblocks.metrics",
    "SimulationError": "ftcblocks.errors",
    "BoundViolationError": "ftcblocks.errors",
    "SimulationDivergedError": "ftcblocks.errors",
    # blocks and their parameters
    "attitude_plant": "ftcblocks.plant",
    "PlantModel": "ftcblocks.plant",
    "actuator_fault": "ftcblocks.faults",
    "ActuatorFault": "ftcblocks.faults",
    "learning_observer": "ftcblocks.observers",
    "LearningObserverGains": "ftcblocks.observers",
    "ppb_controller": "ftcblocks.controllers",
    "backstepping_controller": "ftcblocks.controllers",
    "ControllerGains": "ftcblocks.controllers",
    "SaturationCompensator": "ftcblocks.controllers",
    "PerformanceFunction": "ftcblocks.performance",
    "reference_source": "ftcblocks.sources",
    "disturbance_source": "ftcblocks.sources",
    "ReferenceSignal": "ftcblocks.sources",
    "DisturbanceSignal": "ftcblocks.sources",
    "Harmonic": "ftcblocks.sources",
    # scenarios
    "Scenario": "ftcblocks.scenarios",
    "get_scenario": "ftcblocks.scenarios",
    "paper_scenario": "ftcblocks.scenarios",
    "scenario_variants": "ftcblocks.scenarios",
    "flight_scenario": "ftcblocks.scenarios",
    "load_scenario": "ftcblocks.scenario_files",
    # linear tools (generic: they take any assembled loop)
    "trim_loop": "ftcblocks.linear",
    "trim_plant": "ftcblocks.linear",
    "OperatingPoint": "ftcblocks.linear",
    "TrimError": "ftcblocks.linear",
    "loop_signals": "ftcblocks.linear",
    "open_loop": "ftcblocks.linear",
    "loop_transfers": "ftcblocks.linear",
    "LoopTransfers": "ftcblocks.linear",
    "frequency_grid": "ftcblocks.linear",
    "classical_margins": "ftcblocks.linear",
    "disk_margin": "ftcblocks.linear",
    "multiloop_disk_margin": "ftcblocks.linear",
    "margin_table": "ftcblocks.linear",
    "snapshot_margins": "ftcblocks.linear",
    "exact_delay_response": "ftcblocks.linear",
    "pade_response": "ftcblocks.linear",
    "DelayResponse": "ftcblocks.linear",
    "delay_margins": "ftcblocks.linear",
    "closed_loop_map": "ftcblocks.linear",
}

__all__ = ["__version__", *_NAMES]


#: Submodules named after their main function: ``ftcblocks.simulate`` is the module
#: ``ftcblocks/simulate.py`` (so ``from ftcblocks import simulate as sim; sim.ENGINES`` and
#: ``from ftcblocks.simulate import trajectory_frame`` work as usual), made callable as its
#: function: ``ftcblocks.simulate(loop, 20.0)`` is ``ftcblocks.simulate.simulate(loop, 20.0)``.
#: Importing the submodule binds it on the package whichever way it is imported, so a plain
#: function there could not stay: the module is what the name has to be.
_CALLABLE_MODULES = frozenset({"simulate"})


class _CallableModule(types.ModuleType):
    """A module that calls its function of the same name."""

    def __call__(self, *args, **kwargs):
        return getattr(self, self.__name__.rpartition(".")[2])(*args, **kwargs)


def _make_callable(module: types.ModuleType) -> types.ModuleType:
    if not isinstance(module, _CallableModule):
        module.__class__ = _CallableModule
        fn = getattr(module, module.__name__.rpartition(".")[2])
        module.__signature__ = inspect.signature(fn)
    return module


class _Package(types.ModuleType):
    def __setattr__(self, name: str, value) -> None:
        if (
            name in _CALLABLE_MODULES
            and isinstance(value, types.ModuleType)
            and value.__name__ == f"{__name__}.{name}"
        ):
            value = _make_callable(value)
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


def __getattr__(name: str):
    module = _NAMES.get(name)
    if module is None:
        raise AttributeError(f"module 'ftcblocks' has no attribute {name!r}")
    mod = importlib.import_module(module)
    if name in _CALLABLE_MODULES:
        return _make_callable(mod)
    value = getattr(mod, name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_NAMES))
