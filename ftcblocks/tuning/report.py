"""A tuning study's outputs: trials table, best candidate files, held-out validation, report.

``best.toml`` is a scenario file (``ftcblocks simulate --scenario best.toml``, or
``scenario = "best.toml"`` in a campaign's ``[loop]``): the campaign's scenario with the
tuned values that are scenario values written into its parameter tables (a tuned loop key
that is not, such as the saturation-aware law's ``controller.k_xi``, is named in a comment).
``best_params.toml`` holds every tuned value as a campaign ``[params]`` table, for keys of
any block.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from ..campaigns.stats import QUANTILE_DEFINITION, sample_quantile, wilson_interval
from ..scenario_files import table_fields
from .config import TuningConfig
from .objective import THRUST_MEASURES
from .study import (
    INFEASIBLE,
    _margin_params,
    best_trial,
    candidate_id,
    candidate_margin,
    evaluate_candidate,
    study_trials,
)

__all__ = ["write_outputs", "scenario_tables", "pareto_front", "SCENARIO_TABLES"]

#: Block prefix of a loop parameter key → the scenario file table holding it.
SCENARIO_TABLES = {
    "controller": "controller_gains",
    "observer": "observer_gains",
    "performance": "performance",
    "fault": "fault",
}


def _toml_value(v) -> str:
    arr = np.asarray(v, float)
    if arr.ndim == 0:
        return repr(float(arr))
    return "[" + ", ".join(_toml_value(x) for x in arr) + "]"


def scenario_tables(config: TuningConfig, values: Mapping[str, float]) -> tuple[dict, dict]:
    """The tuned values as scenario tables and as full campaign parameter values.

    Parameters
    ----------
    config : TuningConfig
        The study.
    values : mapping
        The candidate (key → value).

    Returns
    -------
    (dict, dict)
        Scenario table → field → value (keys the scenario files know), and key → full
        parameter value for every tuned parameter.
    """
    full = _margin_params(config.with_(campaign=config.campaign.with_(params={})), values)
    tables: dict[str, dict] = {}
    for key, value in full.items():
        block, name = key.split(".", 1)
        table = SCENARIO_TABLES.get(block)
        if table is not None and name in table_fields(table):
            tables.setdefault(table, {})[name] = value
    return tables, full


def _in_tables(key: str, tables: dict) -> bool:
    block, name = key.split(".", 1)
    return name in tables.get(SCENARIO_TABLES.get(block, ""), {})


def _write_best(config: TuningConfig, out: Path, values: Mapping[str, float]) -> list[Path]:
    from ..scenario_files import load_scenario

    tables, full = scenario_tables(config, values)
    camp = config.design_campaign()
    base = {**camp.factory_kwargs, **camp.variants[0].kwargs}.get("scenario", "paper")
    lines = [
        f"# Best candidate of the tuning study {config.name!r} (variant {config.variant_name}).",
        "# A scenario file: ftcblocks simulate --scenario best.toml",
        f'base = "{base}"',
        f'name = "{config.name}-best"',
    ]
    outside = [k for k in full if not _in_tables(k, tables)]
    if outside:
        lines += [
            f"# Tuned but not scenario values: {', '.join(outside)}; every tuned value is in",
            "# best_params.toml (a campaign [params] table, or simulate --set KEY=VALUE).",
        ]
    for table, fields in tables.items():
        lines += ["", f"[{table}]"] + [f"{k} = {_toml_value(v)}" for k, v in fields.items()]
    path = out / "best.toml"
    path.write_text("\n".join(lines) + "\n")
    # The file must give back what was tuned: read it the way users will and compare.
    from ..paper import paper_loop

    loop = paper_loop(load_scenario(path))
    for key, value in full.items():
        if _in_tables(key, tables) and not np.allclose(
            np.asarray(loop.params[key], float), value, rtol=0, atol=0
        ):
            raise RuntimeError(f"best.toml does not give back {key} = {value}")
    params = out / "best_params.toml"
    params.write_text(
        "# The best candidate as a campaign [params] table.\n[params]\n"
        + "".join(f'"{k}" = {_toml_value(v)}\n' for k, v in full.items())
    )
    return [path, params]


def pareto_front(points: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated points (maximise column 0, minimise column 1).

    Parameters
    ----------
    points : ndarray, shape (n, 2)
        (lower bound, thrust) per candidate.
    """
    pts = np.asarray(points, float)
    keep = []
    for i, (b, t) in enumerate(pts):
        dominated = np.any(
            (pts[:, 0] >= b) & (pts[:, 1] <= t) & ((pts[:, 0] > b) | (pts[:, 1] < t))
        )
        if not dominated:
            keep.append(i)
    return np.array(keep, dtype=int)


