"""Run a campaign: chunks of runs to the batched engine, written as they finish, resumable.

Layout of the output folder ``DIR``::

    DIR/campaign.json         what was run (checked on resume: a different campaign is refused)
    DIR/runs/*.parquet        the run table, one file per finished chunk; read them as one
                              table with :func:`read_runs` or ``pandas.read_parquet(DIR/runs)``
    DIR/trajectories/*.parquet retained trajectories (long format: variant, run, time, ...)
    DIR/timing.jsonl          wall time of every chunk

Each chunk file is written to a hidden temporary name and renamed once complete, so a
campaign killed at any moment leaves only whole chunks; restarting it runs exactly the runs
no chunk holds (none lost, none repeated).  Runs draw their values from per-run seeds
(:mod:`~ftcblocks.campaigns.dispersions`), so the table does not depend on the chunk size,
the executor or the number of workers.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import sys
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import control as ct
import numpy as np
import pandas as pd

from .. import cli_options
from ..engines.api import ENGINE_CAPABILITIES, simulate_batch
from ..engines.core import BatchResult
from ..outcomes import controllability
from .dispersions import parse_key
from .fdi import fdi_run_metrics, fdi_signals
from .spec import INITIAL_STATE, Campaign
from .summary import METRIC_SIGNALS, metric_columns, run_metrics

__all__ = [
    "simulate_runs",
    "ENGINE_BATCHES_MATRICES",
    "SCHEDULERS",
    "ChunkResult",
    "run_chunk",
    "run_campaign",
    "read_runs",
    "read_trajectories",
    "rerun",
    "chunk_plan",
    "worst_runs",
    "check_table_schema",
    "OUTCOME_COLUMNS",
]

#: Whether an engine batches matrix parameters (the thruster matrix J, the inertia), read
#: from :data:`ftcblocks.engines.api.ENGINE_CAPABILITIES`.  For one that does not, a
#: campaign dispersing a matrix runs those runs one at a time.
ENGINE_BATCHES_MATRICES = {
    name: can["matrices"] for name, can in ENGINE_CAPABILITIES.items() if can["batch"]
}

#: Named executors (anything else is taken as a Dask scheduler address); defined once, in
#: :data:`ftcblocks.cli_options.SCHEDULERS`, where the commands' ``--help`` reads them.
SCHEDULERS = cli_options.SCHEDULERS


def simulate_runs(
    loop: ct.InterconnectedSystem,
    t_final: float,
    *,
    params_batch: dict | None = None,
    params: dict | None = None,
    x0_batch: np.ndarray | None = None,
    n_runs: int | None = None,
    engine: str = "compiled",
    signals: Sequence[str] | None = None,
    output_step: float | None = None,
) -> BatchResult:
    """The one place campaigns call a simulation engine.

    Parameters
    ----------
    loop : InterconnectedSystem
        The diagram.
    t_final : float
        Horizon [s].
    params_batch : dict, optional
        Key → array with a trailing batch axis (see
        :func:`~ftcblocks.engines.api.simulate_batch`).
    params : dict, optional
        Overrides common to the batch.
    x0_batch : ndarray, shape (nstates, B), optional
        Initial states (the loop's default if omitted).
    n_runs : int, optional
        Batch size when ``params_batch`` does not set it.
    engine : str, optional
        ``'compiled'`` (:func:`ftcblocks.engines.compiled.simulate_batch`, parallel over
        the cores: set ``FTCBLOCKS_THREADS=1`` when several worker processes share the
        machine) or ``'interpreted'`` (:func:`ftcblocks.engines.interpreted.simulate_batch`);
        see :func:`ftcblocks.engines.api.simulate_batch`.
    signals : sequence of str, optional
        Outputs to record.
    output_step : float, optional
        Spacing of the recorded outputs [s].
    """
    kw = dict(
        params_batch=params_batch or None,
        params=params or None,
        x0_batch=x0_batch,
        n_runs=n_runs,
        signals=None if signals is None else list(signals),
        output_step=output_step,
        progress=False,
    )
    return simulate_batch(loop, t_final, engine=engine, **kw)


@dataclass
class ChunkResult:
    """What a worker returns for one chunk.

    Parameters
    ----------
    variant : int
        Index of the variant.
    runs : list of int
        Run indices.
    table : DataFrame
        One row per run.
    trajectories : DataFrame or None
        Retained trajectories (long format).
    wall_time : float
        Wall time of the chunk [s].
    """

    variant: int
    runs: list
    table: pd.DataFrame
    trajectories: pd.DataFrame | None
    wall_time: float


_LOOPS: dict = {}


def _loop_and_base(campaign: Campaign, vi: int):
    # One loop per (campaign, variant, thread): a loop caches its flattened diagram, and
    # threads of one Dask worker must not share it.
    key = (campaign.fingerprint(), vi, threading.get_ident())
    hit = _LOOPS.get(key)
    if hit is None:
        loop = campaign.build_loop(campaign.variants[vi])
        hit = _LOOPS[key] = (loop, campaign.base_params(loop, campaign.variants[vi]))
    return hit


def _recorded(campaign: Campaign) -> list[str]:
    sig = list(METRIC_SIGNALS)
    if campaign.retention.mode in ("signals", "failures"):
        sig += [s for s in campaign.retention.signals if s not in sig]
    return sig


def _id_columns(campaign: Campaign, vi: int, run: int) -> dict:
    row = {"variant": campaign.variants[vi].name, "run": int(run)}
    grid = campaign.dispersions.grid
    if grid.axes:
        row["cell"] = int(run) % grid.n_cells
    return row


def _error_rows(campaign, vi, runs, draws, message) -> pd.DataFrame:
    rows = []
    for run, draw in zip(runs, draws, strict=True):
        row = _id_columns(campaign, vi, run)
        row.update(campaign.dispersions.columns(draw) if draw is not None else {})
        metrics = dict.fromkeys(metric_columns(campaign.metrics, campaign.t_final), np.nan)
        metrics.update(status="error", message=message, bound_held=False, loss_axis=-1)
        metrics.update(outcome="error")
        rows.append({**row, **metrics, "sigma_min": np.nan, "controllable": False})
    return _tidy(pd.DataFrame(rows))


def _tidy(frame: pd.DataFrame) -> pd.DataFrame:
    """Fixed column types, so that every chunk file has the same schema."""
    for col in frame.columns:
        if col in ("variant", "status", "message", "outcome"):
            frame[col] = frame[col].astype(str)
        elif col in ("run", "cell", "loss_axis"):
            frame[col] = frame[col].astype("int64")
        elif col in ("bound_held", "controllable"):
            frame[col] = frame[col].astype(bool)
        else:
            frame[col] = frame[col].astype("float64")
    return frame


def _simulate(campaign, loop, base, vi, runs, draws, output_step, signals):
    """Simulate the runs of one chunk as a batch; the BatchResult(s) per run."""
    given = campaign.fixed_params(campaign.variants[vi])
    fixed = {key.base: base[key.base] for key in map(parse_key, given)}
    full = [campaign.dispersions.apply(d, base) for d in draws]
    x0_fixed = fixed.pop(INITIAL_STATE, None)
    x0s = [f.pop(INITIAL_STATE, x0_fixed) for f in full]
    x0_batch = None if x0s[0] is None else np.stack(x0s, axis=-1)
    keys = sorted(set().union(*(f.keys() for f in full))) if full else []
    matrix = any(np.ndim(base[k]) >= 2 for k in keys)
    kw = dict(engine=campaign.engine, signals=signals, output_step=output_step)
    if matrix and not ENGINE_BATCHES_MATRICES.get(campaign.engine, False):
        # The engine cannot broadcast a matrix over the batch: one run at a time.
        out = []
        for j, f in enumerate(full):
            res = simulate_runs(
                loop,
                campaign.t_final,
                params={**fixed, **f},
                x0_batch=None if x0_batch is None else x0_batch[:, j : j + 1],
                n_runs=1,
                **kw,
            )
            out.append((res, 0))
        return out
    batch = {k: np.stack([f[k] for f in full], axis=-1) for k in keys}
    res = simulate_runs(
        loop,
        campaign.t_final,
        params_batch=batch,
        params=fixed,
        x0_batch=x0_batch,
        n_runs=len(runs),
        **kw,
    )
    return [(res, b) for b in range(len(runs))]


def _trajectory(campaign, vi, run, res: BatchResult, b: int) -> pd.DataFrame:
    dec = campaign.retention.decimate
    keep = []
    for s in campaign.retention.signals:
        keep += [lab for lab in res.output_labels if lab == s or lab.startswith(s + "[")]
    idx = [res.output_labels.index(lab) for lab in dict.fromkeys(keep)]
    frame = pd.DataFrame(res.outputs[::dec, idx, b], columns=[res.output_labels[i] for i in idx])
    frame.insert(0, "time", res.time[::dec])
    frame.insert(0, "run", int(run))
    frame.insert(0, "variant", campaign.variants[vi].name)
    return frame


def run_chunk(campaign: Campaign, vi: int, runs: Sequence[int]) -> ChunkResult:
    """Simulate runs ``runs`` of variant ``vi`` (in any process); never raises for a run.

    A chunk whose batch raises is retried one run at a time, so that only the runs that
    raise themselves are recorded as failed (status ``'error'``, with the message).

    Parameters
    ----------
    campaign : Campaign
        The campaign.
    vi : int
        Variant index.
    runs : sequence of int
        Run indices.
    """
    start = time.perf_counter()
    runs = [int(r) for r in runs]
    try:
        loop, base = _loop_and_base(campaign, vi)
    except Exception as err:  # a loop that cannot be built fails its runs, not the campaign
        table = _error_rows(campaign, vi, runs, [None] * len(runs), _message(err))
        return ChunkResult(vi, runs, table, None, time.perf_counter() - start)
    draws = [campaign.dispersions.draw(r, base) for r in runs]
    recorded = _recorded(campaign) + fdi_signals(loop.output_labels)
    try:
        sims = _simulate(campaign, loop, base, vi, runs, draws, campaign.output_step, recorded)
    except Exception as err:
        if len(runs) == 1:
            table = _error_rows(campaign, vi, runs, draws, _message(err))
            return ChunkResult(vi, runs, table, None, time.perf_counter() - start)
        parts = [run_chunk(campaign, vi, [r]) for r in runs]
        trajs = [p.trajectories for p in parts if p.trajectories is not None]
        return ChunkResult(
            vi,
            runs,
            pd.concat([p.table for p in parts], ignore_index=True),
            pd.concat(trajs, ignore_index=True) if trajs else None,
            time.perf_counter() - start,
        )
    rows, trajs = [], []
    mode = campaign.retention.mode
    for run, draw, (res, b) in zip(runs, draws, sims, strict=True):
        row = _id_columns(campaign, vi, run)
        row.update(campaign.dispersions.columns(draw))
        row.update(
            run_metrics(
                res.time,
                res.output_labels,
                res.outputs[:, :, b],
                res.errors[b],
                opts=campaign.metrics,
                t_final=campaign.t_final,
            )
        )
        row.update(_controllability(campaign, base, draw, loop))
        if fdi_signals(res.output_labels):
            arm = float(base.get("diagnosis.arm_time", 0.0))
            full = {**base, **campaign.dispersions.apply(draw, base)}
            row.update(fdi_run_metrics(res.time, res.output_labels, res.outputs[:, :, b], full,
                                       arm_time=arm))  # fmt: skip
        rows.append(row)
        if mode == "signals" or (mode == "failures" and row["status"] != "ok"):
            trajs.append(_trajectory(campaign, vi, run, res, b))
    table = _tidy(pd.DataFrame(rows))
    traj = pd.concat(trajs, ignore_index=True) if trajs else None
    return ChunkResult(vi, runs, table, traj, time.perf_counter() - start)


def _controllability(campaign: Campaign, base: dict, draw, loop) -> dict:
    """``sigma_min`` and ``controllable`` of one run's draw (:mod:`ftcblocks.outcomes`).

    Over the horizon on the output grid (the loop's step if none); a loop without a fault
    block or ``plant.J`` gets NaN and False.
    """
    values = {**base, **campaign.dispersions.apply(draw, base)}
    step = campaign.output_step or (loop.dt if loop.dt not in (0, None, True) else 1e-3)
    times = np.linspace(0.0, campaign.t_final, int(round(campaign.t_final / step)) + 1)
    if "fault.effectiveness" not in values or "plant.J" not in values:
        return {"sigma_min": np.nan, "controllable": False}
    smin, ok = controllability(times, values)
    return {"sigma_min": smin, "controllable": ok}


def check_table_schema(out_dir: str | Path, columns: Sequence[str]) -> None:
    """Refuse to resume a folder whose chunks lack run-table columns this version writes.

    A folder written before the ``outcome``, ``sigma_min`` and ``controllable`` columns
    existed cannot be completed in place: its old chunks cannot be classified without
    their trajectories, and a table mixing both would hold NaN outcomes.

    Parameters
    ----------
    out_dir : str or Path
        The campaign folder.
    columns : sequence of str
        Columns every chunk must have.
    """
    import pyarrow.parquet as pq

    for f in sorted((Path(out_dir) / "runs").glob("*.parquet")):
        missing = [c for c in columns if c not in pq.read_schema(f).names]
        if missing:
            raise ValueError(
                f"{out_dir} was written by an older ftcblocks: its chunk {f.name} has no "
                f"column(s) {missing}; it cannot be resumed with this version.  Run the "
                "campaign into a new folder (the old folder's results stay readable with "
                "read_runs)"
            )


#: Run-table columns a chunk of this version always has beside the metrics and draws.
OUTCOME_COLUMNS = ("outcome", "sigma_min", "controllable")


def _message(err: BaseException) -> str:
    return f"{type(err).__name__}: {err}"


def chunk_plan(campaign: Campaign, done: set[tuple[str, int]]) -> list[tuple[int, list[int]]]:
    """The chunks still to run: (variant index, runs) with no run in ``done``.

    Parameters
    ----------
    campaign : Campaign
        The campaign.
    done : set of (str, int)
        (variant name, run) pairs already in the table.
    """
    plan = []
    for vi, v in enumerate(campaign.variants):
        todo = [r for r in range(campaign.runs) if (v.name, r) not in done]
        for i in range(0, len(todo), campaign.chunk_size):
            plan.append((vi, todo[i : i + campaign.chunk_size]))
    return plan


def _atomic_parquet(frame: pd.DataFrame, path: Path) -> None:
    tmp = path.with_name("." + path.name + ".tmp")
    frame.to_parquet(tmp, index=False, engine="pyarrow")
    os.replace(tmp, path)


def _chunk_name(vi: int, runs: Sequence[int]) -> str:
    return f"v{vi:02d}-{min(runs):07d}-{max(runs):07d}.parquet"


def _done_runs(folder: Path) -> set[tuple[str, int]]:
    import pyarrow.parquet as pq

    done: set[tuple[str, int]] = set()
    for f in sorted(folder.glob("*.parquet")):
        t = pq.read_table(f, columns=["variant", "run"]).to_pydict()
        pairs = set(zip(t["variant"], t["run"], strict=True))
        if pairs & done:
            raise ValueError(f"{f} repeats runs already in another chunk of {folder}")
        done |= pairs
    return done


def _holds_runs(out: Path) -> bool:
    return any((out / "runs").glob("*.parquet"))


def _check_manifest(out: Path, campaign: Campaign) -> None:
    """Refuse a folder holding another campaign's runs (before anything is written)."""
    path = out / "campaign.json"
    if not path.exists() or not _holds_runs(out):
        return  # a folder without a finished run is free (a refused start leaves no trace)
    old = json.loads(path.read_text())
    if old.get("fingerprint") not in campaign.accepted_fingerprints():
        raise ValueError(
            f"{out} holds the results of a different campaign (fingerprint "
            f"{old.get('fingerprint')} vs {campaign.fingerprint()}); resume only with the "
            "same configuration and seed (runs may grow), or choose another folder"
        )


def _write_manifest(out: Path, campaign: Campaign) -> None:
    path = out / "campaign.json"
    if path.exists() and _holds_runs(out):
        return  # resumed: keep the manifest the runs were made with
    out.mkdir(parents=True, exist_ok=True)
    manifest = {"fingerprint": campaign.fingerprint(), "campaign": campaign.describe()}
    path.write_text(json.dumps(manifest, indent=2))


def _ignore_sigint() -> None:
    # Pool workers leave Ctrl-C to the parent, which stops the pool and reports once.
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _executor(scheduler: str, workers: int, dask_processes: bool):
    """(submit, as_completed, close) for the chosen executor."""
    if scheduler == "processes":
        ctx = multiprocessing.get_context(
            "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
        )
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_ignore_sigint)
        return pool.submit, as_completed, lambda: pool.shutdown(cancel_futures=True)
    from distributed import Client, LocalCluster
    from distributed import as_completed as dask_completed

    if scheduler == "dask":
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=dask_processes,
            dashboard_address=None,
        )
        client = Client(cluster)
    else:
        cluster, client = None, Client(scheduler)

    def close():
        client.close()
        if cluster is not None:
            cluster.close()

    def submit(fn, *args):
        return client.submit(fn, *args, pure=False)

    return submit, dask_completed, close


