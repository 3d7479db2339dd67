"""Frequency responses of state-space systems, continuous (jω) or discrete (e^{jωh}).

Shared by the loop openings and the margins; a pole on the grid gives ``inf``, never NaN.
"""

from __future__ import annotations

from collections.abc import Callable

import control as ct
import numba
import numpy as np

__all__ = ["ss_response", "evaluator", "Response"]

#: ω ↦ a complex response.
Response = Callable[[np.ndarray], np.ndarray]

#: Above this many states the response comes from a Hessenberg form (one SLICOT TB05AD
#: reduction, then :func:`_hessenberg_response`, O(n²) per frequency); below, one batched
#: dense solve is faster.
_BATCHED_STATES = 16


@numba.njit(cache=True, nogil=True)
def _hessenberg_response(H, G, C, x, out):  # pragma: no cover - compiled
    """out[:, :, p] += C (x_p I − H)⁻¹ G for an upper Hessenberg H, each p in turn.

    Gaussian elimination with partial pivoting, which for a Hessenberg matrix only ever
    chooses between rows i and i + 1 (as LAPACK's Hessenberg solvers do): O(n²) per
    frequency against O(n³) for a dense solve.  A zero pivot (x_p an eigenvalue of H) sets
    ``out[:, :, p]`` to ``inf``.
    """
    n, m, ny = H.shape[0], G.shape[1], C.shape[0]
    M = np.empty((n, n), np.complex128)
    R = np.empty((n, m), np.complex128)
    for p in range(x.size):
        for i in range(n):
            for j in range(n):
                M[i, j] = -H[i, j]
            M[i, i] += x[p]
            for j in range(m):
                R[i, j] = G[i, j]
        for i in range(n - 1):
            if abs(M[i + 1, i]) > abs(M[i, i]):
                for j in range(i, n):
                    M[i, j], M[i + 1, j] = M[i + 1, j], M[i, j]
                for j in range(m):
                    R[i, j], R[i + 1, j] = R[i + 1, j], R[i, j]
            piv = M[i, i]
            if piv != 0:
                f = M[i + 1, i] / piv
                for j in range(i, n):
                    M[i + 1, j] -= f * M[i, j]
                for j in range(m):
                    R[i + 1, j] -= f * R[i, j]
        singular = False
        for i in range(n - 1, -1, -1):
            if M[i, i] == 0:
                singular = True
                break
            for c in range(m):
                acc = R[i, c]
                for j in range(i + 1, n):
                    acc -= M[i, j] * R[j, c]
                R[i, c] = acc / M[i, i]
        if singular:
            for a in range(ny):
                for b in range(m):
                    out[a, b, p] = np.inf
            continue
        for a in range(ny):
            for b in range(m):
                acc = out[a, b, p]
                for j in range(n):
                    acc += C[a, j] * R[j, b]
                out[a, b, p] = acc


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
        from threadpoolctl import threadpool_limits

        # One O(n³) Hessenberg reduction (TB05AD 'NG' at a point far from every eigenvalue),
        # then O(n²) per frequency, on a grid and at the single points of the margins'
        # refinements alike (TB05AD's 'NH' costs more than that on a hundred states).
        far = 1j * (1.0 + np.max(np.abs(A))) * 1e3
        # One BLAS thread: slycot carries its own OpenBLAS, loaded here (after any limit a
        # caller set), whose threads make this reduction of ~250 states take 0.5-3 s
        # instead of 15 ms on two busy cores.
        with threadpool_limits(limits=1, user_api="blas"):
            at, bt, ct_ = tb05ad(nx, nu, ny, far, A, B, C, job="NG")[:3]

        at, bt, ct_ = (np.ascontiguousarray(m, float) for m in (at, bt, ct_))

        def hessenberg(omega):
            x = np.ascontiguousarray(point(np.atleast_1d(np.asarray(omega, float))), complex)
            out = np.empty((ny, nu, x.size), complex)
            out[:] = D[:, :, None]
            _hessenberg_response(at, bt, ct_, x, out)
            out[~np.isfinite(out)] = np.inf
            return out

        return hessenberg

    return batched
