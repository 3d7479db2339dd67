"""``ftcblocks simulate``: run one loop and write its trajectory and metrics."""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

from ..cli_options import positive_float
from ..names import (
    CONTROLLERS,
    DEPRECATED_ENGINES,
    ENGINES,
    MODELS,
    OBSERVERS,
    PLANTS,
    ROBUST_TERMS,
    SATURATION_MODES,
    SCENARIO_NAMES,
    TIMEBASES,
)
from ..names import PAPER_OUTPUTS as LOOP_OUTPUTS

if TYPE_CHECKING:
    from ..scenarios import Scenario

# The loop, the engines, numpy and pandas are imported by the functions that run, so that
# ``ftcblocks simulate --help`` and its argument errors import nothing heavy.

__all__ = ["run", "add_parser", "TRAJECTORY_COLUMNS", "write_float_csv"]

#: Signal bases written to trajectory.csv, in order: the loop's outputs up to the true
#: lumped disturbance (the observer's rates and the sources are left out).
TRAJECTORY_COLUMNS = LOOP_OUTPUTS[: LOOP_OUTPUTS.index("d_l") + 1]

#: Parameter prefix → the scenario's parameter objects whose fields share the parameters'
#: names: an override of such a parameter is checked by that class, as in a scenario file.
_CHECKED_BY = {
    "plant": ("plant",),
    "model": ("plant",),
    "fault": ("fault",),
    "observer": ("observer_gains",),
    "controller": ("controller_gains",),
    "performance": ("performance",),
    "reference": ("reference.harmonic",),
    "disturbance": ("disturbance.harmonic",),
}


def write_float_csv(frame, path) -> None:
    """Write a frame of float columns as ``frame.to_csv(path, index=False)`` would.

    The same bytes as pandas (shortest round-trip repr of each float, an empty field for NaN,
    ``inf``/``-inf``), in about half its time: pandas' writer takes seconds for a 20 s run
    recorded every millisecond, most of a warm ``ftcblocks simulate``.

    Parameters
    ----------
    frame : pandas.DataFrame
        Float columns only (no index is written).
    path : path-like
        The file to write.
    """
    import numpy as np

    rows = np.asarray(frame.to_numpy(dtype=float)).tolist()
    lines = [",".join(str(c) for c in frame.columns)]
    for row in rows:
        line = ",".join(map(repr, row))
        if "nan" in line:  # pandas writes NaN as an empty field
            line = ",".join("" if x != x else repr(x) for x in row)
        lines.append(line)
    Path(path).write_text("\n".join(lines) + "\n")


def _check_overrides(sc: Scenario, params: dict, *, model: str = "paper") -> None:
    """Raise the parameter class's ValueError for an override it would refuse."""
    for key, value in params.items():
        prefix, _, name = key.partition(".")
        if prefix == "model" and model != "paper":
            continue  # the rigid-body model's keys are checked by its blocks' layouts
        for path in _CHECKED_BY.get(prefix, ()):
            obj = sc
            for attr in path.split("."):
                obj = getattr(obj, attr, None)
            if not dataclasses.is_dataclass(obj):
                continue
            if name in {f.name for f in dataclasses.fields(obj)}:
                try:
                    dataclasses.replace(obj, **{name: value})
                except ValueError as err:
                    raise ValueError(f"--set {key}: {err}") from None


