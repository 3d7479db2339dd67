"""Dispersions of block parameters: distributions, full-factorial grids, per-run draws.

Run ``i`` of a campaign with seed ``s`` draws each dispersed key from its own stream,
``numpy.random.SeedSequence(s, spawn_key=(i, crc32(key)))`` — the child ``i`` of
``SeedSequence(s)`` (as ``SeedSequence(s).spawn`` would make it), split once more by key.
So a run's values never depend on chunk size, worker count or the order runs are done in,
and adding or removing one dispersion leaves the draws of the others unchanged.

A key is a parameter key of the loop (``'fault.bias'``: every entry drawn, independently,
with the distribution's arguments broadcast to the parameter's shape) or one entry of it
(``'fault.effectiveness[3]'``, ``'plant.J[0, 1]'``).  Any block parameter can be dispersed;
a new block's keys need no change here.
"""

from __future__ import annotations

import itertools
import math
import re
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike
from scipy import special

from ..overrides import check_parameter_keys

__all__ = [
    "Distribution",
    "Uniform",
    "Normal",
    "TruncatedNormal",
    "LogUniform",
    "Choice",
    "Misalignment",
    "Integers",
    "rotation_matrix",
    "DISTRIBUTIONS",
    "ParamKey",
    "parse_key",
    "column_names",
    "Grid",
    "Dispersions",
    "run_stream",
]


