"""Run a tuning study: Optuna over a search space, each candidate judged by a campaign.

Layout of the output folder ``DIR``::

    DIR/tuning.json        what is tuned (checked on resume: a different study is refused)
    DIR/study.db           the Optuna study (SQLite: resumable, inspectable, shared by workers)
    DIR/evaluations/<id>/  each candidate's campaign folder (resumable, one per candidate)
    DIR/trials.parquet     one row per trial (parameters, state, value, statistics)
    DIR/best.toml          the best candidate as a scenario file (``simulate --scenario``)
    DIR/best_params.toml   the same as a campaign ``[params]`` table
    DIR/validation/        baseline and best re-run on the held-out seed
    DIR/validation.json    their statistics, intervals, thrust and margins
    DIR/report.md          the objective, the best candidate, convergence and the front

Every candidate runs the same campaign seed (common random numbers: run i is the same
fault for every candidate, so differences between candidates are paired), on growing run
counts (racing, Optuna's successive-halving pruner: at each rung only the best
1/factor go on).  A rerun of the same command resumes: finished and pruned trials are
kept, a trial interrupted by a kill is failed and its parameters re-queued, and its
campaign folder resumes from its written chunks, so no run is lost or simulated twice.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd

from ..campaigns import run_campaign
from ..overrides import loop_parameters
from .config import TuningConfig
from .margin import design_margin
from .objective import table_statistics

__all__ = [
    "study_trials",
    "best_trial",
    "candidate_id",
    "evaluate_candidate",
    "INFEASIBLE",
]

#: Values at or below this mark an infeasible candidate (a feasible one is > −0.5).
INFEASIBLE = -1.0

_DONE = ("COMPLETE", "PRUNED")


def candidate_id(values: Mapping[str, float]) -> str:
    """A short stable id of a candidate (its campaign folder's name).

    Parameters
    ----------
    values : mapping
        Key → value.
    """
    text = json.dumps({k: float(v) for k, v in sorted(values.items())}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _describe(config: TuningConfig) -> dict:
    return {
        "name": config.name,
        "campaign": config.design_campaign().fingerprint(),
        "variant": config.variant_name,
        "space": [asdict(d) for d in config.space.dimensions],
        "sampler": config.sampler,
        "sampler_seed": config.sampler_seed,
        "objective": asdict(config.objective),
        "racing": asdict(config.racing),
        "constraints": asdict(config.constraints),
        "seed": config.seed,
    }


def _check_manifest(out: Path, config: TuningConfig) -> None:
    path = out / "tuning.json"
    desc = _describe(config)
    if path.exists():
        old = json.loads(path.read_text())
        if old != json.loads(json.dumps(desc)):
            diff = sorted(k for k in desc if old.get(k) != json.loads(json.dumps(desc[k])))
            raise ValueError(
                f"{out} holds a different tuning study (differs in {diff}); use another --out "
                "or the same configuration"
            )
    else:
        out.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(desc, indent=2))
        tmp.replace(path)


def _storage(out: Path):
    import optuna

    return optuna.storages.RDBStorage(
        f"sqlite:///{out / 'study.db'}", engine_kwargs={"connect_args": {"timeout": 60}}
    )


def _sampler(config: TuningConfig):
    import optuna

    if config.sampler == "cmaes":
        return optuna.samplers.CmaEsSampler(
            seed=config.sampler_seed, warn_independent_sampling=False
        )
    return optuna.samplers.TPESampler(seed=config.sampler_seed)


def _pruner(config: TuningConfig):
    import optuna

    r = config.racing
    if len(r.rungs) == 1:
        return optuna.pruners.NopPruner()
    return optuna.pruners.SuccessiveHalvingPruner(
        min_resource=r.first, reduction_factor=r.factor, min_early_stopping_rate=0
    )


def _study(config: TuningConfig, out: Path):
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna.create_study(
        storage=_storage(out),
        sampler=_sampler(config),
        pruner=_pruner(config),
        study_name=config.name,
        direction="maximize",
        load_if_exists=True,
    )


def _requeue_stale(study) -> int:
    """Fail the trials a killed run left RUNNING and queue their parameters again."""
    from optuna.trial import TrialState

    stale = study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
    for t in stale:
        study._storage.set_trial_state_values(t._trial_id, TrialState.FAIL)
        study.enqueue_trial(t.params, user_attrs={"retry_of": t.number})
    return len(stale)


def evaluate_candidate(
    config: TuningConfig,
    values: Mapping[str, float],
    folder: Path,
    *,
    runs: int,
    seed: int | None = None,
    scheduler: str = "inproc",
    workers: int = 1,
) -> tuple[pd.DataFrame, dict]:
    """Run (or resume) one candidate's campaign and score it.

    Parameters
    ----------
    config : TuningConfig
        The study.
    values : mapping
        The candidate (key → value); empty for the baseline.
    folder : Path
        Its campaign folder.
    runs : int
        Runs to have in the table.
    seed : int, optional
        Campaign seed (default the tuning seed).
    scheduler, workers : optional
        Where the runs execute (:func:`~ftcblocks.campaigns.run_campaign`).

    Returns
    -------
    (DataFrame, dict)
        The run table and :func:`~ftcblocks.tuning.objective.table_statistics`.
    """
    camp = config.design_campaign()
    camp = camp.with_(params={**camp.params, **{k: float(v) for k, v in values.items()}})
    if seed is not None:
        camp = camp.with_seed(seed)
    table = run_campaign(
        camp.with_(runs=runs), folder, scheduler=scheduler, workers=workers, progress=False
    )
    table = table[table["run"] < runs]
    return table, table_statistics(table, config.objective)


def _margin_params(config: TuningConfig, values: Mapping[str, float]) -> dict:
    """Full-key parameter values of a candidate for the steady loop (fixed params + tuned)."""
    from ..campaigns.dispersions import Dispersions, parse_key

    camp = config.design_campaign()
    variant = camp.variants[0]
    loop = camp.build_loop(variant)
    # Every key the loop reads (model.J too, which falls back to plant.J), as campaigns do.
    base = {k: np.array(v, float) for k, v in loop_parameters(loop).items()}
    given = {**camp.params, **values}
    full = Dispersions().apply({k: np.asarray(v, float) for k, v in given.items()}, base)
    keys = {parse_key(k).base for k in given}
    return {k: full[k] for k in keys if k in full}


def candidate_margin(config: TuningConfig, values: Mapping[str, float]) -> float:
    """The multiloop disk margin of a candidate's sampled loop (see :mod:`.margin`).

    Parameters
    ----------
    config : TuningConfig
        The study.
    values : mapping
        The candidate.
    """
    camp = config.design_campaign()
    kwargs = {**camp.factory_kwargs, **camp.variants[0].kwargs}
    res = design_margin(
        camp.factory, kwargs, _margin_params(config, values), n_freq=config.constraints.n_freq
    )
    return float(res["disk_margin"])


def _objective(config: TuningConfig, out: Path, scheduler: str, workers: int, evaluator=None):
    import optuna

    c = config.constraints

    def objective(trial) -> float:
        values = config.space.suggest(trial)
        cid = candidate_id(values)
        trial.set_user_attr("candidate", cid)
        if c.min_disk_margin is not None:
            margin = candidate_margin(config, values)
            trial.set_user_attr("disk_margin", margin)
            if not margin >= c.min_disk_margin:
                trial.set_user_attr("feasible", False)
                trial.set_user_attr("infeasible_because", "disk_margin")
                deficit = c.min_disk_margin - (margin if np.isfinite(margin) else 0.0)
                return INFEASIBLE - float(deficit)
        value = INFEASIBLE
        for rung in config.racing.rungs:
            if evaluator is None:
                _, stats = evaluate_candidate(
                    config, values, out / "evaluations" / cid, runs=rung,
                    scheduler=scheduler, workers=workers,
                )  # fmt: skip
            else:
                stats = evaluator(values, rung)
            value = config.objective.value(stats)
            # One write per rung (each is a SQLite transaction).
            stats = {k: float(v) if isinstance(v, float) else int(v) for k, v in stats.items()}
            trial.set_user_attr("stats", {**stats, "runs": rung})
            if c.max_thrust is not None and not stats["thrust"] <= c.max_thrust:
                trial.set_user_attr("feasible", False)
                trial.set_user_attr("infeasible_because", "max_thrust")
                excess = stats["thrust"] / c.max_thrust - 1 if np.isfinite(stats["thrust"]) else 1
                return INFEASIBLE - float(min(excess, 1e6))
            trial.report(value, rung)
            if rung != config.racing.rungs[-1] and trial.should_prune():
                raise optuna.TrialPruned()
        trial.set_user_attr("feasible", True)
        return value

    return objective


def _count_done(study) -> int:
    from optuna.trial import TrialState

    return len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED)))


def _worker(
    config: TuningConfig, out: str, target: int, scheduler: str, workers: int, evaluator=None
) -> None:
    """One tuner process: trials until the study holds ``target`` finished ones."""
    import optuna
    from optuna.trial import TrialState

    os.environ.setdefault("FTCBLOCKS_THREADS", "1")
    out = Path(out)
    study = _study(config, out)
    stop = optuna.study.MaxTrialsCallback(target, states=(TrialState.COMPLETE, TrialState.PRUNED))
    left = target - _count_done(study)
    if left > 0:
        study.optimize(
            _objective(config, out, scheduler, workers, evaluator),
            n_trials=left,
            callbacks=[stop],
            catch=(ValueError, RuntimeError, ArithmeticError),
        )


def study_trials(out_dir: str | Path) -> pd.DataFrame:
    """Every trial of a study folder: number, state, value, parameters, statistics.

    Parameters
    ----------
    out_dir : str or Path
        The study's folder.
    """
    import optuna

    out = Path(out_dir)
    if not (out / "study.db").exists():
        raise ValueError(f"{out} holds no study (no {out / 'study.db'})")
    names = optuna.get_all_study_names(_storage(out))
    frames = []
    for name in names:
        study = optuna.load_study(study_name=name, storage=_storage(out))
        frame = study.trials_dataframe(attrs=("number", "value", "state", "params", "user_attrs",
                                              "datetime_start", "datetime_complete"))  # fmt: skip
        frames.append(frame)
    table = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
    table.columns = [
        c.replace("params_", "").replace("user_attrs_", "") for c in table.columns
    ]
    if "stats" in table:
        stats = pd.DataFrame([s if isinstance(s, dict) else {} for s in table.pop("stats")])
        table = pd.concat([table, stats], axis=1)
    if "state" in table:
        table["state"] = table["state"].astype(str)
    return table


def best_trial(trials: pd.DataFrame, config: TuningConfig) -> pd.Series | None:
    """The best feasible trial judged at the full run count, lexicographically.

    Highest lower bound of P(held | controllable), then lowest thrust measure, then the
    earliest trial.

    Parameters
    ----------
    trials : DataFrame
        From :func:`study_trials`.
    config : TuningConfig
        The study.
    """
    if trials.empty or "feasible" not in trials or "runs" not in trials:
        return None
    full = trials[
        (trials["state"] == "COMPLETE")
        & (trials["feasible"] == True)  # noqa: E712 (a column of objects)
        & (trials["runs"] == config.racing.runs)
    ]
    if full.empty:
        return None
    order = full.sort_values(["lower_bound", "thrust", "number"], ascending=[False, True, True])
    return order.iloc[0]