def run_campaign(
    campaign: Campaign,
    out_dir: str | Path,
    *,
    scheduler: str = "inproc",
    workers: int = 1,
    progress: bool | None = None,
    on_chunk: Callable[[ChunkResult], None] | None = None,
    dask_processes: bool = True,
) -> pd.DataFrame:
    """Run (or resume) a campaign into ``out_dir``; returns the whole run table.

    Parameters
    ----------
    campaign : Campaign
        The campaign.
    out_dir : str or Path
        Output folder (created; an existing one is resumed).
    scheduler : str, optional
        ``'inproc'`` (this process), ``'processes'`` (a local process pool), ``'dask'`` (a
        :class:`distributed.LocalCluster`), or a Dask scheduler address
        (``'tcp://host:8786'``).
    workers : int, optional
        Processes of the pool or the LocalCluster.
    progress : bool, optional
        Show a tqdm bar (default: when stderr is a terminal).
    on_chunk : callable, optional
        Called with each :class:`ChunkResult` once it is written.
    dask_processes : bool, optional
        LocalCluster workers as processes (True) or threads of this process.

    Returns
    -------
    DataFrame
        One row per (variant, run), as :func:`read_runs`.
    """
    from tqdm.auto import tqdm

    if not isinstance(scheduler, str) or not scheduler:
        raise ValueError(f"scheduler must be one of {SCHEDULERS} or an address; got {scheduler!r}")
    if scheduler not in SCHEDULERS and "://" not in scheduler and ":" not in scheduler:
        raise ValueError(
            f"scheduler {scheduler!r} is not known; use one of {list(SCHEDULERS)} or a Dask "
            "scheduler address such as 'tcp://127.0.0.1:8786'"
        )
    if int(workers) != workers or workers < 1:
        raise ValueError(f"workers must be a whole number >= 1; got {workers!r}")
    out = Path(out_dir)
    # Everything is checked (every variant's loop buildable, its keys valid, the folder's
    # runs this campaign's, the scheduler reachable) before anything is written.
    for vi in range(len(campaign.variants)):
        _loop_and_base(campaign, vi)
    _check_manifest(out, campaign)
    runs_dir, traj_dir = out / "runs", out / "trajectories"
    check_table_schema(out, OUTCOME_COLUMNS)
    plan = chunk_plan(campaign, _done_runs(runs_dir))
    show = sys.stderr.isatty() if progress is None else bool(progress)
    total = sum(len(r) for _, r in plan)
    pool = None
    if scheduler != "inproc" and plan:
        try:
            pool = _executor(scheduler, int(workers), dask_processes)
        except (OSError, TimeoutError) as err:
            raise OSError(f"scheduler {scheduler!r} cannot be reached: {err}") from None
    _write_manifest(out, campaign)
    runs_dir.mkdir(exist_ok=True)

    def write(res: ChunkResult):
        _atomic_parquet(res.table, runs_dir / _chunk_name(res.variant, res.runs))
        if res.trajectories is not None:
            traj_dir.mkdir(exist_ok=True)
            _atomic_parquet(res.trajectories, traj_dir / _chunk_name(res.variant, res.runs))
        with (out / "timing.jsonl").open("a") as fh:
            line = {"variant": res.variant, "runs": len(res.runs), "wall_time": res.wall_time}
            fh.write(json.dumps(line) + "\n")
        bar.update(len(res.runs))
        if on_chunk is not None:
            on_chunk(res)

    with tqdm(total=total, desc=campaign.name, unit="run", disable=not show) as bar:
        if pool is None:
            for vi, runs in plan:
                write(run_chunk(campaign, vi, runs))
        else:
            submit, completed, close = pool
            try:
                futures = {submit(run_chunk, campaign, vi, runs): (vi, runs) for vi, runs in plan}
                for fut in completed(list(futures)):
                    vi, runs = futures[fut]
                    try:
                        res = fut.result()
                    except Exception as err:  # the worker itself failed: record, go on
                        res = _lost_chunk(campaign, vi, runs, err)
                    write(res)
            finally:
                close()
    if campaign.retention.mode == "worst":
        _retain_worst(campaign, out)
    return read_runs(out)


