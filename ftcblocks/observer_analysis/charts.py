"""Stability charts: spectral abscissa and condition feasibility over a grid of two gains."""

from __future__ import annotations

import sys

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

from .conditions import conditions_margin_reduced
from .gains import GAIN_NAMES, PAPER_ILO
from .spectrum import spectral_abscissa

__all__ = [
    "stability_chart",
]


def _progress(iterable, total, progress, desc):
    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return iterable
    from tqdm.auto import tqdm

    return tqdm(iterable, total=total, desc=desc)


def stability_chart(
    x: str,
    x_values: ArrayLike,
    y: str,
    y_values: ArrayLike,
    *,
    base: dict[str, float] | None = None,
    conditions: bool = True,
    variant: str = "printed",
    progress: bool | None = None,
    n_chain: int = 4,
) -> pd.DataFrame:
    """Spectral abscissa and sufficient-condition feasibility over a grid of two gains.

    Parameters
    ----------
    x, y : str
        Names of the swept gains, each one of "q", "l1", "l2", "l3", "delay".
    x_values, y_values : array_like
        Values of the swept gains.
    base : dict, optional
        Values of the other gains; default :data:`.PAPER_ILO`.
    conditions : bool, default True
        Also evaluate the paper's conditions (29)-(31) at every point
        (:func:`.conditions_margin_reduced`, whose grid is independent of the delay).
    variant : {"printed", "derived"}, default "printed"
        Variant of the conditions.
    progress : bool, optional
        Show a tqdm progress bar; default only when stderr is a terminal.
    n_chain : int, default 4
        Chain members started from in :func:`.find_roots` (the chain approaches
        ln|l1|/T, which is added exactly).

    Returns
    -------
    pandas.DataFrame
        Columns ``x``, ``y`` (named after the gains), ``abscissa``, ``chain_abscissa``,
        ``rightmost_real``, ``stable`` and, if requested, ``conditions_margin``,
        ``conditions_feasible``.  ``df.attrs`` holds ``x``, ``y`` and ``base``.
    """
    if x not in GAIN_NAMES or y not in GAIN_NAMES or x == y:
        raise ValueError(
            f"x and y must be two different names among {GAIN_NAMES}; got {x!r}, {y!r}"
        )
    base = dict(PAPER_ILO if base is None else base)
    missing = set(GAIN_NAMES) - set(base)
    if missing:
        raise ValueError(f"base is missing gains {sorted(missing)}; give all of {GAIN_NAMES}")
    xv = np.atleast_1d(np.asarray(x_values, dtype=float))
    yv = np.atleast_1d(np.asarray(y_values, dtype=float))
    rows = []
    pairs = [(xi, yi) for yi in yv for xi in xv]
    for xi, yi in _progress(pairs, len(pairs), progress, f"{x}-{y} chart"):
        g = dict(base, **{x: xi, y: yi})
        args = tuple(g[k] for k in GAIN_NAMES)
        res = spectral_abscissa(*args, verify=False, n_chain=n_chain, n_re=12)
        rows.append(
            {
                x: xi,
                y: yi,
                "abscissa": res.abscissa,
                "chain_abscissa": res.chain_abscissa,
                "rightmost_real": res.rightmost_root.real,
                "stable": res.stable,
            }
        )
    df = pd.DataFrame(rows)
    if conditions:
        g = {k: np.full(len(df), base[k], dtype=float) for k in GAIN_NAMES}
        g[x] = df[x].to_numpy()
        g[y] = df[y].to_numpy()
        m = conditions_margin_reduced(g["q"], g["l1"], g["l2"], g["l3"], variant=variant)
        df["conditions_margin"] = m
        df["conditions_feasible"] = m > 0
    df.attrs.update({"x": x, "y": y, "base": base, "variant": variant})
    return df
