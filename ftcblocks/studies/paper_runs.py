"""The runs of the paper reproduction: which loops, and simulating them.

A *variant* is one interpretation the paper forced (spec §7): a scenario of
:func:`~ftcblocks.scenarios.scenario_variants` or, for ``'h-half'``, the paper scenario at
half the sample time.  Each variant is run with the four loops the paper compares
(ILO/TLO × PPB/without PPB).
"""

from __future__ import annotations

import importlib
import sys
import time
from dataclasses import dataclass

import pandas as pd
from tqdm.auto import tqdm

from ..errors import SimulationError
from ..loop import paper_loop
from ..scenarios import scenario_variants
from ..simulate import simulate, trajectory_frame

__all__ = [
    "VARIANTS",
    "COMBOS",
    "Case",
    "RunResult",
    "default_engine",
    "study_cases",
    "run_cases",
    "H_DEFAULT",
    "H_HALF",
]

#: Sample time of the sampled-data model [s] (Tᵢ = 0.02 s is 20 steps).
H_DEFAULT = 1e-3
#: Halved sample time of the ``'h-half'`` variant [s] (Tᵢ = 40 steps).
H_HALF = 5e-4

#: Interpretation variants besides the paper's defaults, in report order.
VARIANTS = ("as-printed", "alt-bias", "leo-omega0", "sigma+1", "h-half")

#: (observer, controller) pairs run for every variant.
COMBOS = (("ilo", "ppb"), ("tlo", "ppb"), ("ilo", "backstepping"), ("tlo", "backstepping"))


@dataclass(frozen=True)
class Case:
    """One closed-loop run of the study.

    Parameters
    ----------
    variant : str
        ``'paper'`` or one of :data:`VARIANTS`.
    observer : {'ilo', 'tlo'}
        Learning observer.
    controller : {'ppb', 'backstepping'}
        With or without the prescribed performance bound.
    """

    variant: str
    observer: str
    controller: str

    @property
    def scenario(self) -> str:
        """Scenario name of :func:`~ftcblocks.scenarios.scenario_variants`."""
        return "paper" if self.variant == "h-half" else self.variant

    @property
    def h(self) -> float:
        """Sample time [s]."""
        return H_HALF if self.variant == "h-half" else H_DEFAULT

    @property
    def label(self) -> str:
        """Short human-readable name, e.g. ``'paper ILO PPB'``."""
        ctrl = "PPB" if self.controller == "ppb" else "without PPB"
        return f"{self.variant} {self.observer.upper()} {ctrl}"


@dataclass
class RunResult:
    """A finished run.

    Parameters
    ----------
    case : Case
        What was run.
    frame : DataFrame
        Trajectory (:func:`~ftcblocks.simulate.trajectory_frame`), up to the stop if any.
    violation : SimulationError or None
        Why the run stopped early (bound lost or diverged), None if it ran to the end.
    wall_s : float
        Wall-clock time of the simulation [s].
    """

    case: Case
    frame: pd.DataFrame
    violation: SimulationError | None
    wall_s: float

    @property
    def stopped(self) -> bool:
        """True if the run ended before its horizon."""
        return self.violation is not None


def default_engine() -> str:
    """``'fast'`` when :mod:`ftcblocks.fastsim` imports, else ``'control'``."""
    try:
        importlib.import_module("ftcblocks.fastsim")
    except ImportError:
        return "control"
    return "fast"


def study_cases(variants: tuple[str, ...] = VARIANTS) -> list[Case]:
    """The paper's four loops, then the same four for each variant.

    Parameters
    ----------
    variants : tuple of str
        Names from :data:`VARIANTS` (``'paper'`` is always included, first).
    """
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        raise ValueError(f"unknown variant(s) {unknown}; choose from {list(VARIANTS)}")
    known = set(scenario_variants()) | {"h-half"}
    assert set(VARIANTS) <= known, "VARIANTS out of sync with scenario_variants()"
    order = ("paper",) + tuple(v for v in VARIANTS if v in variants)
    return [Case(v, obs, ctrl) for v in order for obs, ctrl in COMBOS]


def run_cases(
    cases: list[Case], t_final: float, *, engine: str, progress: bool | None = None
) -> dict[Case, RunResult]:
    """Simulate every case to ``t_final``; runs that leave the bound or diverge are kept,
    truncated at the last good sample, with the reason.

    Parameters
    ----------
    cases : list of Case
        Runs to do.
    t_final : float
        Horizon [s].
    engine : {'control', 'fast'}
        Simulation engine of :func:`~ftcblocks.simulate.simulate`.
    progress : bool, optional
        Show a tqdm bar; None (default) shows it only when stderr is a terminal.

    Returns
    -------
    dict
        Case → :class:`RunResult`, in the order of ``cases``.
    """
    show = sys.stderr.isatty() if progress is None else bool(progress)
    results = {}
    for case in tqdm(cases, desc="reproduce", unit="run", disable=not show):
        loop = paper_loop(
            case.scenario,
            observer=case.observer,
            controller=case.controller,
            timebase="sampled",
            h=case.h,
        )
        start = time.perf_counter()
        resp = simulate(loop, t_final, engine=engine, on_violation="truncate")
        results[case] = RunResult(
            case, trajectory_frame(resp), resp.violation, time.perf_counter() - start
        )
    return results
