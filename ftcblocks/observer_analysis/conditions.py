"""The paper's sufficient conditions (29)-(31) and the search for constants meeting them."""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_integer
from .gains import check_gains

__all__ = [
    "ConditionsResult",
    "sufficient_conditions",
    "check_sufficient_conditions",
    "conditions_margin_reduced",
]


_COND_NAMES = ("c1", "c2", "c3", "c4", "c5", "c6", "c7", "zeta")


def _check_variant(variant: str) -> None:
    if variant not in ("printed", "derived"):
        raise ValueError(f"variant must be 'printed' or 'derived'; got {variant!r}")


def sufficient_conditions(
    q: float, l1: float, l2: float, l3: float, constants: ArrayLike, *, variant: str = "printed"
) -> np.ndarray:
    r"""The paper's :math:`k_1, k_2, k_3` of Eqs. (29)-(31) (reconstruction in module doc).

    Parameters
    ----------
    q : float
        :math:`\lambda_{\min}(Q)` [1/s], > 0.
    l1, l2, l3 : float
        Learning gains.
    constants : array_like, shape (8,) or (8, B)
        :math:`c_1, \dots, c_7, \zeta`, all > 0 (a trailing batch axis is allowed).
    variant : {"printed", "derived"}, default "printed"
        ``"printed"``: :math:`k_1` exactly as Eq. (29); ``"derived"``: with the ``-1`` that
        the derivation of Eq. (27) produces.

    Returns
    -------
    ndarray, shape (3,) or (3, B)
        :math:`k_1, k_2, k_3`.  The conditions hold if :math:`k_1 > 0, k_2 \ge 0, k_3 \ge 0`.
    """
    q, l1, l2, l3, _ = check_gains(q, l1, l2, l3, 1.0)
    _check_variant(variant)
    c = np.asarray(constants, dtype=float)
    if c.shape[:1] != (8,):
        raise ValueError(f"constants must have shape (8,) or (8, B) (c1..c7, zeta); got {c.shape}")
    if np.any(~(c > 0)):
        raise ValueError("constants c1..c7 and zeta must all be > 0")
    c1, c2, c3, c4, c5, c6, c7, zeta = c
    m1 = 1 + c1 + c2 + c3
    m2 = 1 + 1 / c1 + c4 + c5
    m3 = 1 + 1 / c2 + 1 / c4 + c6
    a = 1 + zeta + 1 / (2 * c7)
    k1 = q - c7 / 2 - a * m2 * l2**2 - (1.0 if variant == "derived" else 0.0)
    k2 = 1 - a * m1 * l1**2
    k3 = 1 - a * m3 * l3**2
    return np.stack([k1, k2, k3])


@dataclasses.dataclass(frozen=True)
class ConditionsResult:
    """Result of :func:`check_sufficient_conditions`.

    Attributes
    ----------
    feasible : bool
        Some constants satisfy k1 > 0, k2 >= 0, k3 >= 0.
    margin : float
        Best min(k1, k2, k3) found by the log-space search.
    constants : dict
        The maximizing c1..c7, zeta.
    k : ndarray, shape (3,)
        k1, k2, k3 at those constants.
    reduced_margin : float
        Best k1 (with k2, k3 >= 0) of the reduced two-parameter search
        (:func:`conditions_margin_reduced`), an independent check: only its sign is
        comparable with ``margin``.
    necessary_violations : list of str
        Violated necessary conditions (l2**2 < q - [1 if derived], l1**2 < 1, l3**2 < 1).
    variant : str
        "printed" or "derived".
    """

    feasible: bool
    margin: float
    constants: dict
    k: np.ndarray
    reduced_margin: float
    necessary_violations: list
    variant: str


