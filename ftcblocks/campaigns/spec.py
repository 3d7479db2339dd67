"""What a campaign is: a loop (or a function that builds one), its variants, dispersions,
a number of runs, the metrics to keep and the trajectories to retain."""

from __future__ import annotations

import hashlib
import inspect
import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace

import control as ct
import numpy as np

from ..engines.api import BATCH_ENGINES, resolve_engine
from ..overrides import check_parameter_keys, did_you_mean
from ..registry import builder_aliases, canonical_builder_name, get_builder
from .dispersions import Dispersions, parse_key

__all__ = [
    "Campaign",
    "Variant",
    "MetricOptions",
    "Retention",
    "RETENTION_MODES",
    "INITIAL_STATE",
    "ENGINES",
]

#: Trajectory retention modes (see :class:`Retention`).
RETENTION_MODES = ("none", "signals", "failures", "worst")

#: Engines a campaign runs on (see :func:`~ftcblocks.campaigns.runner.simulate_runs`): the
#: batch engines, whose capabilities are in :data:`ftcblocks.engines.api.ENGINE_CAPABILITIES`.
ENGINES = BATCH_ENGINES

#: Pseudo-parameter key of the loop's initial state (entries ``x0[i]``).
INITIAL_STATE = "x0"


def _finite_positive(value) -> bool:
    return (
        isinstance(value, (int, float, np.integer, np.floating))
        and not isinstance(value, bool)
        and bool(np.isfinite(value))
        and value > 0
    )


@dataclass(frozen=True)
class Variant:
    """One loop of the campaign: a name and the factory's keyword arguments for it.

    Parameters
    ----------
    name : str
        Label in the run table (``variant`` column).
    kwargs : dict
        Keyword arguments added to the campaign's ``factory_kwargs``.
    params : dict, optional
        Fixed parameter values of this variant's runs (``'key'`` → value), over the
        campaign's ``params`` (e.g. the exact-model design's ``model.inertia``, which only
        that variant's loop has).
    """

    name: str
    kwargs: dict = field(default_factory=dict)
    params: dict = field(default_factory=dict)

    def __post_init__(self):
        for key in self.params:
            parse_key(key)


@dataclass(frozen=True)
class MetricOptions:
    """Definitions of the summary metrics (see :mod:`ftcblocks.campaigns.summary`).

    Parameters
    ----------
    rmse_windows : tuple of (float, float), optional
        Windows [s] of the tracking RMSE; ``None`` entries mean the whole run and the
        second half [T/2, T] (the default).
    tracking_tol : float, optional
        Threshold of the tracking convergence time [rad].
    observer_rho : float, optional
        Observer convergence threshold as a fraction of the axis's peak abs(d_l).
    """

    rmse_windows: tuple | None = None
    tracking_tol: float = 0.01
    observer_rho: float = 0.20

    def __post_init__(self):
        if not _finite_positive(self.tracking_tol):
            raise ValueError(
                "[metrics] tracking_tol must be a finite number > 0 [rad]; "
                f"got {self.tracking_tol!r}"
            )
        if not (_finite_positive(self.observer_rho) and self.observer_rho <= 1):
            raise ValueError(
                f"[metrics] observer_rho must be a fraction in (0, 1]; got {self.observer_rho!r}"
            )

    def windows(self, t_final: float) -> tuple[tuple[float, float], ...]:
        """The RMSE windows for a horizon ``t_final`` [s].

        Parameters
        ----------
        t_final : float
            Horizon [s].
        """
        if self.rmse_windows is None:
            return ((0.0, float(t_final)), (0.5 * t_final, float(t_final)))
        out = []
        for w in self.rmse_windows:
            lo, hi = map(float, w)
            if not 0 <= lo < hi <= t_final:
                raise ValueError(
                    f"rmse window {w} must satisfy 0 <= start < end <= t_final = {t_final}"
                )
            out.append((lo, hi))
        return tuple(out)