def _validation_entry(config, table, stats, margin) -> dict:
    lo, hi = (
        wilson_interval(stats["held"], stats["n"]) if stats["n"] else (math.nan, math.nan)
    )
    clo, chi = (
        wilson_interval(stats["held_controllable"], stats["n_controllable"])
        if stats["n_controllable"]
        else (math.nan, math.nan)
    )
    sim = table[table["status"] != "error"]
    ctrl = sim[sim["controllable"].astype(bool)]
    thrust = {}
    for name, col in THRUST_MEASURES.items():
        v = ctrl[col].to_numpy(float)
        v = v[np.isfinite(v)]
        thrust[name] = (
            {f"q{q:g}": float(sample_quantile(v, q)) for q in (0.5, 0.95, 1.0)}
            if v.size
            else {}
        )
    return {
        "runs": stats["n"],
        "p_held": stats["p_held"],
        "p_held_interval95": [lo, hi],
        "n_controllable": stats["n_controllable"],
        "p_held_controllable": stats["p_held_controllable"],
        "p_held_controllable_interval95": [clo, chi],
        "lower_bound": stats["lower_bound"],
        "thrust_measure": stats["thrust"],
        "thrust": thrust,
        "disk_margin": margin,
    }


def _validate(config: TuningConfig, out: Path, values, scheduler, workers) -> dict:
    if config.holdout_seed == config.seed:
        raise ValueError("the held-out seed must differ from the tuning seed")
    result = {
        "objective": config.objective.describe(),
        "tuning_seed": config.seed,
        "holdout_seed": config.holdout_seed,
        "runs": config.holdout_runs,
        "interval": "two-sided 95 % Wilson score intervals; lower_bound is the objective's",
        "quantiles": f"over the controllable runs; {QUANTILE_DEFINITION}",
    }
    for name, cand in (("baseline", {}), ("best", values)):
        table, stats = evaluate_candidate(
            config, cand, out / "validation" / name, runs=config.holdout_runs,
            seed=config.holdout_seed, scheduler=scheduler, workers=workers,
        )  # fmt: skip
        try:
            margin = candidate_margin(config, cand)
        except ValueError:
            margin = None
        result[name] = {"params": dict(cand), **_validation_entry(config, table, stats, margin)}
    return result