class Distribution:
    """A distribution of one parameter entry; arguments broadcast to the parameter's shape."""

    #: TOML name of the distribution.
    name = ""
    #: Its arguments, in order.
    fields: tuple[str, ...] = ()

    def sample(self, rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
        """One draw of shape ``shape`` (each entry independent).

        Parameters
        ----------
        rng : numpy.random.Generator
            The run's stream for this key.
        shape : tuple of int
            Shape of the dispersed entry (``()`` for a scalar).
        """
        raise NotImplementedError

    def apply_to(self, nominal: np.ndarray, draw: np.ndarray) -> np.ndarray:
        """The parameter's value given its nominal value and a draw (the draw itself here;
        a distribution of a perturbation, such as :class:`Misalignment`, acts on it).

        Parameters
        ----------
        nominal : ndarray
            The loop's value of the dispersed entry.
        draw : ndarray
            What :meth:`sample` returned.
        """
        return draw

    def args(self) -> dict:
        """The distribution's arguments (as in the TOML table)."""
        return {k: np.asarray(getattr(self, k)).tolist() for k in self.fields}


def _arr(value, name: str, dist: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{dist}: {name} must be finite; got {value!r}")
    return arr


def _shaped(arr: np.ndarray, shape: tuple[int, ...], name: str, dist: str) -> np.ndarray:
    try:
        return np.broadcast_to(arr, shape)
    except ValueError:
        raise ValueError(
            f"{dist}: {name} has shape {arr.shape}, which does not broadcast to the "
            f"parameter's shape {shape}"
        ) from None


@dataclass(frozen=True)
class Uniform(Distribution):
    """Uniform on [low, high).

    Parameters
    ----------
    low, high : array_like
        Bounds, low < high.
    """

    low: ArrayLike
    high: ArrayLike
    name = "uniform"
    fields = ("low", "high")

    def __post_init__(self):
        lo, hi = _arr(self.low, "low", self.name), _arr(self.high, "high", self.name)
        if np.any(np.broadcast_to(lo, np.broadcast_shapes(lo.shape, hi.shape)) >= hi):
            raise ValueError(f"uniform: low must be < high; got low={self.low}, high={self.high}")

    def sample(self, rng, shape):
        lo = _shaped(_arr(self.low, "low", self.name), shape, "low", self.name)
        hi = _shaped(_arr(self.high, "high", self.name), shape, "high", self.name)
        return lo + (hi - lo) * rng.random(shape)


@dataclass(frozen=True)
class Normal(Distribution):
    """Normal with mean ``mean`` and standard deviation ``std``.

    Parameters
    ----------
    mean : array_like
        Mean.
    std : array_like
        Standard deviation, >= 0.
    """

    mean: ArrayLike
    std: ArrayLike
    name = "normal"
    fields = ("mean", "std")

    def __post_init__(self):
        if np.any(_arr(self.std, "std", self.name) < 0):
            raise ValueError(f"normal: std must be >= 0; got {self.std}")
        _arr(self.mean, "mean", self.name)

    def sample(self, rng, shape):
        mu = _shaped(_arr(self.mean, "mean", self.name), shape, "mean", self.name)
        sd = _shaped(_arr(self.std, "std", self.name), shape, "std", self.name)
        return mu + sd * rng.standard_normal(shape)


@dataclass(frozen=True)
class TruncatedNormal(Distribution):
    """Normal(mean, std) conditioned on [low, high], drawn by inverting its CDF.

    Parameters
    ----------
    mean : array_like
        Mean of the untruncated normal.
    std : array_like
        Its standard deviation, > 0.
    low, high : array_like
        Truncation bounds, low < high (either may be infinite).
    """

    mean: ArrayLike
    std: ArrayLike
    low: ArrayLike = -np.inf
    high: ArrayLike = np.inf
    name = "truncated_normal"
    fields = ("mean", "std", "low", "high")

    def __post_init__(self):
        if np.any(_arr(self.std, "std", self.name) <= 0):
            raise ValueError(f"truncated_normal: std must be > 0; got {self.std}")
        _arr(self.mean, "mean", self.name)
        lo, hi = np.asarray(self.low, float), np.asarray(self.high, float)
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo >= hi):
            raise ValueError(
                f"truncated_normal: low must be < high; got low={self.low}, high={self.high}"
            )

    def sample(self, rng, shape):
        mu = _shaped(_arr(self.mean, "mean", self.name), shape, "mean", self.name)
        sd = _shaped(_arr(self.std, "std", self.name), shape, "std", self.name)
        lo = _shaped(np.asarray(self.low, float), shape, "low", self.name)
        hi = _shaped(np.asarray(self.high, float), shape, "high", self.name)
        a, b = special.ndtr((lo - mu) / sd), special.ndtr((hi - mu) / sd)
        if np.any(b - a <= 0):
            raise ValueError(
                "truncated_normal: [low, high] carries no probability under "
                f"Normal({self.mean}, {self.std}) in double precision"
            )
        x = mu + sd * special.ndtri(a + (b - a) * rng.random(shape))
        # Rounding in ndtri can step just outside the bounds far in a tail.
        return np.clip(x, lo, hi)


@dataclass(frozen=True)
class LogUniform(Distribution):
    """Log-uniform on [low, high): log(x) uniform (for magnitudes spanning decades).

    Parameters
    ----------
    low, high : array_like
        Bounds, 0 < low < high.
    """

    low: ArrayLike
    high: ArrayLike
    name = "log_uniform"
    fields = ("low", "high")

    def __post_init__(self):
        lo, hi = _arr(self.low, "low", self.name), _arr(self.high, "high", self.name)
        both = np.broadcast_shapes(lo.shape, hi.shape)
        if np.any(lo <= 0) or np.any(np.broadcast_to(lo, both) >= hi):
            raise ValueError(
                f"log_uniform: need 0 < low < high; got low={self.low}, high={self.high}"
            )

    def sample(self, rng, shape):
        lo = _shaped(np.log(_arr(self.low, "low", self.name)), shape, "low", self.name)
        hi = _shaped(np.log(_arr(self.high, "high", self.name)), shape, "high", self.name)
        return np.exp(lo + (hi - lo) * rng.random(shape))


@dataclass(frozen=True)
class Choice(Distribution):
    """One of ``values`` (each entry of the parameter independently), with weights ``p``.

    Parameters
    ----------
    values : sequence of float
        The values to choose from.
    p : sequence of float, optional
        Their probabilities (uniform if omitted); they must sum to 1.
    """

    values: Sequence[float]
    p: Sequence[float] | None = None
    name = "choice"
    fields = ("values", "p")

    def __post_init__(self):
        vals = _arr(self.values, "values", self.name)
        if vals.ndim != 1 or vals.size == 0:
            raise ValueError(f"choice: values must be a non-empty list; got {self.values!r}")
        if self.p is not None:
            p = _arr(self.p, "p", self.name)
            if p.shape != vals.shape or np.any(p < 0) or abs(p.sum() - 1) > 1e-9:
                raise ValueError(
                    f"choice: p must hold one probability >= 0 per value, summing to 1; "
                    f"got p={self.p!r} for {vals.size} values"
                )

    def sample(self, rng, shape):
        vals = np.asarray(self.values, float)
        p = None if self.p is None else np.asarray(self.p, float)
        return rng.choice(vals, size=shape, p=p)

    def args(self) -> dict:
        out = {"values": list(map(float, self.values))}
        if self.p is not None:
            out["p"] = list(map(float, self.p))
        return out


@dataclass(frozen=True)
class Integers(Distribution):
    """Whole numbers uniform on [low, high) (e.g. a noise block's seed, one per run).

    Parameters
    ----------
    low, high : int
        Bounds, 0 <= low < high <= 2**53.
    """

    low: int
    high: int
    name = "integers"
    fields = ("low", "high")

    def __post_init__(self):
        ok = all(isinstance(v, (int, np.integer)) and not isinstance(v, bool)
                 for v in (self.low, self.high))  # fmt: skip
        if not ok or not 0 <= self.low < self.high <= 2**53:
            raise ValueError(
                f"integers: low and high must be whole numbers with 0 <= low < high <= 2**53; "
                f"got low={self.low!r}, high={self.high!r}"
            )

    def sample(self, rng, shape):
        return rng.integers(self.low, self.high, size=shape).astype(float)


@dataclass(frozen=True)
class Misalignment(Distribution):
    """Small random rotations of the columns of a 3 × m matrix: thruster misalignment.

    Column j of the nominal matrix (thruster j's direction of action) is turned by the
    rotation vector θⱼ ~ N(0, std² I₃) (Rodrigues' formula), so each column keeps its
    length and turns by ‖θⱼ‖ (Maxwell-distributed, mean std·√(8/π)) about a random axis.

    Parameters
    ----------
    std : float
        Standard deviation of each component of the rotation vectors [rad], >= 0.
    """

    std: float
    name = "misalignment"
    fields = ("std",)

    def __post_init__(self):
        std = _arr(self.std, "std", self.name)
        if std.ndim or std < 0:
            raise ValueError(f"misalignment: std must be one angle >= 0 [rad]; got {self.std!r}")

    def sample(self, rng, shape):
        if len(shape) != 2 or shape[0] != 3:
            raise ValueError(
                f"misalignment turns the columns of a 3 x m matrix (a thruster matrix such as "
                f"plant.J); the dispersed parameter has shape {shape}"
            )
        return float(self.std) * rng.standard_normal(shape)

    def apply_to(self, nominal, draw):
        nominal = np.asarray(nominal, dtype=float)
        out = np.empty_like(nominal)
        for j in range(nominal.shape[1]):
            out[:, j] = rotation_matrix(draw[:, j]) @ nominal[:, j]
        return out


def rotation_matrix(theta: ArrayLike) -> np.ndarray:
    """The rotation by the rotation vector ``theta`` (axis θ/‖θ‖, angle ‖θ‖), Rodrigues' form.

    Parameters
    ----------
    theta : array_like, shape (3,)
        Rotation vector [rad].
    """
    theta = np.asarray(theta, dtype=float)
    angle = float(np.linalg.norm(theta))
    if angle == 0.0:
        return np.eye(3)
    k = theta / angle
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


#: TOML name → distribution class.
DISTRIBUTIONS: dict[str, type[Distribution]] = {
    cls.name: cls
    for cls in (Uniform, Normal, TruncatedNormal, LogUniform, Choice, Integers, Misalignment)
}

_KEY = re.compile(r"^(?P<base>[A-Za-z_][\w.]*)(?:\[(?P<index>[\d\s,]+)\])?$")


@dataclass(frozen=True)
class ParamKey:
    """A parameter key, or one entry of it.

    Parameters
    ----------
    base : str
        The loop's parameter key (``'fault.effectiveness'``).
    index : tuple of int or None
        The entry (``(3,)``), or None for the whole parameter.
    """

    base: str
    index: tuple[int, ...] | None = None

    @property
    def text(self) -> str:
        """The key as written (``'fault.effectiveness[3]'``)."""
        if self.index is None:
            return self.base
        return f"{self.base}[{', '.join(map(str, self.index))}]"


def parse_key(text: str) -> ParamKey:
    """Parse ``'block.name'`` or ``'block.name[i]'`` / ``'block.name[i, j]'``.

    Parameters
    ----------
    text : str
        The key.
    """
    m = _KEY.match(text.strip()) if isinstance(text, str) else None
    if m is None:
        raise ValueError(
            f"bad parameter key {text!r}: write 'block.name' or one entry 'block.name[i]' "
            "(or 'block.name[i, j]' for a matrix)"
        )
    index = m.group("index")
    if index is None:
        return ParamKey(m.group("base"))
    parts = [p.strip() for p in index.split(",")]
    if not all(parts):
        raise ValueError(f"bad index in parameter key {text!r}")
    return ParamKey(m.group("base"), tuple(int(p) for p in parts))


def column_names(key: ParamKey, shape: tuple[int, ...]) -> list[str]:
    """Run-table columns of a dispersed key: ``key`` for a scalar entry, else ``key[i]``.

    Parameters
    ----------
    key : ParamKey
        The dispersed key.
    shape : tuple of int
        Shape of what it addresses.
    """
    if not shape:
        return [key.text]
    return [
        ParamKey(key.base, (key.index or ()) + idx).text
        for idx in itertools.product(*(range(n) for n in shape))
    ]


def run_stream(seed: int, run: int, key: str) -> np.random.Generator:
    """The random stream of run ``run`` for dispersed key ``key``.

    Parameters
    ----------
    seed : int
        Campaign seed (>= 0).
    run : int
        Run index (>= 0).
    key : str
        The dispersed key as written.
    """
    ss = np.random.SeedSequence(seed, spawn_key=(int(run), zlib.crc32(key.encode())))
    return np.random.Generator(np.random.PCG64(ss))


@dataclass(frozen=True)
class Grid:
    """A full-factorial grid: every combination of the axes' values.

    Run ``i`` sits on cell ``i mod n_cells`` (replicate ``i // n_cells``), cells numbered
    with the last axis fastest, so ``n_runs = r * n_cells`` gives ``r`` runs per cell.

    Parameters
    ----------
    axes : dict
        Axis name → (keys, values): the keys set together to each value (one key in the
        common case; several for tied entries, e.g. two thrusters degraded alike).
    """

    axes: dict[str, tuple[tuple[ParamKey, ...], np.ndarray]] = field(default_factory=dict)

    @property
    def n_cells(self) -> int:
        """Number of cells (1 for an empty grid)."""
        return int(np.prod([v.size for _, v in self.axes.values()], dtype=int))

    @property
    def shape(self) -> tuple[int, ...]:
        """Number of values per axis."""
        return tuple(v.size for _, v in self.axes.values())

    def cell(self, run: int) -> dict[str, float]:
        """Axis name → value on the cell of run ``run``.

        Parameters
        ----------
        run : int
            Run index.
        """
        idx = np.unravel_index(int(run) % self.n_cells, self.shape) if self.axes else ()
        return {name: float(v[i]) for (name, (_, v)), i in zip(self.axes.items(), idx, strict=True)}


@dataclass(frozen=True)
class Dispersions:
    """What varies from run to run: random dispersions and a grid.

    Parameters
    ----------
    random : dict
        Name → (ParamKey or tuple of ParamKey, Distribution).  The name is the key's text
        for one key; several keys (of one shape) get one draw, the same for each — e.g.
        a misalignment of the true J seen by the plant and the fault block alike.
    grid : Grid
        The full-factorial grid (may be empty).
    seed : int
        Campaign seed.
    design : dict, optional
        An explicit design: key → one value per run (run i takes row i), e.g. a Saltelli
        sample for Sobol indices (:mod:`ftcblocks.sensitivity`).
    """

    random: dict[str, tuple] = field(default_factory=dict)
    grid: Grid = field(default_factory=Grid)
    seed: int = 0
    design: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self):
        design = {}
        for text, values in self.design.items():
            key = parse_key(text)
            arr = np.asarray(values, dtype=float)
            if arr.ndim != 1 or not arr.size or not np.all(np.isfinite(arr)):
                raise ValueError(
                    f"design column {text!r} must be a non-empty 1-D array of finite values"
                )
            design[key.text] = arr
        sizes = {len(v) for v in design.values()}
        if len(sizes) > 1:
            raise ValueError(f"design columns have different lengths {sorted(sizes)}")
        object.__setattr__(self, "design", design)
        norm = {}
        for name, (keys, dist) in self.random.items():
            keys = (keys,) if isinstance(keys, ParamKey) else tuple(keys)
            if not keys or not all(isinstance(k, ParamKey) for k in keys):
                raise ValueError(f"dispersion {name!r} needs one or more parameter keys")
            if not isinstance(dist, Distribution):
                raise ValueError(f"dispersion {name!r}: {dist!r} is not a distribution")
            norm[name] = (keys, dist)
        object.__setattr__(self, "random", norm)

    def keys(self) -> list[ParamKey]:
        """Every key that varies (random ones, then the grid's)."""
        out = [k for keys, _ in self.random.values() for k in keys]
        for keys, _ in self.grid.axes.values():
            out += list(keys)
        out += [parse_key(text) for text in self.design]
        return out

    @property
    def design_runs(self) -> int | None:
        """Rows of the explicit design (None without one)."""
        return len(next(iter(self.design.values()))) if self.design else None

    def check(self, base: Mapping[str, np.ndarray]) -> None:
        """Check that every key addresses a parameter of ``base`` and no entry is set twice.

        Parameters
        ----------
        base : mapping
            The loop's parameters (key → value).
        """
        for name, (keys, _) in self.random.items():
            shapes = {k.text: self._shape(k, base) for k in keys if k.base in base}
            if len(set(shapes.values())) > 1:
                raise ValueError(
                    f"dispersion {name!r} ties keys of different shapes {shapes}; "
                    "tie entries of one shape"
                )
        seen: dict[tuple, str] = {}
        for key in self.keys():
            check_parameter_keys([key.base], base, source=f"dispersed key {key.text!r}")
            shape = np.shape(base[key.base])
            if key.index is not None:
                if len(key.index) != len(shape) or any(
                    not 0 <= i < n for i, n in zip(key.index, shape, strict=True)
                ):
                    raise ValueError(
                        f"dispersed key {key.text!r}: index out of range for "
                        f"{key.base!r} of shape {shape}"
                    )
            cells = (
                [key.index]
                if key.index is not None
                else list(itertools.product(*(range(n) for n in shape)))
            )
            for c in cells:
                prev = seen.get((key.base, c))
                if prev is not None:
                    raise ValueError(
                        f"{ParamKey(key.base, c or None).text!r} is set by both "
                        f"{prev!r} and {key.text!r}; disperse each entry once"
                    )
                seen[(key.base, c)] = key.text

    def draw(self, run: int, base: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The values of run ``run``: entry-level key text → value (scalar or array).

        Parameters
        ----------
        run : int
            Run index.
        base : mapping
            The loop's parameters (for the shapes of whole-parameter keys).
        """
        out: dict[str, np.ndarray] = {}
        for name, (keys, dist) in self.random.items():
            value = dist.sample(run_stream(self.seed, run, name), self._shape(keys[0], base))
            for key in keys:
                nominal = np.asarray(base[key.base], dtype=float)
                nominal = nominal if key.index is None else nominal[key.index]
                out[key.text] = np.asarray(dist.apply_to(nominal, value))
        for name, value in self.grid.cell(run).items():
            for key in self.grid.axes[name][0]:
                out[key.text] = np.full(self._shape(key, base), value)
        if self.design:
            if not 0 <= run < self.design_runs:
                raise ValueError(
                    f"run {run} is outside the design's {self.design_runs} rows"
                )
            for text, values in self.design.items():
                out[parse_key(text).text] = np.full(
                    self._shape(parse_key(text), base), values[run]
                )
        return out

    @staticmethod
    def _shape(key: ParamKey, base: Mapping) -> tuple[int, ...]:
        return () if key.index is not None else np.shape(base[key.base])

    def apply(self, values: Mapping[str, np.ndarray], base: Mapping) -> dict[str, np.ndarray]:
        """Full parameter values (key → array) with one run's drawn entries written in.

        Parameters
        ----------
        values : mapping
            A run's draw (from :meth:`draw`).
        base : mapping
            The loop's parameters.
        """
        full: dict[str, np.ndarray] = {}
        for text, val in values.items():
            key = parse_key(text)
            arr = full.setdefault(key.base, np.array(base[key.base], dtype=float, copy=True))
            if key.index is None:
                arr[...] = val
            else:
                arr[key.index] = val
        return full

    def columns(self, values: Mapping[str, np.ndarray]) -> dict[str, float]:
        """One run's draw as run-table columns (``key`` or ``key[i]``).

        Parameters
        ----------
        values : mapping
            A run's draw (from :meth:`draw`).
        """
        row: dict[str, float] = {}
        for text, val in values.items():
            val = np.asarray(val, float)
            names = column_names(parse_key(text), val.shape)
            row.update(zip(names, map(float, val.reshape(-1)), strict=True))
        return row