@dataclass(frozen=True)
class Retention:
    """Which trajectories a campaign keeps besides its run table.

    Parameters
    ----------
    mode : {'none', 'signals', 'failures', 'worst'}
        Nothing; the chosen signals of every run, decimated; those of the runs that did
        not reach the horizon; or the ``worst_k`` runs by ``worst_metric`` per variant,
        re-run at full resolution once the campaign is done.
    signals : tuple of str, optional
        Signals to keep (base names or labels).
    decimate : int, optional
        Keep every ``decimate``-th sample of the campaign's output grid.
    worst_k : int, optional
        How many worst runs per variant (mode ``'worst'``; the figures use it too).
    worst_metric : str, optional
        Run-table column that ranks the runs.
    worst_order : {'smallest', 'largest'}, optional
        Whether the smallest or largest value is the worst.
    """

    mode: str = "none"
    signals: tuple = ("e", "bound_lo", "bound_hi")
    decimate: int = 1
    worst_k: int = 3
    worst_metric: str = "min_margin"
    worst_order: str = "smallest"

    def __post_init__(self):
        if self.mode not in RETENTION_MODES:
            raise ValueError(
                f"[retention] mode {self.mode!r} is not known; allowed: {list(RETENTION_MODES)}"
            )
        if isinstance(self.signals, str):
            sig = (self.signals,)
        elif isinstance(self.signals, (list, tuple)):
            sig = tuple(self.signals)
        else:
            sig = ()
        if not sig or not all(isinstance(s, str) for s in sig):
            raise ValueError(f"[retention] signals must be a list of names; got {self.signals!r}")
        object.__setattr__(self, "signals", sig)
        for name in ("decimate", "worst_k"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 1:
                raise ValueError(f"[retention] {name} must be an integer >= 1; got {v!r}")
        if self.worst_order not in ("smallest", "largest"):
            raise ValueError(
                f"[retention] worst_order must be 'smallest' or 'largest'; got {self.worst_order!r}"
            )


def resolve_factory(factory: str | Callable) -> Callable:
    """The loop factory: a callable, or the name of a registered builder.

    A name (read from a configuration file, say) only ever selects a builder of
    :mod:`ftcblocks.registry` (``'paper_loop'``; its older spelling
    ``'ftcblocks.paper:paper_loop'`` is an alias): nothing else a file names is imported
    or called.  A user's own factory is passed as a callable from Python, or registered
    with :func:`~ftcblocks.registry.register_builder`.

    Parameters
    ----------
    factory : str or callable
        The factory.

    Raises
    ------
    ValueError
        A name that is not registered (the registered names are listed).
    """
    if callable(factory):
        return factory
    try:
        return get_builder(factory)
    except ValueError as err:
        raise ValueError(f"[loop] factory: {err}") from None


def _check_factory_keywords(fn: Callable, kwargs: dict, variant: str) -> None:
    """Refuse a keyword the factory does not take (from [loop] or [[variants]]), by name."""
    try:
        params = inspect.signature(fn).parameters
    except (TypeError, ValueError):  # no signature to read: the call itself will tell
        return
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return
    allowed = [n for n, p in params.items() if p.kind is not inspect.Parameter.POSITIONAL_ONLY]
    unknown = sorted(set(kwargs) - set(allowed))
    if unknown:
        raise ValueError(
            f"variant {variant!r}: unknown key(s) {unknown} in [loop] or [[variants]]: not "
            f"keywords of the loop factory; allowed: {', '.join(sorted(allowed))}"
            + did_you_mean(unknown, allowed)
        )


def _factory_label(factory: str | Callable):
    """How a factory is written in the manifest: a builder by its registered name."""
    return canonical_builder_name(factory) if isinstance(factory, str) else factory


def _jsonable(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if callable(value):
        return f"{getattr(value, '__module__', '?')}:{getattr(value, '__qualname__', '?')}"
    if isinstance(value, float) and not np.isfinite(value):
        return str(value)
    return value


@dataclass(frozen=True)
class Campaign:
    """A Monte Carlo campaign over one loop (or a loop factory) and its variants.

    Parameters
    ----------
    factory : str or callable
        Builds the loop: ``factory(**factory_kwargs, **variant.kwargs)`` must return an
        interconnected diagram (e.g. :func:`~ftcblocks.paper.paper_loop`).  A string names
        a builder of :mod:`ftcblocks.registry` (``'paper_loop'``).
    factory_kwargs : dict, optional
        Keyword arguments common to every variant.
    variants : tuple of Variant, optional
        The loops compared; every variant runs the same draws (run i is the same fault
        under each), so their differences are paired.
    params : dict, optional
        Fixed parameter values for every run (``'key'`` or ``'key[i]'`` → value).
    dispersions : Dispersions, optional
        What varies between runs, and the seed.
    runs : int, optional
        Runs per variant.
    t_final : float, optional
        Horizon [s].
    chunk_size : int, optional
        Runs per batch handed to the engine (results never depend on it).
    engine : str, optional
        Engine name passed to :func:`~ftcblocks.campaigns.runner.simulate_runs`.
    output_step : float or None, optional
        Spacing of the recorded outputs the metrics are computed on [s] (a whole multiple
        of the loop's sample time; None: every step).
    metrics : MetricOptions, optional
        Metric definitions.
    retention : Retention, optional
        Trajectories to keep.
    name : str, optional
        Campaign name.
    """

    factory: str | Callable = "paper_loop"
    factory_kwargs: dict = field(default_factory=dict)
    variants: tuple = (Variant("base"),)
    params: dict = field(default_factory=dict)
    dispersions: Dispersions = field(default_factory=Dispersions)
    runs: int = 100
    t_final: float = 20.0
    chunk_size: int = 100
    engine: str = "compiled"
    output_step: float | None = 0.01
    metrics: MetricOptions = field(default_factory=MetricOptions)
    retention: Retention = field(default_factory=Retention)
    name: str = "campaign"

    def __post_init__(self):
        for key in ("runs", "chunk_size"):
            v = getattr(self, key)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 1:
                raise ValueError(f"[campaign] {key} must be an integer >= 1; got {v!r}")
        if not _finite_positive(self.t_final):
            raise ValueError(
                f"[campaign] t_final must be a finite number > 0 [s]; got {self.t_final!r}"
            )
        if self.output_step is not None and not _finite_positive(self.output_step):
            raise ValueError(
                f"[campaign] output_step must be a finite number > 0 [s]; got {self.output_step!r}"
            )
        if self.engine not in ENGINES:
            try:  # a deprecated name ('fast') warns and becomes the engine it runs
                object.__setattr__(self, "engine", resolve_engine(self.engine, batch=True))
            except ValueError:
                raise ValueError(
                    f"[campaign] engine {self.engine!r} is not known; allowed: {list(ENGINES)}"
                ) from None
        if not callable(self.factory):
            try:
                canonical_builder_name(self.factory)
            except ValueError as err:
                raise ValueError(f"[loop] factory: {err}") from None
        names = [v.name for v in self.variants]
        if not names or len(set(names)) != len(names):
            raise ValueError(f"variant names must be present and distinct; got {names}")
        grid = self.dispersions.grid
        if grid.axes and self.runs % grid.n_cells:
            raise ValueError(
                f"runs = {self.runs} is not a multiple of the grid's {grid.n_cells} cells "
                f"(shape {grid.shape}); give runs = r * {grid.n_cells}"
            )
        rows = self.dispersions.design_runs
        if rows is not None and self.runs > rows:
            raise ValueError(
                f"runs = {self.runs} exceeds the design's {rows} rows; give runs <= {rows}"
            )
        for key in self.params:
            parse_key(key)
        self.metrics.windows(self.t_final)

    def with_(self, **changes) -> Campaign:
        """A copy with fields replaced (e.g. ``runs``, ``dispersions``)."""
        return replace(self, **changes)

    def with_seed(self, seed: int) -> Campaign:
        """A copy with another seed.

        Parameters
        ----------
        seed : int
            The new seed (>= 0).
        """
        if not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be an integer >= 0; got {seed!r}")
        return replace(self, dispersions=replace(self.dispersions, seed=int(seed)))

    def build_loop(self, variant: Variant) -> ct.InterconnectedSystem:
        """The loop of ``variant``.

        Parameters
        ----------
        variant : Variant
            One of :attr:`variants`.
        """
        fn = resolve_factory(self.factory)
        kwargs = {**self.factory_kwargs, **variant.kwargs}
        _check_factory_keywords(fn, kwargs, variant.name)
        try:
            loop = fn(**kwargs)
        except TypeError as err:  # a keyword the signature did not show, a wrong type
            raise ValueError(f"variant {variant.name!r}: the loop factory refused: {err}") from err
        if not isinstance(loop, ct.InterconnectedSystem):
            raise ValueError(
                f"the loop factory returned {type(loop).__name__}, not an interconnected diagram"
            )
        return loop

    def fixed_params(self, variant: Variant | None = None) -> dict:
        """The fixed parameter values of a variant's runs: the campaign's, then its own.

        Parameters
        ----------
        variant : Variant, optional
            The variant (the campaign's ``params`` alone if omitted).
        """
        return {**self.params, **({} if variant is None else variant.params)}

    def base_params(
        self, loop: ct.InterconnectedSystem, variant: Variant | None = None
    ) -> dict[str, np.ndarray]:
        """The loop's parameters with the fixed ``params`` written in, checked.

        The loop's parameters include the keys its blocks read only when given
        (:func:`~ftcblocks.overrides.loop_parameters`: ``model.J``, ``model.inertia``, ...),
        so a design model can be held at its nominal while the truth is dispersed.

        Parameters
        ----------
        loop : InterconnectedSystem
            A loop built by :meth:`build_loop`.
        variant : Variant, optional
            Its variant (whose own ``params`` are written in too).
        """
        from ..overrides import loop_parameters

        base = {k: np.array(v, dtype=float) for k, v in loop_parameters(loop).items()}
        # The initial state is dispersed as 'x0[i]' (state i of loop.state_labels).
        info = getattr(loop, "ftc", None)
        x0 = None if info is None else info.x0
        base[INITIAL_STATE] = np.array(np.zeros(loop.nstates) if x0 is None else x0, float)
        fixed = Dispersions(random={}, seed=0)
        given = self.fixed_params(variant)
        for text, value in given.items():
            key = parse_key(text)
            check_parameter_keys([key.base], base, source=f"[params] {text!r}")
            shape = np.shape(base[key.base]) if key.index is None else ()
            try:
                np.broadcast_to(value, shape)
            except ValueError:
                raise ValueError(
                    f"[params] {text!r} has shape {np.shape(value)}; expected {shape}"
                ) from None
        base.update(fixed.apply(given, base))
        self.dispersions.check(base)
        return base

    def describe(self) -> dict:
        """A JSON-ready description (the manifest a resumed campaign is checked against)."""
        d = self.dispersions
        return _jsonable(
            {
                "name": self.name,
                "factory": _factory_label(self.factory),
                "factory_kwargs": self.factory_kwargs,
                "variants": [
                    {"name": v.name, **v.kwargs, **({"params": v.params} if v.params else {})}
                    for v in self.variants
                ],
                "params": self.params,
                "dispersions": {
                    k: {"keys": [key.text for key in keys], "dist": dist.name, **dist.args()}
                    for k, (keys, dist) in d.random.items()
                },
                "grid": {
                    name: {"keys": [k.text for k in keys], "values": vals}
                    for name, (keys, vals) in d.grid.axes.items()
                },
                "seed": d.seed,
                **(
                    {
                        "design": {
                            k: hashlib.sha256(np.ascontiguousarray(v).tobytes()).hexdigest()[:16]
                            for k, v in d.design.items()
                        }
                    }
                    if d.design
                    else {}
                ),
                "t_final": self.t_final,
                "engine": self.engine,
                "output_step": self.output_step,
                "metrics": {
                    "rmse_windows": self.metrics.windows(self.t_final),
                    "tracking_tol": self.metrics.tracking_tol,
                    "observer_rho": self.metrics.observer_rho,
                },
                "retention": {
                    "mode": self.retention.mode,
                    "signals": self.retention.signals,
                    "decimate": self.retention.decimate,
                },
            }
        )

    def fingerprint(self) -> str:
        """Hash of everything that decides a run's result (not ``runs``, ``chunk_size``)."""
        return _hash(self.describe())

    def accepted_fingerprints(self) -> set[str]:
        """:meth:`fingerprint` and the ones the same campaign had under a builder's older
        spelling (``'ftcblocks.paper:paper_loop'``): a folder written then still resumes."""
        desc = self.describe()
        out = {_hash(desc)}
        if isinstance(self.factory, str):
            name = canonical_builder_name(self.factory)
            for alias in builder_aliases(name):
                out.add(_hash({**desc, "factory": alias}))
        return out


def _hash(description: dict) -> str:
    text = json.dumps(description, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
