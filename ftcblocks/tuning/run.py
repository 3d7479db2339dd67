"""Run (or resume) a tuning study and write its outputs (:func:`run_tuning`).

The study itself (trials, racing, storage) is :mod:`ftcblocks.tuning.study`; the files it
leaves (trials table, best candidate, held-out validation, report) are
:mod:`ftcblocks.tuning.report`.
"""

from __future__ import annotations

import fcntl
import multiprocessing
import time
from dataclasses import replace
from pathlib import Path

from .config import TuningConfig
from .margin import MARGIN_FACTORIES, _factory_name
from .report import write_outputs
from .study import (
    _check_manifest,
    _count_done,
    _objective,
    _requeue_stale,
    _study,
    _worker,
)

__all__ = ["run_tuning"]


def _current_value(params, key: str) -> float:
    """The loop's present value of a tuned key (the first entry of a whole parameter)."""
    import numpy as np

    from ..campaigns.dispersions import parse_key

    k = parse_key(key)
    arr = np.asarray(params[k.base], float)
    return float(arr.reshape(-1)[0] if k.index is None else arr[k.index])


def run_tuning(
    config: TuningConfig,
    out_dir: str | Path,
    *,
    trials: int | None = None,
    runs: int | None = None,
    seed: int | None = None,
    workers: int = 1,
    scheduler: str = "inproc",
    progress: bool | None = None,
    validate: bool = True,
    evaluator=None,
) -> dict:
    """Run (or resume) a tuning study into ``out_dir`` and write its outputs.

    Parameters
    ----------
    config : TuningConfig
        The study (:func:`~ftcblocks.tuning.config.load_tuning`).
    out_dir : str or Path
        Output folder (created; an existing one is resumed).
    trials : int, optional
        Trials the study should hold, finished or pruned (the file's if omitted); a larger
        number on a rerun adds trials.
    runs : int, optional
        Runs of the last rung (the file's if omitted).
    seed : int, optional
        Tuning seed (the campaign's if omitted).
    workers : int, optional
        With ``scheduler='inproc'``: tuner processes sharing the study (trials run side by
        side); otherwise the workers each trial's runs are spread over.
    scheduler : str, optional
        Where a trial's runs execute (:func:`~ftcblocks.campaigns.run_campaign`).
    progress : bool, optional
        Progress bar over trials (default: when stderr is a terminal).
    validate : bool, optional
        Re-run baseline and best on the held-out seed.
    evaluator : callable, optional
        ``evaluator(values, runs) -> statistics`` (the dict of
        :func:`~ftcblocks.tuning.objective.table_statistics`) in place of the campaign, e.g.
        a synthetic objective to test a search; must be picklable when ``workers > 1``.
        The held-out validation needs the campaign and is skipped with one.

    Returns
    -------
    dict
        ``trials`` (DataFrame), ``best`` (row or None), ``validation`` (dict or None),
        ``files``, ``wall_time`` [s].
    """
    import sys

    from tqdm.auto import tqdm

    if runs is not None:
        config = config.with_(racing=replace(config.racing, runs=int(runs)))
    if seed is not None:
        config = config.with_(campaign=config.campaign.with_seed(int(seed)))
    if trials is not None:
        config = config.with_(trials=int(trials))
    config = config.with_()  # re-run the checks on the changed fields
    if int(workers) != workers or workers < 1:
        raise ValueError(f"workers must be a whole number >= 1; got {workers!r}")
    camp = config.design_campaign()
    loop = camp.build_loop(camp.variants[0])
    config.space.check(loop.params)
    lows = {d.key: d.low for d in config.space.dimensions}
    camp.with_(params={**camp.params, **lows}).base_params(loop)
    if config.constraints.min_disk_margin is not None and (
        _factory_name(camp.factory) not in MARGIN_FACTORIES
    ):
        raise ValueError(
            f"min_disk_margin needs a loop of {list(MARGIN_FACTORIES)}; the campaign builds "
            f"{camp.factory!r}"
        )
    out = Path(out_dir)
    _check_manifest(out, config)
    start = time.perf_counter()
    lock = (out / ".lock").open("a")
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        alone = True
    except BlockingIOError:
        alone = False
    study = _study(config, out)
    if alone:
        # No other tuner holds this folder: a RUNNING trial was left by a killed run.
        _requeue_stale(study)
        fcntl.flock(lock, fcntl.LOCK_SH)
    else:
        fcntl.flock(lock, fcntl.LOCK_SH)
    if not study.trials:
        # The design as it stands is the first candidate: the tuned result can then never
        # score below the baseline on the tuning draws.
        base = {d.key: _current_value(loop.params, d.key) for d in config.space.dimensions}
        if config.space.contains(base):
            study.enqueue_trial(base, user_attrs={"baseline": True})
    show = sys.stderr.isatty() if progress is None else bool(progress)
    done0 = _count_done(study)
    try:
        with tqdm(total=config.trials, initial=min(done0, config.trials), desc=config.name,
                  unit="trial", disable=not show) as bar:  # fmt: skip
            if scheduler == "inproc" and workers > 1:
                ctx = multiprocessing.get_context("spawn")
                procs = [
                    ctx.Process(
                        target=_worker,
                        args=(config, str(out), config.trials, "inproc", 1, evaluator),
                    )
                    for _ in range(int(workers))
                ]
                for p in procs:
                    p.start()
                while any(p.is_alive() for p in procs):
                    time.sleep(1.0)
                    bar.n = min(_count_done(study), config.trials)
                    bar.refresh()
                for p in procs:
                    p.join()
            else:
                import optuna
                from optuna.trial import TrialState

                left = config.trials - _count_done(study)
                if left > 0:
                    stop = optuna.study.MaxTrialsCallback(
                        config.trials, states=(TrialState.COMPLETE, TrialState.PRUNED)
                    )

                    def tick(study, trial):
                        bar.n = min(_count_done(study), config.trials)
                        bar.refresh()

                    study.optimize(
                        _objective(config, out, scheduler, int(workers), evaluator),
                        n_trials=left,
                        callbacks=[stop, tick],
                        catch=(ValueError, RuntimeError, ArithmeticError),
                    )
    finally:
        lock.close()
    result = write_outputs(
        config, out, validate=validate and evaluator is None, scheduler=scheduler,
        workers=workers, best_files=evaluator is None,
    )  # fmt: skip
    result["wall_time"] = time.perf_counter() - start
    return result
