"""The runs of the paper reproduction: which loops, and simulating them.

A *variant* is one interpretation the paper forced (:doc:`/model`): a scenario of
:func:`~ftcblocks.scenarios.scenario_variants` or, for ``'h-half'``, the paper scenario at
half the sample time.  Each variant is run with the four loops the paper compares
(ILO/TLO × PPB/without PPB).
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from ..engines.api import (
    BATCH_ENGINES,
    ENGINE_CAPABILITIES,
    resolve_engine,
    simulate,
    simulate_batch,
    trajectory_frame,
)
from ..errors import SimulationError
from ..names import COMBOS  # (observer, controller) pairs run for every variant
from ..paper import paper_loop
from ..runrules import kept_sample_count
from ..scenarios import scenario_variants

__all__ = [
    "VARIANTS",
    "COMBOS",
    "Case",
    "RunResult",
    "default_engine",
    "study_cases",
    "case_loop",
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
        Trajectory (:func:`~ftcblocks.engines.api.trajectory_frame`), up to the stop if any.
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


#: Engines whose runs are simulated in batches (one per diagram).
BATCHED = BATCH_ENGINES


def default_engine() -> str:
    """The studies' engine: ``'compiled'`` (the interpreter runs a diagram with a Python block)."""
    return "compiled"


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


def case_loop(case: Case):
    """The loop of one case (its scenario, observer, controller, sample time).

    Parameters
    ----------
    case : Case
        From :func:`study_cases`.
    """
    return paper_loop(
        case.scenario,
        observer=case.observer,
        controller=case.controller,
        timebase="sampled",
        h=case.h,
    )


def _param_diff(base: dict, other: dict, *, matrices: bool = False) -> dict | None:
    """Parameters of ``other`` that differ from ``base``, or None if they are not batchable
    (different keys, or a differing matrix when ``matrices`` is False: an engine whose
    batches cannot disperse a matrix, see ``ENGINE_CAPABILITIES``)."""
    if set(base) != set(other):
        return None
    diff = {}
    for key, val in other.items():
        a, b = np.asarray(base[key], float), np.asarray(val, float)
        if a.shape != b.shape:
            return None
        if not np.array_equal(a, b):
            if a.ndim > 1 and not matrices:
                return None
            diff[key] = b
    return diff


def _batch_frame(batch, b: int) -> pd.DataFrame:
    """Run ``b`` of a BatchResult as a trajectory frame, cut where simulate() would cut it."""
    # Built from the arrays rather than BatchResult.response(), which needs recorded states.
    frame = pd.DataFrame(batch.outputs[:, :, b], columns=list(batch.output_labels))
    frame.insert(0, "time", batch.time)
    err = batch.errors[b]
    if err is None:
        return frame
    # The truncation rule simulate(on_violation='truncate') applies.
    kept = kept_sample_count(batch.time, err.time, batch.timebase == "sampled")
    return frame.iloc[:kept].reset_index(drop=True)


def _batches(cases: list[Case], *, matrices: bool = False) -> list[list[Case]]:
    """Group cases that share a diagram (controller, sample time) and differ only in
    batchable parameters; a case that cannot join its group runs alone."""
    groups: dict[tuple[str, float], list[Case]] = {}
    for case in cases:
        groups.setdefault((case.controller, case.h), []).append(case)
    out = []
    for members in groups.values():
        base = case_loop(members[0])
        joined, alone = [], []
        for case in members:
            loop = case_loop(case)
            same = (
                _param_diff(base.params, loop.params, matrices=matrices) is not None
                and loop.nstates == base.nstates
                and np.array_equal(loop.ftc.x0, base.ftc.x0)
            )
            (joined if same else alone).append(case)
        out.append(joined)
        out += [[c] for c in alone]
    # Longest first, so that a pool of workers finishes at about the same time.
    return sorted(out, key=lambda b: -(1 + 0.1 * len(b)) / b[0].h)


def _run_batch(members: list[Case], t_final: float, engine: str = "compiled") -> list[tuple]:
    """Simulate one batch; picklable records (for worker processes: errors pickle)."""
    base = case_loop(members[0])
    matrices = ENGINE_CAPABILITIES[engine]["matrices"]
    diffs = [_param_diff(base.params, case_loop(c).params, matrices=matrices) for c in members]
    start = time.perf_counter()
    batch = simulate_batch(base, t_final, engine=engine, params_batch=diffs, progress=False)
    wall = (time.perf_counter() - start) / len(members)
    return [(case, _batch_frame(batch, b), batch.errors[b], wall) for b, case in enumerate(members)]


def _pool(workers: int):
    ctx = (
        multiprocessing.get_context("fork")
        if "fork" in multiprocessing.get_all_start_methods()
        else multiprocessing.get_context("spawn")
    )
    return ProcessPoolExecutor(max_workers=workers, mp_context=ctx)


def run_cases(
    cases: list[Case],
    t_final: float,
    *,
    engine: str,
    progress: bool | None = None,
    workers: int | None = None,
) -> dict[Case, RunResult]:
    """Simulate every case to ``t_final``; runs that leave the bound or diverge are kept,
    truncated at the last good sample, with the reason.

    With a batch engine the cases that share a diagram (same controller and sample time)
    are simulated as one batch (:func:`ftcblocks.simulate_batch`), each run with its own
    parameters.  Compiled batches run in this process, in parallel over cores; the
    interpreter's batches are spread over ``workers`` processes.  The python-control
    engine runs one case at a time with :func:`ftcblocks.simulate`.

    Parameters
    ----------
    cases : list of Case
        Runs to do.
    t_final : float
        Horizon [s].
    engine : {'compiled', 'interpreted', 'control'}
        Simulation engine of :func:`ftcblocks.simulate` (``'fast'``: deprecated, runs
        ``'compiled'``).
    progress : bool, optional
        Show a tqdm bar; None (default) shows it only when stderr is a terminal.
    workers : int, optional
        Processes for the interpreter's batches (default: min(2, CPU count)); 1 runs
        them in this process.  The compiled engine uses threads instead.

    Returns
    -------
    dict
        Case → :class:`RunResult`, in the order of ``cases``.
    """
    if workers is None:
        workers = min(2, os.cpu_count() or 1)
    if int(workers) != workers or workers < 1:
        raise ValueError(f"workers must be a whole number >= 1; got {workers!r}")
    show = sys.stderr.isatty() if progress is None else bool(progress)
    results = {}

    def collect(records):
        for case, frame, err, wall in records:
            results[case] = RunResult(case, frame, err, wall)
        bar.update(len(records))

    engine = resolve_engine(engine)
    with tqdm(total=len(cases), desc="reproduce", unit="run", disable=not show) as bar:
        if engine in BATCHED:
            can = ENGINE_CAPABILITIES[engine]
            batches = _batches(cases, matrices=can["matrices"])
            # Compiled batches are parallel over threads already (and numba's threading
            # layer must not be forked once started).
            if can["parallel"] or workers == 1 or len(batches) == 1:
                for members in batches:
                    collect(_run_batch(members, t_final, engine))
            else:
                with _pool(min(workers, len(batches))) as pool:
                    futures = [pool.submit(_run_batch, m, t_final, engine) for m in batches]
                    for fut in as_completed(futures):
                        collect(fut.result())
        else:
            for case in cases:
                start = time.perf_counter()
                resp = simulate(case_loop(case), t_final, engine=engine, on_violation="truncate")
                results[case] = RunResult(
                    case, trajectory_frame(resp), resp.violation, time.perf_counter() - start
                )
                bar.update(1)
    return {case: results[case] for case in cases}