def run(
    out_dir: str | Path,
    *,
    scenario: str | Path | Scenario = "paper",
    observer: str = "ilo",
    controller: str = "ppb",
    timebase: str = "sampled",
    h: float = 1e-3,
    t_final: float | None = None,
    engine: str = "compiled",
    plant: str | None = None,
    model: str = "paper",
    saturation: str = "none",
    robust: str | None = None,
    epsilon: float | None = None,
    overrides: Iterable[str] = (),
    fdi: bool = False,
    reconfigure: bool = False,
) -> dict:
    """Simulate one loop and write ``trajectory.csv`` and ``metrics.json`` to ``out_dir``.

    Parameters
    ----------
    out_dir : str or Path
        Output folder (created).
    scenario : str, Path or Scenario
        Scenario preset name, or a ``.toml`` scenario file
        (:mod:`ftcblocks.scenario_files`).
    observer : {'ilo', 'tlo'}
        Observer variant.
    controller : {'ppb', 'backstepping'}
        Controller variant.
    timebase : {'sampled', 'continuous'}
        Model timebase.
    h : float
        Sample time of the sampled model [s].
    t_final : float, optional
        Horizon [s] (the scenario's if omitted).
    engine : {'compiled', 'interpreted', 'control'}
        Simulation engine.
    plant : {'paper', 'rigid-body'}, optional
        Truth plant: the paper's model or the exact rigid body (default: the scenario's
        ``truth``).
    model : {'paper', 'rigid-body'}
        Nominal model of the observer and the controller (see
        :func:`~ftcblocks.paper.paper_loop`).
    saturation : {'none', 'auxiliary'}
        The paper's law or the saturation-aware one at ``fault.thrust_limit``.
    robust : {'sgn', 'tanh'}, optional
        Robust term of the controller (default: ``'sgn'`` sampled, ``'tanh'`` continuous).
    epsilon : float, optional
        Boundary-layer width of ``'tanh'`` (default: the scenario's).
    overrides : iterable of str, optional
        Block parameters as ``'KEY=VALUE'`` (:func:`~ftcblocks.overrides.parse_overrides`),
        e.g. ``'fault.effectiveness=[1, 1, 1, 0.5]'``; a parameter the scenario's parameter
        classes own is checked by that class.
    fdi : bool, optional
        Add the fault diagnosis; ``metrics.json`` then has an ``fdi`` object.
    reconfigure : bool, optional
        Also reallocate the thrust on the diagnosis's alarm (needs ``fdi``).

    Returns
    -------
    dict
        The metrics written to ``metrics.json``.
    """
    from ..engines.api import simulate, trajectory_frame
    from ..errors import BoundViolationError
    from ..metrics import tracking_metrics
    from ..overrides import loop_parameters, parse_overrides
    from ..paper import paper_loop
    from ..scenario_files import resolve_scenario
    from ..scenarios import Scenario

    out = Path(out_dir)
    sc = resolve_scenario(scenario)
    loop = paper_loop(
        sc,
        plant=plant,
        model=model,
        saturation=saturation,
        observer=observer,
        controller=controller,
        timebase=timebase,
        h=h,
        robust=robust,
        epsilon=epsilon,
        fdi=fdi,
        reconfigure=reconfigure,
    )
    params = parse_overrides(overrides, loop_parameters(loop))
    _check_overrides(sc, params, model=model)
    start = time.perf_counter()
    resp = simulate(loop, t_final, engine=engine, on_violation="truncate", params=params)
    elapsed = time.perf_counter() - start
    frame = trajectory_frame(resp)
    out.mkdir(parents=True, exist_ok=True)  # only now: a refused run leaves no folder
    cols = ["time"] + [
        c for base in TRAJECTORY_COLUMNS for c in frame.columns if c.startswith(base + "[")
    ]
    write_float_csv(frame[cols], out / "trajectory.csv")
    metrics = tracking_metrics(frame)
    violation = resp.violation
    if isinstance(violation, BoundViolationError):
        # The kept samples end just before the loss: the run as a whole did not hold it.
        metrics["bound_held"]["value"] = False
        metrics["bound_held"]["definition"] += (
            f"; the run stopped when the error left the bound at t = {violation.time:.6g} s"
        )
    metrics.update(_outcome_entries(loop, frame, violation, params, t_final or sc.t_final))
    if fdi:
        metrics["fdi"] = _fdi_metrics(frame)
    metrics["run"] = {
        **loop.ftc.labels,
        "engine": engine,
        "scenario_source": str(scenario) if not isinstance(scenario, Scenario) else sc.name,
        "params": {k: v.tolist() if hasattr(v, "tolist") else v for k, v in params.items()},
        "wall_time_s": elapsed,
        "stopped": None
        if violation is None
        else {
            "reason": type(violation).__name__,
            "time": violation.time,
            "axis": violation.axis,
            "message": str(violation),
        },
    }
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
    return metrics


def _outcome_entries(loop, frame, violation, params: dict, t_final: float) -> dict:
    """metrics.json's ``outcome``, ``sigma_min`` and ``controllable`` (ftcblocks.outcomes)."""
    import numpy as np

    from ..metrics import signal_block
    from ..outcomes import OUTCOME_DEFINITIONS, OUTCOMES, classify_outcome, controllability
    from ..overrides import loop_parameters

    e = signal_block(frame, "e")
    lo, hi = signal_block(frame, "bound_lo"), signal_block(frame, "bound_hi")
    values = {**loop_parameters(loop), **params}
    step = loop.dt if loop.dt not in (0, None, True) else 1e-3
    times = np.linspace(0.0, t_final, int(round(t_final / step)) + 1)
    smin, ok = controllability(times, values)
    return {
        "outcome": {
            "value": classify_outcome(e, lo, hi, violation),
            "definition": "; ".join(f"{k}: {OUTCOME_DEFINITIONS[k]}" for k in OUTCOMES[:-1]),
        },
        "sigma_min": {"value": smin, "definition": OUTCOME_DEFINITIONS["sigma_min"]},
        "controllable": {"value": ok, "definition": OUTCOME_DEFINITIONS["controllable"]},
    }


