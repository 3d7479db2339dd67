"""A campaign from a TOML file (parsed with :mod:`tomllib`, never evaluated).

The schema (every section but ``[loop]`` optional; documented in ``docs/campaigns.rst``)::

    [campaign]    name, runs, seed, t_final, chunk_size, engine, output_step
    [loop]        factory = a registered builder (ftcblocks.registry; default
                  "paper_loop"); the other keys are keyword arguments of the factory
    [[variants]]  name = "...", plus factory keyword arguments (one loop per variant), and
                  optionally params = { "key" = value } fixed for that variant's runs
    [params]      fixed parameter values common to every run ("key" or "key[i]" = value)
    [dispersions] "key" = { dist = "uniform" | "normal" | "truncated_normal" |
                  "log_uniform" | "choice" | "integers" | "misalignment", ...its arguments }
    [grid]        "key" = [values]  or  axis = { keys = ["key", ...], values = [...] }
    [metrics]     rmse_windows, tracking_tol, observer_rho
    [retention]   mode = "none" | "signals" | "failures" | "worst", signals, decimate,
                  worst_k, worst_metric, worst_order

A key or a distribution that is not known gets a :class:`ValueError` naming it and listing
what is allowed.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .._toml import read_toml
from ..overrides import did_you_mean
from .dispersions import DISTRIBUTIONS, Dispersions, Grid, parse_key
from .spec import Campaign, MetricOptions, Retention, Variant

__all__ = ["load_campaign", "campaign_from_dict", "SECTIONS"]

#: Allowed sections and their allowed keys (None: free keys, checked elsewhere).
SECTIONS: dict[str, tuple[str, ...] | None] = {
    "campaign": ("name", "runs", "seed", "t_final", "chunk_size", "engine", "output_step"),
    "loop": None,
    "variants": None,
    "params": None,
    "dispersions": None,
    "grid": None,
    "metrics": ("rmse_windows", "tracking_tol", "observer_rho"),
    "retention": ("mode", "signals", "decimate", "worst_k", "worst_metric", "worst_order"),
}


def _check_keys(table: Mapping, allowed, where: str) -> None:
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise ValueError(
            f"unknown key(s) {unknown} in {where}; allowed: {sorted(allowed)}"
            + did_you_mean(unknown, allowed)
        )


def _table(doc: Mapping, name: str) -> dict:
    value = doc.get(name, {})
    if not isinstance(value, Mapping):
        raise ValueError(f"[{name}] must be a table; got {type(value).__name__}")
    return dict(value)


def _distribution(key: str, spec) -> object:
    where = f"[dispersions] {key!r}"
    if not isinstance(spec, Mapping):
        raise ValueError(
            f'{where} must be a table such as {{ dist = "uniform", low = 0, high = 1 }}; '
            f"got {spec!r}"
        )
    spec = dict(spec)
    name = spec.pop("dist", None)
    if name not in DISTRIBUTIONS:
        raise ValueError(
            f"{where}: unknown distribution {name!r}; allowed: {sorted(DISTRIBUTIONS)}"
        )
    cls = DISTRIBUTIONS[name]
    _check_keys(spec, cls.fields, f"{where} ({name})")
    required = [f.name for f in dataclasses.fields(cls) if f.default is dataclasses.MISSING]
    missing = [f for f in required if f not in spec]
    if missing:
        raise ValueError(f"{where} ({name}) needs {missing}; its arguments are {list(cls.fields)}")
    try:
        return cls(**spec)
    except TypeError as err:
        raise ValueError(f"{where} ({name}): {err}") from None
    except ValueError as err:
        raise ValueError(f"{where}: {err}") from None


def _grid(table: Mapping) -> Grid:
    axes = {}
    for name, spec in table.items():
        if isinstance(spec, Mapping):
            _check_keys(spec, ("keys", "values"), f"[grid] {name!r}")
            if "keys" not in spec or "values" not in spec:
                raise ValueError(f"[grid] {name!r} needs both 'keys' and 'values'")
            keys = spec["keys"]
            if isinstance(keys, str) or not keys:
                raise ValueError(f"[grid] {name!r}: keys must be a non-empty list of keys")
            values = spec["values"]
        else:
            keys, values = [name], spec
        values = np.asarray(values, dtype=float) if _numeric_list(values) else None
        if values is None or values.ndim != 1 or values.size == 0:
            raise ValueError(f"[grid] {name!r}: values must be a non-empty list of numbers")
        axes[name] = (tuple(parse_key(k) for k in keys), values)
    return Grid(axes)


def _numeric_list(values) -> bool:
    return isinstance(values, list) and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in values
    )


def _metrics(table: Mapping) -> MetricOptions:
    _check_keys(table, SECTIONS["metrics"], "[metrics]")
    kw = {}
    if "rmse_windows" in table:
        windows = table["rmse_windows"]
        if not isinstance(windows, list) or not all(
            isinstance(w, list) and len(w) == 2 and _numeric_list(w) for w in windows
        ):
            raise ValueError(
                "[metrics] rmse_windows must be a list of [start, end] pairs of numbers [s] "
                f"(e.g. [[0.0, 20.0], [10.0, 20.0]]); got {windows!r}"
            )
        kw["rmse_windows"] = tuple(tuple(map(float, w)) for w in windows)
    for key in ("tracking_tol", "observer_rho"):
        if key in table:
            value = table[key]
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"[metrics] {key} must be a number; got {value!r}")
            kw[key] = float(value)
    return MetricOptions(**kw)


def campaign_from_dict(doc: Mapping, *, source: str = "<dict>") -> Campaign:
    """Build a :class:`~ftcblocks.campaigns.spec.Campaign` from a parsed TOML document.

    Parameters
    ----------
    doc : mapping
        The document (as :func:`tomllib.load` returns it).
    source : str, optional
        Where it came from (for messages).
    """
    _check_keys(doc, SECTIONS, f"the campaign file {source}")
    camp = _table(doc, "campaign")
    _check_keys(camp, SECTIONS["campaign"], "[campaign]")
    loop = _table(doc, "loop")
    factory = loop.pop("factory", "paper_loop")
    if not isinstance(factory, str):
        raise ValueError(
            f"[loop] factory must be the name of a registered builder; got {factory!r}"
        )
    variants_doc = doc.get("variants", [])
    if not isinstance(variants_doc, list):
        raise ValueError("variants must be an array of tables ([[variants]])")
    variants = []
    for i, v in enumerate(variants_doc):
        if not isinstance(v, Mapping):
            raise ValueError(f"[[variants]] number {i + 1} must be a table; got {v!r}")
        v = dict(v)
        name = v.pop("name", None)
        if not isinstance(name, str) or not name:
            raise ValueError(f'[[variants]] number {i + 1} needs a name = "..."')
        vparams = v.pop("params", {})
        if not isinstance(vparams, Mapping):
            raise ValueError(f"[[variants]] {name!r}: params must be a table of key = value")
        variants.append(
            Variant(name, v, {k: np.asarray(x, dtype=float) for k, x in vparams.items()})
        )
    if not variants:
        variants = [Variant("base", {})]
    params = {}
    for key, value in _table(doc, "params").items():
        parse_key(key)
        try:
            params[key] = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(
                f"[params] {key!r} must be a number or a (nested) list of numbers; got {value!r}"
            ) from None
    random = {}
    for key, spec in _table(doc, "dispersions").items():
        if isinstance(spec, Mapping) and "keys" in spec:
            spec = dict(spec)
            keys = spec.pop("keys")
            if isinstance(keys, str) or not isinstance(keys, list) or not keys:
                raise ValueError(f"[dispersions] {key!r}: keys must be a non-empty list of keys")
            random[key] = (tuple(parse_key(k) for k in keys), _distribution(key, spec))
        else:
            random[key] = (parse_key(key), _distribution(key, spec))
    seed = camp.get("seed", 0)
    if not isinstance(seed, int) or seed < 0:
        raise ValueError(f"[campaign] seed must be an integer >= 0; got {seed!r}")
    disp = Dispersions(random, _grid(_table(doc, "grid")), seed)
    ret = _table(doc, "retention")
    _check_keys(ret, SECTIONS["retention"], "[retention]")
    kw = {
        k: camp[k]
        for k in ("name", "runs", "t_final", "chunk_size", "engine", "output_step")
        if k in camp
    }
    return Campaign(
        factory=factory,
        factory_kwargs=loop,
        variants=tuple(variants),
        params=params,
        dispersions=disp,
        metrics=_metrics(_table(doc, "metrics")),
        retention=Retention(**ret),
        **kw,
    )


def load_campaign(path: str | Path) -> Campaign:
    """Read a campaign TOML file.

    Parameters
    ----------
    path : str or Path
        The file.
    """
    path = Path(path)
    doc = read_toml(path, "campaign file")
    return campaign_from_dict(doc, source=str(path))
