"""Frequency responses of state-space systems, continuous (jω) or discrete (e^{jωh}).

Shared by the loop openings and the margins; a pole on the grid gives ``inf``, never NaN.
"""

from __future__ import annotations

from collections.abc import Callable

import control as ct
import numpy as np

__all__ = ["ss_response", "evaluator", "Response"]

#: ω ↦ a complex response.
Response = Callable[[np.ndarray], np.ndarray]

#: Above this many states the response comes from SLICOT's Hessenberg method (TB05AD, through
#: python-control); below, one batched solve is faster.
_BATCHED_STATES = 16


def ss_response(sys: ct.StateSpace, omega: np.ndarray) -> np.ndarray:
    """C (xI − A)⁻¹ B + D at x = jω (continuous) or x = e^{jωh} (discrete, dt = h).

    Complex array of shape (noutputs, ninputs, len(omega)).  Where x is an eigenvalue of A
    (the matrix is singular) the entries are ``inf``.

    Parameters
    ----------
    sys : StateSpace
        Continuous- or discrete-time system.
    omega : ndarray
        Frequencies [rad/s].
    """
    return evaluator(sys)(omega)


def evaluator(sys: ct.StateSpace) -> Response:
    """ω ↦ :func:`ss_response` of ``sys``; large systems keep their Hessenberg form.

    Parameters
    ----------
    sys : StateSpace
        Continuous- or discrete-time system.
    """
    A, B, C, D = (np.asarray(m, float) for m in (sys.A, sys.B, sys.C, sys.D))
    ny, nu, nx = D.shape[0], D.shape[1], A.shape[0]
    dt = sys.dt if sys.isdtime(strict=True) else 0.0

    def point(w: np.ndarray) -> np.ndarray:
        return np.exp(1j * w * dt) if dt else 1j * w

    if nx == 0:
        return lambda w: np.broadcast_to(D[:, :, None], (ny, nu, np.atleast_1d(w).size)).astype(
            complex
        )
    if nx > _BATCHED_STATES:
        from slycot import tb05ad

        # One O(n³) Hessenberg reduction (TB05AD 'NG' at a point far from every eigenvalue),
        # then O(n²) per frequency ('NH'), as python-control does within one call.
        far = 1j * (1.0 + np.max(np.abs(A))) * 1e3
        at, bt, ct_ = tb05ad(nx, nu, ny, far, A, B, C, job="NG")[:3]

        def hessenberg(omega):
            x = point(np.atleast_1d(np.asarray(omega, float)))
            out = np.empty((ny, nu, x.size), complex)
            for k, xk in enumerate(x):
                try:
                    out[:, :, k] = tb05ad(nx, nu, ny, xk, at, bt, ct_, job="NH")[0] + D
                except Exception:  # SLICOT reports a singular xI − A (x is a pole)
                    out[:, :, k] = np.inf
            out[~np.isfinite(out)] = np.inf
            return out

        return hessenberg

    def batched(omega):
        w = np.atleast_1d(np.asarray(omega, float))
        x = point(w)
        out = np.broadcast_to(D[:, :, None], (ny, nu, w.size)).astype(complex)
        M = x[:, None, None] * np.eye(nx)[None] - A[None]
        singular = np.zeros(w.size, bool)
        try:
            X = np.linalg.solve(M, np.broadcast_to(B, (w.size, nx, nu)))
        except np.linalg.LinAlgError:
            X = np.zeros((w.size, nx, nu), complex)
            for k in range(w.size):
                try:
                    X[k] = np.linalg.solve(M[k], B)
                except np.linalg.LinAlgError:
                    singular[k] = True
        out = out + (C[None] @ X).transpose(1, 2, 0)
        out[:, :, singular] = np.inf
        return out

    return batched