def _lost_chunk(campaign, vi, runs, err) -> ChunkResult:
    loop, base = _loop_and_base(campaign, vi)
    draws = [campaign.dispersions.draw(r, base) for r in runs]
    return ChunkResult(
        vi, list(runs), _error_rows(campaign, vi, runs, draws, _message(err)), None, 0.0
    )


def read_runs(out_dir: str | Path) -> pd.DataFrame:
    """The run table of a campaign folder, sorted by variant (campaign order) and run.

    Parameters
    ----------
    out_dir : str or Path
        The campaign's output folder.
    """
    out = Path(out_dir)
    files = sorted((out / "runs").glob("*.parquet"))
    if not files:
        raise ValueError(f"{out} holds no finished chunk (no {out / 'runs'}/*.parquet)")
    table = pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)
    order = _variant_order(out)
    table["_v"] = table["variant"].map({n: i for i, n in enumerate(order)})
    table = table.sort_values(["_v", "run"]).drop(columns="_v").reset_index(drop=True)
    return table


def _variant_order(out: Path) -> list[str]:
    manifest = json.loads((out / "campaign.json").read_text())
    return [v["name"] for v in manifest["campaign"]["variants"]]


def read_trajectories(out_dir: str | Path, *, worst: bool = False) -> pd.DataFrame | None:
    """Retained trajectories of a campaign folder (long format), or None if none were kept.

    Parameters
    ----------
    out_dir : str or Path
        The campaign's output folder.
    worst : bool, optional
        The worst runs re-run at full resolution (retention ``'worst'``) instead of the
        chunks' retained signals.
    """
    folder = Path(out_dir) / "trajectories"
    files = sorted(folder.glob("worst.parquet" if worst else "v*.parquet"))
    if not files:
        return None
    return pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)