def _fdi_metrics(frame) -> dict:
    """The diagnosis at the end of the run (see ftcblocks.blocks.diagnosis)."""
    on = frame.index[frame["alarm"] > 0.5]
    last = frame.iloc[-1]

    def vec(base):
        return [float(last[c]) for c in frame.columns if c.startswith(base + "[")]

    return {
        "detected_at": float(frame.loc[on[0], "time"]) if len(on) else None,
        "isolated": [i for i, v in enumerate(vec("isolated")) if v > 0.5],
        "effectiveness_estimate": vec("lambda_hat"),
        "effectiveness_std": vec("lambda_std"),
        "bias_estimate": vec("bias_hat"),
        "definition": "detected_at: first time the CUSUM alarm is on [s] (null: never); "
        "isolated: 0-based thrusters the isolation test chose (empty before a decision); "
        "estimates at the end of the run (bias: of the isolated thrusters, 0 elsewhere)",
    }


def _main(args: argparse.Namespace) -> int:
    # Bad values raise ValueError; ftcblocks.cli.main reports them in one line (exit code 2).
    metrics = run(
        args.out,
        scenario=args.scenario,
        observer=args.observer,
        controller=args.controller,
        timebase=args.timebase,
        h=args.h,
        t_final=args.t_final,
        engine=args.engine,
        plant=args.plant,
        model=args.model,
        saturation=args.saturation,
        robust=args.robust,
        epsilon=args.epsilon,
        overrides=args.set,
        fdi=args.fdi or args.reconfigure,
        reconfigure=args.reconfigure,
    )
    stopped = metrics["run"]["stopped"]
    print(
        f"wrote {args.out}/trajectory.csv and metrics.json ({metrics['run']['wall_time_s']:.1f} s)"
    )
    print(
        "RMSE [rad]:",
        ", ".join(f"{v:.4g}" for v in metrics["rmse"]["value"]),
        "| bound held:",
        metrics["bound_held"]["value"],
        "| outcome:",
        metrics["outcome"]["value"],
    )
    if stopped:
        print("run stopped:", stopped["message"])
        return 1
    return 0


def add_parser(subparsers) -> None:
    """Register ``simulate`` on an argparse sub-parser collection."""
    p = subparsers.add_parser(
        "simulate",
        help="simulate one closed loop",
        description="Simulate the paper's loop (or a variant) and write "
        "trajectory.csv and metrics.json.",
    )
    p.add_argument(
        "--scenario",
        default="paper",
        metavar="NAME|FILE.toml",
        help=f"a preset ({', '.join(sorted(SCENARIO_NAMES))}) or a scenario file "
        "(schema: ftcblocks.scenario_files)",
    )
    p.add_argument("--observer", default="ilo", choices=list(OBSERVERS))
    p.add_argument("--controller", default="ppb", choices=list(CONTROLLERS))
    p.add_argument("--timebase", default="sampled", choices=TIMEBASES)
    p.add_argument(
        "--h", type=positive_float, default=1e-3, help="sample time of the sampled model [s]"
    )
    p.add_argument("--t-final", type=positive_float, default=None, help="horizon [s] (default 20)")
    p.add_argument("--engine", default="compiled", choices=[*ENGINES, *DEPRECATED_ENGINES])
    p.add_argument(
        "--plant", default=None, choices=list(PLANTS), help="truth plant (default: the scenario's)"
    )
    p.add_argument(
        "--model",
        default="paper",
        choices=list(MODELS),
        help="nominal model of the observer and the controller (default: the paper's)",
    )
    p.add_argument(
        "--saturation",
        default="none",
        choices=list(SATURATION_MODES),
        help="the paper's law or the saturation-aware one at fault.thrust_limit",
    )
    p.add_argument(
        "--robust",
        default=None,
        choices=list(ROBUST_TERMS),
        help="robust term (default: sgn sampled, tanh continuous)",
    )
    p.add_argument(
        "--epsilon",
        type=positive_float,
        default=None,
        help="boundary-layer width of tanh (default: the scenario's)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a block parameter, e.g. --set 'fault.effectiveness=[1, 1, 1, 0.5]' "
        "(repeatable; values are Python literals: numbers or lists)",
    )
    p.add_argument("--fdi", action="store_true",
                   help="add the fault diagnosis (metrics.json gains an 'fdi' object)")
    p.add_argument("--reconfigure", action="store_true",
                   help="reallocate the thrust on the diagnosis's alarm (implies --fdi)")
    p.add_argument("--out", default="results/simulate", help="output folder")
    p.set_defaults(func=_main)
