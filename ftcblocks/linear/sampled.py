"""Linear analysis of the sampled-data loop as it is simulated (discrete time, step h).

The sampled loop (``timebase='sampled'``) is a python-control discrete-time system whose
update map x[k+1] = F(x[k]) is exactly what the simulation steps: the plant integrates
over the step with its inputs held (the zero-order hold), the observer advances by forward
Euler with its learning delay as shift registers of N = Tᵢ/h samples (states of the loop),
and the controller and fault are evaluated at the samples.  A finite-difference
linearization of F at a fixed point therefore contains the delay exactly (z⁻ᴺ) and the ZOH
— no Padé approximant, no half-sample delay model.

With the loop opened at a signal (:func:`~ftcblocks.linear.openings.loop_transfers`, which
accepts a sampled loop), L(z), S(z) = (I + L)⁻¹ and T(z) are discrete-time state-space
systems, and the margins of :mod:`~ftcblocks.linear.margins` (loop-at-a-time classical and
disk, multiloop disk) are computed on z = e^{jωh}, 0 < ω < π/h.  A delay margin DM [s]
(:func:`~ftcblocks.linear.margins.delay_margins`) means that a pure delay of DM/h samples
on that channel brings a gain crossover onto −1.

The robust term sgn(z₂) has no derivative: as in the continuous analysis the sampled loop
must be built with the boundary layer tanh(z₂/ε) (``robust='tanh'``).
"""

from __future__ import annotations

import control as ct
import numpy as np

from .trim import OperatingPoint, require_smooth

__all__ = [
    "closed_loop_map",
    "predict_perturbation",
    "simulate_perturbation",
]


def _sampled(loop: ct.InterconnectedSystem) -> float:
    require_smooth(loop, timebase="sampled")
    return float(loop.dt)


def closed_loop_map(
    loop: ct.InterconnectedSystem, point: OperatingPoint, *, eps: float = 1e-6
) -> np.ndarray:
    """Jacobian A = ∂F/∂x of the sampled loop's update map at a fixed point.

    Parameters
    ----------
    loop : InterconnectedSystem
        A sampled loop with the boundary-layer robust term.
    point : OperatingPoint
        A fixed point (:func:`~ftcblocks.linear.trim.trim_loop` on the sampled loop).
    eps : float, optional
        Finite-difference step of :func:`control.linearize`.

    Returns
    -------
    ndarray, shape (n, n)
        δx[k+1] = A δx[k]; the loop is stable at the point iff every abs(eig(A)) < 1.
    """
    _sampled(loop)
    lin = ct.linearize(loop, point.x, np.zeros(loop.ninputs), t=point.t, eps=eps)
    return np.asarray(lin.A, float)


def predict_perturbation(A: np.ndarray, dx0: np.ndarray, steps: int) -> np.ndarray:
    """δx[k] = Aᵏ δx₀ for k = 0..steps, shape (n, steps + 1).

    Parameters
    ----------
    A : ndarray, shape (n, n)
        From :func:`closed_loop_map`.
    dx0 : ndarray, shape (n,)
        Initial perturbation of the state.
    steps : int
        Number of samples.
    """
    out = np.empty((A.shape[0], int(steps) + 1))
    out[:, 0] = dx0
    for k in range(int(steps)):
        out[:, k + 1] = A @ out[:, k]
    return out


def simulate_perturbation(
    loop: ct.InterconnectedSystem, point: OperatingPoint, dx0: np.ndarray, steps: int
) -> np.ndarray:
    """x[k] − x* of the nonlinear sampled loop started at x* + δx₀, shape (n, steps + 1).

    Steps the loop's own update map (the one the simulation uses).

    Parameters
    ----------
    loop : InterconnectedSystem
        The sampled loop.
    point : OperatingPoint
        Its fixed point x*.
    dx0 : ndarray, shape (n,)
        Initial perturbation.
    steps : int
        Number of samples.
    """
    h = _sampled(loop)
    x = point.x + np.asarray(dx0, float)
    out = np.empty((x.size, int(steps) + 1))
    out[:, 0] = x - point.x
    u = np.zeros(loop.ninputs)
    for k in range(int(steps)):
        x = np.asarray(loop.dynamics(point.t + k * h, x, u), float)
        out[:, k + 1] = x - point.x
    return out