def rerun(
    campaign: Campaign,
    variant: str,
    runs: Sequence[int],
    *,
    output_step: float | None = None,
    signals: Sequence[str] | None = None,
) -> BatchResult:
    """Simulate runs of a campaign again (their own draws), e.g. at full resolution.

    Parameters
    ----------
    campaign : Campaign
        The campaign.
    variant : str
        Variant name.
    runs : sequence of int
        Run indices.
    output_step : float, optional
        Output spacing [s] (None: every step of the loop).
    signals : sequence of str, optional
        Outputs to record (all if omitted).
    """
    names = [v.name for v in campaign.variants]
    if variant not in names:
        raise ValueError(f"unknown variant {variant!r}; the campaign's are {names}")
    vi = names.index(variant)
    loop = campaign.build_loop(campaign.variants[vi])
    base = campaign.base_params(loop, campaign.variants[vi])
    draws = [campaign.dispersions.draw(int(r), base) for r in runs]
    sims = _simulate(campaign, loop, base, vi, list(runs), draws, output_step, signals)
    if len({id(res) for res, _ in sims}) == 1:
        return sims[0][0]
    # Runs done one at a time: join them into one result.
    first = sims[0][0]
    outputs = np.concatenate([res.outputs[:, :, b : b + 1] for res, b in sims], axis=2)
    return BatchResult(
        first.time,
        outputs,
        first.output_labels,
        [res.errors[b] for res, b in sims],
        None,
        first.state_labels,
        first.timebase,
        sum(res.wall_time for res, _ in sims),
    )


