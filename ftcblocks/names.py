"""The names that arguments and the command's options choose from, defined once.

Each tuple here is the one definition of its list: the module it belongs to re-exports it
(:data:`ftcblocks.paper.PLANTS` is :data:`PLANTS`) and checks its arguments against it, and
the sub-commands of ``ftcblocks`` read it for their ``choices``.  This module imports only
the standard library, so that every sub-command's ``--help`` and argument errors import
nothing heavy (no python-control, numba, pandas, SciPy or matplotlib).
"""

from __future__ import annotations

__all__ = [
    "MODELS",
    "PLANTS",
    "OBSERVERS",
    "COMBOS",
    "TIMEBASES",
    "CONTROLLERS",
    "PAPER_OUTPUTS",
    "ROBUST_TERMS",
    "SATURATION_MODES",
    "ENGINE_CAPABILITIES",
    "ENGINES",
    "DEPRECATED_ENGINES",
    "SCENARIO_NAMES",
]

#: Nominal models the exact-model blocks take by name
#: (:data:`ftcblocks.blocks.affine_model.MODELS`).
MODELS = ("paper", "rigid-body")
#: Plant variants :func:`~ftcblocks.paper.paper_loop` builds by name
#: (:data:`ftcblocks.paper.PLANTS`).
PLANTS = ("paper", "rigid-body")
#: Observer variants (improved / traditional learning observer).
OBSERVERS = ("ilo", "tlo")
#: Controller variants (with / without the prescribed performance bound).
CONTROLLERS = ("ppb", "backstepping")
#: The two timebases of a block (:data:`ftcblocks.validation.TIMEBASES`).
TIMEBASES = ("continuous", "sampled")
#: (observer, controller) pairs the paper compares, in its order.
COMBOS = (("ilo", "ppb"), ("tlo", "ppb"), ("ilo", "backstepping"), ("tlo", "backstepping"))

#: Signals the paper's loop outputs, by base name (length 3 unless thrust: m), in this order;
#: blocks added or inserted later follow with all their outputs
#: (:data:`ftcblocks.paper.PAPER_OUTPUTS`).
PAPER_OUTPUTS = (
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

#: Robust terms of the controllers: ``'sgn'`` (true sign) and ``'tanh'`` (boundary layer
#: tanh(z₂/ε)).
ROBUST_TERMS = ("sgn", "tanh")
#: Saturation handling of the controllers: the paper's law, or the auxiliary compensator.
SATURATION_MODES = ("none", "auxiliary")

#: What each engine can do, in one place: ``batch`` (runs
#: :func:`~ftcblocks.engines.api.simulate_batch`), ``matrices`` (a batch may disperse matrix
#: parameters such as ``plant.J``), ``parallel`` (a batch's runs are spread over threads),
#: ``python_blocks`` (runs a diagram with a block that has no kernel: the compiled engine by
#: handing it to the interpreter).
ENGINE_CAPABILITIES: dict[str, dict[str, bool]] = {
    "compiled": dict(batch=True, matrices=True, parallel=True, python_blocks=True),
    "interpreted": dict(batch=True, matrices=True, parallel=False, python_blocks=True),
    "control": dict(batch=False, matrices=False, parallel=False, python_blocks=True),
}
#: Engines of :func:`~ftcblocks.engines.api.simulate`, the default first.
ENGINES = tuple(ENGINE_CAPABILITIES)
#: Former engine names, accepted (with a DeprecationWarning) for one release: name → the
#: engine it runs now.
DEPRECATED_ENGINES = {"fast": "compiled"}

#: Names of the scenario presets, the keys of :func:`ftcblocks.scenarios.scenario_variants`
#: in its order: the paper's scenario, one variant per interpretation the paper forced, and
#: the flight scenario.
SCENARIO_NAMES = ("paper", "as-printed", "alt-bias", "leo-omega0", "sigma+1", "flight")