def conditions_margin_reduced(
    q: ArrayLike,
    l1: ArrayLike,
    l2: ArrayLike,
    l3: ArrayLike,
    *,
    variant: str = "printed",
    n_grid: int = 60,
    log10_range: tuple[float, float] = (-4.0, 4.0),
) -> np.ndarray:
    r"""Best :math:`\min(k_1, k_2, k_3)` after eliminating all constants but two.

    :math:`c_3, c_5, c_6, \zeta` only enlarge :math:`m_1, m_2, m_3, a`, so they go to
    :math:`0^+`.  For fixed :math:`c_7` (hence :math:`a = 1 + 1/(2c_7)`) and :math:`c_2`,
    feasibility of :math:`k_2 \ge 0` leaves :math:`c_1 \le 1/(a l_1^2) - 1 - c_2`, and
    :math:`k_1` is largest at the largest such :math:`c_1`; :math:`k_3 \ge 0` needs
    :math:`1/c_4 \le 1/(a l_3^2) - 1 - 1/c_2` and :math:`k_1` is largest at the smallest such
    :math:`c_4`.  Then only :math:`(c_2, c_7)` remain, searched on a log grid.  The
    returned value is the largest :math:`k_1` over the grid points where :math:`k_2 \ge 0`
    and :math:`k_3 \ge 0` can be met (``-inf`` if there are none).  It is a different
    objective from the ``min(k1, k2, k3)`` of :func:`check_sufficient_conditions`; only its
    sign is comparable (feasible iff > 0).  Vectorized over broadcast gains.

    Parameters
    ----------
    q, l1, l2, l3 : array_like
        Gains (broadcast together).
    variant : {"printed", "derived"}, default "printed"
        As in :func:`sufficient_conditions`.
    n_grid : int, default 60
        Grid points per constant.
    log10_range : tuple of float, default (-4, 4)
        Range of :math:`\log_{10} c_2` and :math:`\log_{10} c_7`.

    Returns
    -------
    ndarray
        Best :math:`k_1`; > 0 means the conditions can be satisfied (with the eliminated
        constants small enough and positive, and :math:`c_1` slightly below its limit,
        by continuity).
    """
    _check_variant(variant)
    n_grid = as_integer(n_grid, "n_grid", minimum=2)
    q, l1, l2, l3 = (np.asarray(v, dtype=float) for v in (q, l1, l2, l3))
    if np.any(~(q > 0)):
        raise ValueError("q must be > 0")
    shape = np.broadcast_shapes(q.shape, l1.shape, l2.shape, l3.shape)
    q, l1, l2, l3 = (np.broadcast_to(v, shape)[..., None, None] for v in (q, l1, l2, l3))
    g = 10.0 ** np.linspace(*log10_range, n_grid)
    c2 = g[:, None]
    c7 = g[None, :]
    a = 1 + 1 / (2 * c7)
    with np.errstate(divide="ignore", invalid="ignore"):
        b1 = np.where(l1 == 0, np.inf, 1 / (a * l1**2)) - 1 - c2  # room left for c1
        b3 = np.where(l3 == 0, np.inf, 1 / (a * l3**2)) - 1 - 1 / c2  # room left for 1/c4
        inv_c1 = np.where(b1 > 0, 1 / b1, np.inf)
        c4 = np.where(l3 == 0, 0.0, np.where(b3 > 0, 1 / b3, np.inf))
        k1 = q - c7 / 2 - a * (1 + inv_c1 + c4) * l2**2 - (1.0 if variant == "derived" else 0.0)
        k1 = np.where(l2 == 0, q - c7 / 2 - (1.0 if variant == "derived" else 0.0), k1)
        feasible23 = (b1 > 0) & ((b3 > 0) | (l3 == 0))
        margin = np.where(feasible23 & np.isfinite(k1), k1, -np.inf)
    return margin.max(axis=(-2, -1))


def _necessary(q, l1, l2, l3, variant):
    out = []
    qq = q - (1.0 if variant == "derived" else 0.0)
    if l2**2 >= qq:
        out.append(
            f"l2^2 = {l2**2:g} >= lambda_min(Q){' - 1' if variant == 'derived' else ''}"
            f" = {qq:g} (k1 < {qq:g} - {l2**2:g})"
        )
    if l1**2 >= 1:
        out.append(f"l1^2 = {l1**2:g} >= 1 (k2 < 0)")
    if l3**2 >= 1:
        out.append(f"l3^2 = {l3**2:g} >= 1 (k3 < 1 - {l3**2:g})")
    return out


def check_sufficient_conditions(
    q: float,
    l1: float,
    l2: float,
    l3: float,
    *,
    variant: str = "printed",
    seed: int = 0,
    log10_bounds: tuple[float, float] = (-6.0, 6.0),
    maxiter: int = 300,
) -> ConditionsResult:
    r"""Search :math:`c_1..c_7, \zeta > 0` for which the paper's (29)-(31) hold.

    Maximizes :math:`\min(k_1, k_2, k_3)` over :math:`\log_{10}` of the eight constants with
    :func:`scipy.optimize.differential_evolution` (vectorized), polished by Nelder-Mead, and
    cross-checks with :func:`conditions_margin_reduced`.

    Parameters
    ----------
    q, l1, l2, l3 : float
        Gains (q = :math:`\lambda_{\min}(Q)` > 0).
    variant : {"printed", "derived"}, default "printed"
        As in :func:`sufficient_conditions`.
    seed : int, default 0
        Seed of the evolutionary search.
    log10_bounds : tuple of float, default (-6, 6)
        Box for :math:`\log_{10}` of every constant.
    maxiter : int, default 300
        Generations of the evolutionary search.

    Returns
    -------
    ConditionsResult
    """
    from scipy import optimize

    q, l1, l2, l3, _ = check_gains(q, l1, l2, l3, 1.0)
    _check_variant(variant)

    def neg_margin(x):
        k = sufficient_conditions(q, l1, l2, l3, 10.0 ** np.asarray(x), variant=variant)
        return -k.min(axis=0)

    res = optimize.differential_evolution(
        neg_margin,
        [log10_bounds] * 8,
        seed=seed,
        maxiter=maxiter,
        tol=1e-10,
        vectorized=True,
        updating="deferred",
        polish=False,
    )
    res2 = optimize.minimize(
        neg_margin,
        res.x,
        method="Nelder-Mead",
        bounds=[log10_bounds] * 8,
        options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 4000},
    )
    x = res2.x if res2.fun < res.fun else res.x
    x = np.clip(x, *log10_bounds)
    consts = 10.0**x
    k = sufficient_conditions(q, l1, l2, l3, consts, variant=variant)
    feasible = bool(k[0] > 0 and k[1] >= 0 and k[2] >= 0)
    reduced = float(conditions_margin_reduced(q, l1, l2, l3, variant=variant))
    return ConditionsResult(
        feasible=feasible,
        margin=float(k.min()),
        constants=dict(zip(_COND_NAMES, consts, strict=True)),
        k=k,
        reduced_margin=reduced,
        necessary_violations=_necessary(q, l1, l2, l3, variant),
        variant=variant,
    )