def worst_runs(table: pd.DataFrame, campaign: Campaign) -> dict[str, list[int]]:
    """Variant → the ``worst_k`` runs by the retention's metric (failed runs excluded).

    Parameters
    ----------
    table : DataFrame
        The run table.
    campaign : Campaign
        The campaign (its retention settings).
    """
    ret = campaign.retention
    if ret.worst_metric not in table.columns:
        raise ValueError(
            f"worst_metric {ret.worst_metric!r} is not a run-table column; "
            f"columns: {list(table.columns)}"
        )
    out = {}
    for name, sub in table[table["status"] != "error"].groupby("variant", sort=False):
        sub = sub.dropna(subset=[ret.worst_metric])
        ordered = sub.sort_values(
            [ret.worst_metric, "run"], ascending=[ret.worst_order == "smallest", True]
        )
        out[name] = ordered["run"].head(ret.worst_k).astype(int).tolist()
    return out


def _retain_worst(campaign: Campaign, out: Path) -> None:
    table = read_runs(out)
    frames = []
    for name, runs in worst_runs(table, campaign).items():
        if not runs:
            continue
        res = rerun(campaign, name, runs, signals=campaign.retention.signals)
        for b, run in enumerate(runs):
            frame = pd.DataFrame(res.outputs[:, :, b], columns=list(res.output_labels))
            frame.insert(0, "time", res.time)
            frame.insert(0, "run", int(run))
            frame.insert(0, "variant", name)
            frames.append(frame)
    if frames:
        (out / "trajectories").mkdir(exist_ok=True)
        _atomic_parquet(
            pd.concat(frames, ignore_index=True), out / "trajectories" / "worst.parquet"
        )
