"""Operating points (trim) of the plant and of assembled loops.

An assembled loop is in general time-varying (the paper's through φ(t), y_d(t) and d(t)).
Two kinds of operating point are offered, for any loop:

- *steady*: a loop built time-invariant (constant sources, the performance function at
  φ∞), which has a true equilibrium: ``trim_loop(loop)``; the paper's steady loop is
  built by :func:`ftcblocks.studies.paper_linear.steady_loop`;
- *frozen at t*: the loop's right-hand side evaluated at a fixed time ``t``
  (``trim_loop(loop, t=...)``), i.e. the equilibrium of the frozen-time system.

Both call :func:`control.find_operating_point`.  python-control returns ``None`` states
when the root search fails; here a non-converged search raises :class:`TrimError`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from ..blocks.plant import thruster_pseudo_inverse
from ..signals import signal_names

__all__ = [
    "TrimError",
    "OperatingPoint",
    "find_equilibrium",
    "trim_loop",
    "trim_plant",
    "require_smooth",
]


class TrimError(RuntimeError):
    """The operating-point search did not converge.

    Parameters
    ----------
    message : str
        What failed, with the solver's own message and the residual.
    result : scipy.optimize.OptimizeResult or None
        The root finder's result.
    """

    def __init__(self, message: str, *, result=None):
        super().__init__(message)
        self.result = result


@dataclass
class OperatingPoint:
    """A converged operating point.

    Parameters
    ----------
    x : ndarray
        States.
    u : ndarray
        Inputs (empty for a closed loop without inputs).
    y : ndarray
        Outputs at (x, u).
    t : float
        Time at which the system was evaluated [s].
    residual : float
        max abs(ẋ) (or abs(constraint)) left at the solution.
    output_labels : list of str
        Names of ``y``.
    info : dict
        Labels of the loop (observer, controller, robust term, ε, ...).
    """

    x: np.ndarray
    u: np.ndarray
    y: np.ndarray
    t: float
    residual: float
    output_labels: list[str] = field(default_factory=list)
    info: dict = field(default_factory=dict)

    def signal(self, base: str) -> np.ndarray:
        """Value of the vector output ``base`` (``'chi1'``, ``'u'``, ...) at the point.

        Parameters
        ----------
        base : str
            Base name of an output signal.
        """
        idx = [i for i, lab in enumerate(self.output_labels) if lab.split("[")[0] == base]
        if not idx:
            bases = sorted({lab.split("[")[0] for lab in self.output_labels})
            raise ValueError(f"no output {base!r} at this operating point; outputs: {bases}")
        return self.y[idx]


def find_equilibrium(
    sys: ct.NonlinearIOSystem,
    x0: ArrayLike,
    u0: ArrayLike | None = None,
    *,
    t: float = 0.0,
    params: dict | None = None,
    tol: float = 1e-8,
    **constraints,
) -> OperatingPoint:
    """:func:`control.find_operating_point` that raises when the search fails.

    For a discrete-time system the operating point is a fixed point of the update map,
    x = f(t, x, u) (python-control's convention).

    Parameters
    ----------
    sys : NonlinearIOSystem
        Any python-control system (continuous, or discrete-time).
    x0 : array_like
        Initial guess of the states.
    u0 : array_like, optional
        Inputs (fixed unless freed through ``constraints``); default zero.
    t : float, optional
        Time at which the right-hand side is evaluated [s] (frozen time).
    params : dict, optional
        Parameter overrides.
    tol : float, optional
        Largest accepted residual max abs(ẋ) (discrete: max abs(x[k+1] − x[k])) at the solution.
    **constraints
        Passed on to :func:`control.find_operating_point` (``iu``, ``ix``, ``y0``, ``iy``,
        ``idx``, ``root_method``...).

    Returns
    -------
    OperatingPoint

    Raises
    ------
    TrimError
        If the root finder reports failure or the residual exceeds ``tol``.
    """
    discrete = sys.isdtime(strict=True)
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (sys.nstates,):
        raise ValueError(f"x0 must have shape ({sys.nstates},); got {x0.shape}")
    u0 = np.zeros(sys.ninputs) if u0 is None else np.asarray(u0, dtype=float)
    with np.errstate(all="ignore"):
        op = ct.find_operating_point(
            sys, x0, u0, t=t, params=params, return_result=True, return_outputs=True, **constraints
        )
    result = op.result
    x, u = np.asarray(op.states, dtype=float), np.asarray(op.inputs, dtype=float)
    with np.errstate(all="ignore"):
        rhs = np.asarray(sys.dynamics(t, x, u), dtype=float)
    if discrete:
        rhs = rhs - x  # a fixed point of the update map x[k+1] = f(x[k], u)
    residual = float(np.max(np.abs(result.fun))) if np.size(result.fun) else 0.0
    if not np.all(np.isfinite(x)) or not np.isfinite(residual):
        residual = np.inf
    # The residual decides: MINPACK's hybr may flag 'not making good progress' at a root.
    if residual > tol:
        raise TrimError(
            f"the operating-point search of {sys.name!r} did not converge at t = {t:g} s: "
            f"solver says {result.message!r}; residual max|F| = {residual:.3g} "
            f"(tolerance {tol:g}), max|dx/dt| = {np.max(np.abs(rhs)) if rhs.size else 0:.3g}. "
            "Give a better initial guess x0, check that an equilibrium exists (constant "
            "reference, disturbance and faults; phi0 = phi_inf), or linearize at a "
            "trajectory point instead",
            result=result,
        )
    return OperatingPoint(
        x=x,
        u=u,
        y=np.asarray(op.outputs, dtype=float),
        t=float(t),
        residual=residual,
        output_labels=list(sys.output_labels),
    )


def require_smooth(loop: ct.InterconnectedSystem, *, timebase: str | None = "continuous") -> dict:
    """Return the loop's labels, or raise if its robust term is the non-smooth ``sgn``.

    Parameters
    ----------
    loop : InterconnectedSystem
        A loop from :func:`~ftcblocks.paper.paper_loop` (or one with ``loop.ftc.labels``).
    timebase : {'continuous', 'sampled'} or None, optional
        The timebase the caller needs (None: either).
    """
    info = getattr(loop, "ftc", None)
    labels = dict(info.labels or {}) if info is not None else {}
    if labels.get("robust") == "sgn":
        raise ValueError(
            "this loop uses the robust term sgn(z2), which has no derivative at z2 = 0: "
            "linearizing through it is meaningless. Build it with robust='tanh' (the "
            "boundary layer tanh(z2/epsilon))"
        )
    if info is not None and timebase is not None and info.timebase != timebase:
        raise ValueError(
            f"this analysis needs the {timebase} loop; got a {info.timebase} one: build the "
            f"loop with timebase={timebase!r}"
        )
    return labels


def trim_loop(
    loop: ct.InterconnectedSystem,
    *,
    t: float | None = None,
    x0: ArrayLike | None = None,
    tol: float = 1e-8,
) -> OperatingPoint:
    """Equilibrium of an assembled loop (no external inputs), frozen at time ``t``.

    A sampled-data loop (``timebase='sampled'``) gives the fixed point of its update map
    (the shift registers then hold constant histories).

    Parameters
    ----------
    loop : InterconnectedSystem
        A loop with the boundary-layer robust term (continuous or sampled), e.g.
        :func:`ftcblocks.studies.paper_linear.steady_loop`.
    t : float, optional
        Frozen time [s].  Default: 0 for a loop whose performance function is already at φ∞
        (a steady loop); otherwise required, since the answer depends on it.
    x0 : array_like, optional
        Initial guess (``loop.ftc.x0`` if omitted).
    tol : float, optional
        Accepted residual max abs(ẋ).

    Returns
    -------
    OperatingPoint
        With ``info`` holding the loop's labels (observer, controller, robust, epsilon).

    Raises
    ------
    TrimError
        When the search does not converge.
    """
    labels = require_smooth(loop, timebase=None)
    info = loop.ftc
    if t is None:
        perf = info.performance
        if not np.allclose(perf.phi0, perf.phi_inf):
            raise ValueError(
                "this loop's bound phi(t) still decays (phi0 != phi_inf): give "
                "the frozen time t explicitly, or build the loop with phi0 = phi_inf "
                "(ftcblocks.studies.paper_linear.steady_loop for the paper's)"
            )
        t = 0.0
    x0 = info.x0 if x0 is None else np.asarray(x0, dtype=float)
    if x0 is None:
        raise ValueError("x0 is required for a loop without a default initial state")
    op = find_equilibrium(loop, x0, None, t=t, tol=tol)
    op.info = {**labels, "t": float(t)}
    return op


def trim_plant(
    plant: ct.NonlinearIOSystem,
    *,
    attitude: ArrayLike,
    disturbance: ArrayLike = (0.0, 0.0, 0.0),
    J: ArrayLike | None = None,
    tol: float = 1e-10,
) -> OperatingPoint:
    """Thrust that holds the plant at rest at a given attitude.

    The plant has m > 3 thrusters for 3 axes; the trim solves for a torque v (3 unknowns,
    3 equations χ̇₂ = 0) delivered by the minimum-norm allocation u_a = J⁺ v.

    Parameters
    ----------
    plant : NonlinearIOSystem
        An :func:`~ftcblocks.blocks.plant.attitude_plant` (continuous).
    attitude : array_like, shape (3,)
        χ₁ to hold [rad] (χ₂ = 0).
    disturbance : array_like, shape (3,), optional
        Constant external disturbance d [rad/s²].
    J : array_like, shape (3, m), optional
        Thruster matrix used for the allocation (default: the plant's parameter).

    tol : float, optional
        Accepted residual.

    Returns
    -------
    OperatingPoint
        ``x`` = [χ₁, 0], ``u`` = [u_a, d] (the plant's inputs), ``y`` the plant's outputs;
        ``info['torque']`` the torque v.
    """
    key = f"{plant.name}.J"
    if J is None:
        if key not in plant.params:
            raise ValueError(f"plant has no parameter {key!r}: pass J explicitly")
        J = plant.params[key]
    Jp = thruster_pseudo_inverse(J)
    m = Jp.shape[0]
    if plant.ninputs != m + 3:
        raise ValueError(
            f"plant has {plant.ninputs} inputs; expected ua[0..{m - 1}] and "
            f"d[0..2] ({m + 3}) for a {J.shape} thruster matrix"
        )
    att = np.asarray(attitude, dtype=float)
    dist = np.asarray(disturbance, dtype=float)
    if att.shape != (3,) or dist.shape != (3,):
        raise ValueError("attitude and disturbance must have shape (3,)")
    alloc = ct.nlsys(
        None,
        lambda t, x, u, params: Jp @ u[:3],
        inputs=signal_names("v", 3),
        outputs=signal_names("ua", m),
        name="allocation",
    )
    sys = ct.interconnect(
        [alloc, plant],
        inputs=signal_names("v", 3) + signal_names("d", 3),
        outputs=list(plant.output_labels),
        name="plant-trim",
    )
    x0 = np.concatenate([att, np.zeros(3)])
    with warnings.catch_warnings():
        # python-control counts all outputs as constraints even when no y0 is given.
        warnings.filterwarnings("ignore", message="number of constraints")
        op = find_equilibrium(
            sys,
            x0,
            np.concatenate([np.zeros(3), dist]),
            ix=list(range(6)),
            iu=[3, 4, 5],
            idx=[3, 4, 5],
            tol=tol,
        )
    torque = op.u[:3]
    ua = Jp @ torque
    return OperatingPoint(
        x=op.x,
        u=np.concatenate([ua, dist]),
        y=op.y,
        t=0.0,
        residual=op.residual,
        output_labels=list(plant.output_labels),
        info={"torque": torque},
    )
