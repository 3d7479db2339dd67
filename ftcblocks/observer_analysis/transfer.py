"""Estimation transfers: DC gain, bias and exact frequency responses of the estimate."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

from ..blocks.observers import learning_steady_gain
from .gains import GAIN_NAMES, PAPER_ILO, PAPER_TLO, check_gains
from .spectrum import characteristic_function

__all__ = [
    "estimation_dc_gain",
    "estimation_bias",
    "estimation_frd",
    "estimation_error_frd",
    "estimation_error_table",
]


def estimation_dc_gain(q: float, l1: float, l2: float, l3: float) -> float:
    r"""DC gain of :math:`d_l \to \hat d`: :math:`1/(1 + q(1 - l_1)/(l_2 + l_3))`.

    Parameters
    ----------
    q, l1, l2, l3 : float
        Observer gains (the delay does not enter at DC).

    Returns
    -------
    float
        :math:`(l_2 + l_3) / (l_2 + l_3 + q(1 - l_1))`.
    """
    q, l1, l2, l3, _ = check_gains(q, l1, l2, l3, 1.0)
    if l2 + l3 + q * (1 - l1) == 0:
        raise ValueError("l2 + l3 + q(1 - l1) = 0: s = 0 is a root, the DC gain is undefined")
    if l2 + l3 == 0:
        return 0.0  # d̂ never learns: the formula's limit q(1 - l1)/(l2 + l3) -> inf
    # The formula is owned by the observer module (LearningObserverGains.steady_gain).
    return float(learning_steady_gain(q, l1, l2, l3))


def estimation_bias(q: float, l1: float, l2: float, l3: float) -> float:
    r"""Relative steady-state bias :math:`\tilde d/d_l` for a constant disturbance.

    Parameters
    ----------
    q, l1, l2, l3 : float
        Observer gains.

    Returns
    -------
    float
        :math:`1 -` :func:`estimation_dc_gain` :math:`= q(1-l_1)/(l_2 + l_3 + q(1-l_1))`.
    """
    return 1.0 - estimation_dc_gain(q, l1, l2, l3)


def _omega(omega) -> np.ndarray:
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    if w.ndim != 1 or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ValueError(
            f"omega must be a 1-D array of finite frequencies >= 0 rad/s; got {omega!r}"
        )
    return w


def _error_ratio(w, q, l1, l2, l3, T):
    s = 1j * w
    z = np.exp(-s * T)
    return (s + q) * (1 - l1 * z) / characteristic_function(s, q, l1, l2, l3, T)


def _estimation_frd(output, q, l1, l2, l3, T, omega, name):
    """FRD of ``d -> output``: ``"dtilde"`` (the error ratio) or ``"dhat"`` (1 minus it)."""
    import control as ct

    q, l1, l2, l3, T = check_gains(q, l1, l2, l3, T)
    w = _omega(omega)
    ratio = _error_ratio(w, q, l1, l2, l3, T)
    data = ratio if output == "dtilde" else 1.0 - ratio
    return ct.frd(data, w, name=name, inputs="d", outputs=output)


def estimation_error_frd(
    q: float,
    l1: float,
    l2: float,
    l3: float,
    T: float,
    omega: ArrayLike,
    *,
    name: str | None = None,
):
    r"""Exact frequency response of :math:`d_l \to \tilde d = d_l - \hat d`.

    Parameters
    ----------
    q, l1, l2, l3, T : float
        Observer gains and delay, as in :func:`.characteristic_function`.
    omega : array_like
        Frequencies [rad/s], >= 0.
    name : str, optional
        System name of the returned object.

    Returns
    -------
    control.FrequencyResponseData
        :math:`(j\omega + q)(1 - l_1 e^{-j\omega T})/\Delta(j\omega)`, input ``d``, output
        ``dtilde``.
    """
    return _estimation_frd("dtilde", q, l1, l2, l3, T, omega, name)


def estimation_frd(
    q: float,
    l1: float,
    l2: float,
    l3: float,
    T: float,
    omega: ArrayLike,
    *,
    name: str | None = None,
):
    r"""Exact frequency response of :math:`d_l \to \hat d`, :math:`K/(s + q + K)`.

    Parameters
    ----------
    q, l1, l2, l3, T : float
        Observer gains and delay, as in :func:`.characteristic_function`.
    omega : array_like
        Frequencies [rad/s], >= 0.
    name : str, optional
        System name of the returned object.

    Returns
    -------
    control.FrequencyResponseData
        Input ``d``, output ``dhat``.
    """
    return _estimation_frd("dhat", q, l1, l2, l3, T, omega, name)


def estimation_error_table(
    omega: ArrayLike = (0.0, 0.5, 1.0, 1.5), *, observers: dict[str, dict[str, float]] | None = None
) -> pd.DataFrame:
    r"""Table of :math:`|\tilde d/d|` and :math:`\hat d/d` at given frequencies.

    Parameters
    ----------
    omega : array_like, default (0, 0.5, 1, 1.5)
        Frequencies [rad/s]; the paper's disturbances are at 0.5, 1 and 1.5 rad/s (the
        last through the reference :math:`0.6\cos 1.5t`), and 0 for the constant part.
    observers : dict of str to dict, optional
        Observer name -> gains dict with keys q, l1, l2, l3, delay.  Default
        ``{"ILO": PAPER_ILO, "TLO": PAPER_TLO}``.

    Returns
    -------
    pandas.DataFrame
        One row per (observer, omega): ``error_gain`` = :math:`|\tilde d/d|`,
        ``error_gain_db``, ``estimate_gain`` = :math:`|\hat d/d|`, ``estimate_phase_deg``.
    """
    observers = observers or {"ILO": PAPER_ILO, "TLO": PAPER_TLO}
    w = _omega(omega)
    rows = []
    for name, g in observers.items():
        q, l1, l2, l3, T = check_gains(*(g[k] for k in GAIN_NAMES))
        err = _error_ratio(w, q, l1, l2, l3, T)
        for wi, ei in zip(w, err, strict=True):
            rows.append(
                {
                    "observer": name,
                    "omega": wi,
                    "error_gain": abs(ei),
                    "error_gain_db": 20 * math.log10(abs(ei)),
                    "estimate_gain": abs(1 - ei),
                    "estimate_phase_deg": math.degrees(np.angle(1 - ei)),
                }
            )
    return pd.DataFrame(rows)
