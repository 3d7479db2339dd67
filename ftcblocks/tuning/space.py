"""The search space of a tuning study: loop parameter keys with bounds and scale.

A dimension is a parameter key of the loop (``'controller.lambda2'``: every entry of the
parameter set to the one tuned value, e.g. the same gain on the three axes) or one entry
of it (``'controller.lambda2[0]'``: the roll gain alone).  Keys are checked against the
loop's own parameters before anything runs; an unknown key is refused with the close
matches.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..campaigns.dispersions import parse_key

__all__ = ["Dimension", "SearchSpace", "space_from_dict"]

_DIMENSION_KEYS = ("low", "high", "log", "integer")


@dataclass(frozen=True)
class Dimension:
    """One tuned quantity.

    Parameters
    ----------
    key : str
        Loop parameter key, whole (``'observer.l1'``) or one entry (``'observer.l1[2]'``).
    low, high : float
        Bounds of the search, ``low < high``.
    log : bool, optional
        Search on a log scale (``low > 0`` then).
    integer : bool, optional
        Integer values only.
    """

    key: str
    low: float
    high: float
    log: bool = False
    integer: bool = False

    def __post_init__(self):
        parse_key(self.key)
        for name in ("low", "high"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"[space] {self.key!r}: {name} must be a finite number; got {v!r}")
        if not self.low < self.high:
            raise ValueError(
                f"[space] {self.key!r}: low must be below high; got low = {self.low!r}, "
                f"high = {self.high!r}"
            )
        if self.log and self.low <= 0:
            raise ValueError(
                f"[space] {self.key!r}: a log-scale dimension needs low > 0; got {self.low!r}"
            )
        for name in ("log", "integer"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"[space] {self.key!r}: {name} must be true or false")


@dataclass(frozen=True)
class SearchSpace:
    """The dimensions of a study, in order.

    Parameters
    ----------
    dimensions : tuple of Dimension
        At least one; each key once.
    """

    dimensions: tuple[Dimension, ...]

    def __post_init__(self):
        keys = [d.key for d in self.dimensions]
        if not keys:
            raise ValueError("[space] is empty: give at least one key to tune")
        if len(set(keys)) != len(keys):
            raise ValueError(f"[space] lists a key twice: {keys}")

    @property
    def keys(self) -> list[str]:
        """The tuned keys, in order."""
        return [d.key for d in self.dimensions]

    def check(self, params: Mapping[str, np.ndarray]) -> None:
        """Refuse keys that are not parameters of the loop (with the close matches).

        Parameters
        ----------
        params : mapping
            The loop's parameters (key → value), e.g. ``loop.params``.
        """
        seen: dict[tuple, str] = {}
        for d in self.dimensions:
            key = parse_key(d.key)
            if key.base not in params:
                close = difflib.get_close_matches(key.base, sorted(params), n=5, cutoff=0.6)
                hint = f"did you mean {', '.join(close)}?" if close else (
                    f"the loop's parameters are {', '.join(sorted(params))}"
                )
                raise ValueError(f"[space] unknown parameter {d.key!r}; {hint}")
            shape = np.shape(params[key.base])
            if key.index is not None and (
                len(key.index) != len(shape)
                or any(not 0 <= i < n for i, n in zip(key.index, shape, strict=True))
            ):
                raise ValueError(
                    f"[space] {d.key!r}: index out of range for {key.base!r} of shape {shape}"
                )
            cells = [key.index] if key.index is not None else [None]
            for c in cells:
                for other_c in ([None] if c is not None else []) + [c]:
                    prev = seen.get((key.base, other_c))
                    if prev is not None:
                        raise ValueError(
                            f"[space] {d.key!r} and {prev!r} tune the same parameter entry"
                        )
                seen[(key.base, c)] = d.key

    def suggest(self, trial) -> dict[str, float]:
        """One candidate from an Optuna trial (its parameter names are the keys).

        Parameters
        ----------
        trial : optuna.trial.Trial
            The trial asking.
        """
        out = {}
        for d in self.dimensions:
            if d.integer:
                out[d.key] = float(trial.suggest_int(d.key, int(d.low), int(d.high), log=d.log))
            else:
                out[d.key] = float(trial.suggest_float(d.key, d.low, d.high, log=d.log))
        return out

    def contains(self, values: Mapping[str, float]) -> bool:
        """Whether ``values`` (key → value) lies inside the bounds.

        Parameters
        ----------
        values : mapping
            A candidate.
        """
        return all(d.low <= values[d.key] <= d.high for d in self.dimensions)


def space_from_dict(table: Mapping) -> SearchSpace:
    """The ``[space]`` table of a tuning file: ``"key" = { low, high, log, integer }``.

    Parameters
    ----------
    table : mapping
        Key → its bounds table.
    """
    dims = []
    for key, spec in table.items():
        if not isinstance(spec, Mapping):
            raise ValueError(
                f"[space] {key!r} must be a table such as {{ low = 0.1, high = 10.0, log = true }}"
            )
        unknown = sorted(set(spec) - set(_DIMENSION_KEYS))
        if unknown:
            raise ValueError(
                f"[space] {key!r}: unknown field(s) {unknown}; allowed: {list(_DIMENSION_KEYS)}"
            )
        missing = [k for k in ("low", "high") if k not in spec]
        if missing:
            raise ValueError(f"[space] {key!r} needs {' and '.join(missing)}")
        dims.append(Dimension(str(key), **dict(spec)))
    return SearchSpace(tuple(dims))
