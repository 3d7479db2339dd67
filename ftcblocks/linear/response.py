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


#: From this many frequencies on, a large system's response is solved on all of them at once
#: (:func:`_hessenberg_solve`); below, a dense solve per point.
_VECTOR_POINTS = 16
#: Frequencies per batch of that solve (bounds its memory: _CHUNK n² complex numbers).
_CHUNK = 128


def _hessenberg_solve(H: np.ndarray, G: np.ndarray, x: np.ndarray) -> np.ndarray:
    """X[k] = (x_k I − H)⁻¹ G for an upper Hessenberg H, all k at once, shape (k, n, m).

    Gaussian elimination with partial pivoting, which for a Hessenberg matrix only ever
    chooses between rows i and i + 1 (as LAPACK's Hessenberg solvers do), vectorized over
    the frequencies: O(k n²) work in n steps, against O(n²) per TB05AD call.  A zero pivot
    (x_k an eigenvalue of H) gives ``inf`` for that k.
    """
    # Frequencies last: every step works on contiguous rows of all frequencies at once.
    n, k = H.shape[0], x.size
    M = np.repeat(-H.astype(complex)[:, :, None], k, axis=2)
    M[np.arange(n), np.arange(n)] += x
    R = np.repeat(G.astype(complex)[:, :, None], k, axis=2)
    for i in range(n - 1):
        swap = np.abs(M[i + 1, i]) > np.abs(M[i, i])
        if np.any(swap):
            for A in (M[:, i:], R):
                top, low = A[i].copy(), A[i + 1]
                A[i] = np.where(swap, low, top)
                A[i + 1] = np.where(swap, top, low)
        piv = M[i, i]
        with np.errstate(divide="ignore", invalid="ignore"):
            f = np.where(piv != 0, M[i + 1, i] / piv, 0.0)
        M[i + 1, i:] -= f * M[i, i:]
        R[i + 1] -= f * R[i]
    X = np.empty_like(R)
    with np.errstate(divide="ignore", invalid="ignore"):
        for i in range(n - 1, -1, -1):
            acc = R[i] - np.einsum("jk,jmk->mk", M[i, i + 1 :], X[i + 1 :])
            X[i] = acc / M[i, i]
    singular = np.any(np.diagonal(M) == 0, axis=1)
    X[:, :, singular] = np.inf
    return X.transpose(2, 0, 1)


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

    if nx > _BATCHED_STATES:
        from slycot import tb05ad

        # One O(n³) Hessenberg reduction (TB05AD 'NG' at a point far from every eigenvalue),
        # then O(n²) per frequency on a grid (a dense solve for a few points: TB05AD's 'NH'
        # costs more than that on a hundred states).
        far = 1j * (1.0 + np.max(np.abs(A))) * 1e3
        at, bt, ct_ = tb05ad(nx, nu, ny, far, A, B, C, job="NG")[:3]

        def hessenberg(omega):
            x = point(np.atleast_1d(np.asarray(omega, float)))
            if x.size < _VECTOR_POINTS:
                return batched(omega)
            out = np.empty((ny, nu, x.size), complex)
            for start in range(0, x.size, _CHUNK):
                part = slice(start, start + _CHUNK)
                X = _hessenberg_solve(at, bt, x[part])
                with np.errstate(invalid="ignore"):  # inf X at an eigenvalue
                    out[:, :, part] = (ct_[None] @ X).transpose(1, 2, 0) + D[:, :, None]
            out[~np.isfinite(out)] = np.inf
            return out

        return hessenberg

    return batched
