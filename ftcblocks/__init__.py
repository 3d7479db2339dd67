"""ftcblocks: fault-tolerant spacecraft attitude control as python-control blocks.

The main names are available from the package itself::

    import ftcblocks as ftc

    loop = ftc.paper_loop("paper", observer="tlo")
    resp = ftc.simulate(loop, 20.0)

They are imported on first use (PEP 562), so ``import ftcblocks`` stays fast and does not
load python-control, SciPy or matplotlib until a name that needs them is touched.
"""

from __future__ import annotations

import importlib
import sys
import types

from . import _moved

__version__ = "0.1.0"

#: Public name → module that defines it.  One table, so that a renamed or moved name fails
#: ``tests/test_namespace.py`` instead of failing a user at first use.
_NAMES: dict[str, str] = {
    # assembly
    "paper_loop": "ftcblocks.paper",
    "closed_loop": "ftcblocks.loop",
    "tracking_monitor": "ftcblocks.blocks.monitor",
    "loop_initial_state": "ftcblocks.paper",
    "LoopInfo": "ftcblocks.loop",
    # engines and results
    "simulate": "ftcblocks.engines.api",
    "trajectory_frame": "ftcblocks.engines.api",
    "simulate_batch": "ftcblocks.engines.api",
    "BatchResult": "ftcblocks.engines.core",
    "tracking_metrics": "ftcblocks.metrics",
    "SimulationError": "ftcblocks.errors",
    "BoundViolationError": "ftcblocks.errors",
    "SimulationDivergedError": "ftcblocks.errors",
    # blocks and their parameters
    "attitude_plant": "ftcblocks.blocks.plant",
    "PlantModel": "ftcblocks.blocks.plant",
    "actuator_fault": "ftcblocks.blocks.faults",
    "ActuatorFault": "ftcblocks.blocks.faults",
    "learning_observer": "ftcblocks.blocks.observers",
    "LearningObserverGains": "ftcblocks.blocks.observers",
    "ppb_controller": "ftcblocks.blocks.controllers",
    "backstepping_controller": "ftcblocks.blocks.controllers",
    "ControllerGains": "ftcblocks.blocks.controllers",
    "SaturationCompensator": "ftcblocks.blocks.controllers",
    "PerformanceFunction": "ftcblocks.blocks.performance",
    "reference_source": "ftcblocks.blocks.sources",
    "disturbance_source": "ftcblocks.blocks.sources",
    "ReferenceSignal": "ftcblocks.blocks.sources",
    "DisturbanceSignal": "ftcblocks.blocks.sources",
    "Harmonic": "ftcblocks.blocks.sources",
    # fault diagnosis and reconfiguration
    "fault_diagnosis": "ftcblocks.blocks.diagnosis",
    "DiagnosisSettings": "ftcblocks.blocks.diagnosis",
    "reconfiguring_allocator": "ftcblocks.blocks.diagnosis",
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


_moved.install()  # old module paths (ftcblocks.fastsim, ftcblocks.simulate, ...) still import


class _Package(types.ModuleType):
    def __setattr__(self, name: str, value) -> None:
        # Importing an old module path (``from ftcblocks.simulate import simulate``) binds
        # it on the package; the package's names stay the functions they are.
        if name in _NAMES and isinstance(value, _moved._MovedModule):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


def __getattr__(name: str):
    module = _NAMES.get(name)
    if module is None:
        raise AttributeError(f"module 'ftcblocks' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_NAMES))