def _figures(trials: pd.DataFrame, config: TuningConfig, out: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    files = []
    done = trials[trials["state"].isin(["COMPLETE", "PRUNED"])].sort_values("number")
    fig, ax = plt.subplots(figsize=(7, 4))
    if not done.empty:
        v = done["value"].to_numpy(float)
        full = (done["state"] == "COMPLETE").to_numpy() & (v > INFEASIBLE)
        ax.plot(done["number"][full], v[full], "o", label="evaluated on every rung")
        pr = (done["state"] == "PRUNED").to_numpy()
        if "lower_bound" in done:
            ax.plot(done["number"][pr], done["lower_bound"][pr], "x", color="0.5",
                    label="pruned (bound at its last rung)")  # fmt: skip
        best = np.maximum.accumulate(np.where(full, v, -np.inf))
        ax.step(done["number"], np.where(np.isfinite(best), best, np.nan), where="post",
                color="C3", label="best so far")  # fmt: skip
    ax.set_xlabel("trial")
    ax.set_ylabel("objective (lower bound of P(held | controllable))")
    ax.set_title(f"{config.name}: convergence")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    files.append(out / "convergence.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4))
    full = done[(done["state"] == "COMPLETE") & (done.get("feasible") == True)]  # noqa: E712
    if "runs" in full:
        full = full[full["runs"] == config.racing.runs]
    if not full.empty:
        pts = full[["lower_bound", "thrust"]].to_numpy(float)
        ax.plot(pts[:, 1], pts[:, 0], "o", color="C0", alpha=0.6, label="feasible candidates")
        front = pareto_front(pts)
        f = pts[front][np.argsort(pts[front, 1])]
        ax.step(f[:, 1], f[:, 0], where="post", color="C3", label="Pareto front")
    obj = config.objective
    ax.set_xlabel(f"thrust measure ({obj.thrust}, q{obj.thrust_quantile:g})")
    ax.set_ylabel("lower bound of P(held | controllable)")
    ax.set_title(f"{config.name}: bound vs thrust at {config.racing.runs} runs")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    files.append(out / "front.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)
    return files


def _fmt(v) -> str:
    if isinstance(v, (float, np.floating)):
        return f"{v:.4g}"
    return str(v)


def write_outputs(
    config: TuningConfig,
    out: Path,
    *,
    validate: bool = True,
    scheduler: str = "inproc",
    workers: int = 1,
    best_files: bool = True,
) -> dict:
    """Write ``trials.parquet``, ``best.toml``, ``validation.json``, figures, ``report.md``.

    Parameters
    ----------
    config : TuningConfig
        The study.
    out : Path
        Its folder.
    validate : bool, optional
        Run the held-out validation.
    scheduler, workers : optional
        Where the validation's runs execute.
    best_files : bool, optional
        Write ``best.toml`` and ``best_params.toml``.
    """
    out = Path(out)
    trials = study_trials(out)
    files = [out / "trials.parquet"]
    trials.to_parquet(files[0])
    best = best_trial(trials, config)
    values = {} if best is None else {k: float(best[k]) for k in config.space.keys}
    validation = None
    if best is not None and best_files:
        files += _write_best(config, out, values)
        if validate:
            validation = _validate(config, out, values, scheduler, workers)
            files.append(out / "validation.json")
            files[-1].write_text(json.dumps(validation, indent=2, default=float))
    files += _figures(trials, config, out)
    counts = trials["state"].value_counts().to_dict() if not trials.empty else {}
    runs_used = 0
    ev = out / "evaluations"
    if ev.exists():
        for folder in ev.iterdir():
            for f in (folder / "runs").glob("*.parquet"):
                runs_used += len(pd.read_parquet(f, columns=["run"]))
    lines = [
        f"# Tuning study `{config.name}`",
        "",
        f"Design: variant `{config.variant_name}` of campaign `{config.campaign.name}`; "
        f"tuning seed {config.seed} (every candidate sees the same draws).",
        "",
        f"**Objective.** {config.objective.describe()}. Infeasible candidates score below "
        f"{INFEASIBLE:g}.",
        "",
        "**Constraints.** "
        + (
            f"multiloop disk margin of the sampled loop ≥ {config.constraints.min_disk_margin:g}"
            if config.constraints.min_disk_margin is not None
            else "no margin constraint"
        )
        + "; "
        + (
            f"thrust measure ≤ {config.constraints.max_thrust:g}"
            if config.constraints.max_thrust is not None
            else "no thrust constraint"
        )
        + ".",
        "",
        f"**Search.** Optuna {config.sampler.upper()} sampler (seed {config.sampler_seed}); "
        f"racing by successive halving on rungs of {config.racing.rungs} runs (factor "
        f"{config.racing.factor}).",
        "",
        f"**Budget.** {len(trials)} trials ({', '.join(f'{k}: {v}' for k, v in counts.items())}); "
        f"{runs_used} campaign runs simulated while tuning.",
        "",
        "## Search space",
        "",
        "| key | low | high | log |",
        "|---|---|---|---|",
    ]
    lines += [f"| `{d.key}` | {d.low:g} | {d.high:g} | {d.log} |" for d in config.space.dimensions]
    lines += ["", "## Best candidate", ""]
    if best is None:
        lines += ["No feasible candidate was evaluated on the full run count."]
    else:
        lines += [f"Trial {int(best['number'])} (candidate `{candidate_id(values)}`):", ""]
        lines += [f"- `{k}` = {v:.6g}" for k, v in values.items()]
        lines += [
            "",
            f"At {config.racing.runs} runs: P(held | controllable) = "
            f"{_fmt(best['p_held_controllable'])}, lower bound {_fmt(best['lower_bound'])}, "
            f"thrust measure {_fmt(best['thrust'])}.",
        ]
    if validation is not None:
        lines += [
            "",
            f"## Held-out validation (seed {validation['holdout_seed']}, "
            f"{validation['runs']} runs)",
            "",
            "| | P(held) [95 %] | P(held given controllable) [95 %] | lower bound | thrust "
            "measure | disk margin |",
            "|---|---|---|---|---|---|",
        ]
        for name in ("baseline", "best"):
            e = validation[name]
            lines.append(
                f"| {name} | {_fmt(e['p_held'])} [{_fmt(e['p_held_interval95'][0])}, "
                f"{_fmt(e['p_held_interval95'][1])}] | {_fmt(e['p_held_controllable'])} "
                f"[{_fmt(e['p_held_controllable_interval95'][0])}, "
                f"{_fmt(e['p_held_controllable_interval95'][1])}] | {_fmt(e['lower_bound'])} | "
                f"{_fmt(e['thrust_measure'])} | {_fmt(e['disk_margin'])} |"
            )
        lines += ["", f"Intervals: {validation['interval']}; quantiles: {validation['quantiles']}."]
    lines += ["", "## Figures", "", "![convergence](convergence.png)", ""]
    lines += ["![front](front.png)", ""]
    files.append(out / "report.md")
    files[-1].write_text("\n".join(lines))
    return {"trials": trials, "best": best, "validation": validation, "files": files}
