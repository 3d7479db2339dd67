"""Delay-free Padé model of the error system and its convergence to the exact roots."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from .._validation import as_integer
from .gains import check_gains
from .spectrum import SpectralAbscissa, spectral_abscissa

__all__ = [
    "pade_error_system",
    "pade_convergence",
]


def pade_error_system(q: float, l1: float, l2: float, l3: float, T: float, n: int):
    r"""Delay-free error system with both delays replaced by order-``n`` Padé approximants.

    States: :math:`e = \tilde\chi_2`, the Padé states :math:`x_1` of
    :math:`\hat d(t - T)` and :math:`x_2` of :math:`e(t - T)`.  With the Padé realization
    :math:`(A_p, B_p, C_p, D_p)` of :func:`ftcblocks.blocks.observers.pade_realization` (the
    balanced form of :func:`control.pade`), the learning law is solved for
    :math:`\hat d` in closed form (no algebraic loop):
    :math:`\hat d = (l_1 C_p x_1 + l_3 C_p x_2 + (l_2 + l_3 D_p)e)/(1 - l_1 D_p)`.

    Parameters
    ----------
    q, l1, l2, l3, T : float
        Observer gains and delay, as in :func:`.characteristic_function`.
    n : int
        Padé order (>= 1).

    Returns
    -------
    control.StateSpace
        Input ``d`` (:math:`d_l`), outputs ``dtilde`` and ``dhat``; order :math:`2n + 1`.
        Its eigenvalues are the roots of the Padé characteristic function plus the
        :math:`n` poles of the approximant (the copy on :math:`e` is unobservable in
        :math:`\Delta`).
    """
    import control as ct

    # Imported here: ftcblocks.blocks.observers imports python-control, this package does so lazily.
    from ..blocks.observers import pade_realization

    q, l1, l2, l3, T = check_gains(q, l1, l2, l3, T)
    n = as_integer(n, "n (Pade order)")
    # Cached and shared: read only.  Balanced, so similar to (not equal to) control.pade's form.
    Ap, bp, cp, dp = pade_realization(T, n)
    Bp, Cp = bp[:, None], cp[None, :]
    if abs(1 - l1 * dp) < 1e-12:
        raise ValueError(
            "1 - l1*D_pade = 0: the Pade learning loop is algebraically singular "
            "(|l1| = 1); use |l1| != 1"
        )
    k = Ap.shape[0]
    G = np.hstack([[[l2 + l3 * dp]], l1 * Cp, l3 * Cp]) / (1 - l1 * dp)
    A = np.zeros((2 * k + 1, 2 * k + 1))
    A[0, 0] = -q
    A[1 : k + 1, 1 : k + 1] = Ap
    A[k + 1 :, k + 1 :] = Ap
    A[k + 1 :, :1] = Bp
    A += np.vstack([[[-1.0]], Bp, np.zeros((k, 1))]) @ G
    B = np.zeros((2 * k + 1, 1))
    B[0, 0] = 1.0
    C = np.vstack([-G, G])
    D = np.array([[1.0], [0.0]])
    return ct.ss(A, B, C, D, inputs="d", outputs=["dtilde", "dhat"], name=f"pade{n}_error")


def pade_convergence(
    q: float,
    l1: float,
    l2: float,
    l3: float,
    T: float,
    *,
    orders: Sequence[int] = (1, 2, 3, 4, 6, 8, 10),
    n_targets: int = 3,
    exact: SpectralAbscissa | None = None,
) -> pd.DataFrame:
    """Distance from the exact rightmost roots to the Padé model's nearest eigenvalues.

    Parameters
    ----------
    q, l1, l2, l3, T : float
        Observer gains and delay, as in :func:`.characteristic_function`.
    orders : sequence of int, default (1, 2, 3, 4, 6, 8, 10)
        Padé orders.
    n_targets : int, default 3
        Number of exact upper-half-plane roots compared: the low-frequency roots first,
        then the chain members by increasing frequency.
    exact : SpectralAbscissa, optional
        Precomputed exact result (else computed).

    Returns
    -------
    pandas.DataFrame
        One row per (order, target): ``order``, ``target`` (exact root), ``nearest``
        (Padé eigenvalue), ``error`` (absolute distance), ``rel_error``, and
        ``pade_abscissa`` (max real part of the Padé eigenvalues).
    """
    if exact is None:
        exact = spectral_abscissa(q, l1, l2, l3, T, verify=False)
    up = exact.roots[exact.roots.imag >= 0]
    up = up[np.argsort(np.abs(up.imag), kind="stable")][:n_targets]
    rows = []
    for n in orders:
        eig = np.linalg.eigvals(pade_error_system(q, l1, l2, l3, T, n).A)
        for tgt in up:
            j = np.argmin(np.abs(eig - tgt))
            err = abs(eig[j] - tgt)
            rows.append(
                {
                    "order": int(n),
                    "target": tgt,
                    "nearest": eig[j],
                    "error": err,
                    "rel_error": err / abs(tgt),
                    "pade_abscissa": eig.real.max(),
                }
            )
    return pd.DataFrame(rows)
