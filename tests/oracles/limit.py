"""The limit: the paper's sampled loop (ILO + PPB, exact delays) as one hand-written numba loop.

Written from the equations of the docs page *The model*, independently of the library: no
ftcblocks import.  It is the speed limit the compiled engine is measured against and a test
oracle (tests/test_compiled.py checks that the engine's trajectory equals it to 1e-9); it is
not library code.

The scheme is the library's sampled-data model: at each tₖ = k h the plant's state gives
χ₁, χ₂; the reference, the disturbance, the observer's estimate d̂ (its learning law on the
oldest entries of its shift registers) and the PPB law's thrust u are computed; the faulty
thrusters deliver u_a = Λu + Δu; the plant is advanced one RK4 step with u_a and d held
(zero-order hold); the observer by forward Euler; the registers shift.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import prange

#: The paper's numbers and the project's [G] defaults.
PAPER = dict(
    k=np.array([1.0, 0.0, -1.0]),  # I = (200, 400, 200)
    omega0=1.0312e-1,
    sigma=-1.0,
    J=np.array(
        [[0.67, 0.67, -0.67, -0.67], [0.69, -0.69, -0.69, 0.69], [0.28, -0.28, 0.28, -0.28]]
    ),
    effectiveness=np.array([0.5, 1.0, 1.0, 0.7]),
    bias=np.array([2.0, 3.0, 0.0, 0.0]),
    q=16.0,
    l1=0.88,
    l2=9.0,
    l3=13.0,
    delay=0.02,
    lambda1=0.6,
    lambda2=10.0,
    nu=0.5,
    phi0=2.9,
    phi_inf=0.1,
    delta=0.2,
    chi1_0=np.array([0.5, 0.15, 1.2]),
    chi2_0=np.array([0.5, 1.0, 0.7]),
)
DIVERGENCE_LIMIT = 1e6
OK, BOUND_LOST, DIVERGED = 0, 1, 2


@numba.njit(cache=True, nogil=True)
def drift(x, k, w, sigma, out):
    """f(χ) of *The model*, term by term."""
    ph, th, ps, dph, dth, dps = x[0], x[1], x[2], x[3], x[4], x[5]
    sph, cph, sth, cth = math.sin(ph), math.cos(ph), math.sin(th), math.cos(th)
    sps, cps = math.sin(ps), math.cos(ps)
    w2 = w * w
    out[0] = (
        w * dps * cps * cth
        - w * dth * sps * sth
        + k[0]
        * (
            dth * dps
            + w * dth * cph * sps * sth
            + w * dth * cps * sph
            + w * dps * cps * cph
            + 0.5 * w2 * math.sin(2 * ps) * cph**2 * sth
            + 0.5 * w2 * cps**2 * math.sin(2 * ph)
            - w * dps * sps * sth * sph
            - 0.5 * w2 * sth**2 * sps**2 * math.sin(2 * ph)
            - 1.5 * w2 * cth**2 * math.sin(2 * ph)
            - 0.5 * w2 * math.sin(2 * ps) * sth * sph**2
        )
    )
    out[1] = (
        w * dps * sps * cph
        + w * dph * cps * sph
        + w * dps * cps * sth * sph
        + w * dth * sps * cth * sph
        + w * dph * sps * sth * cph
        + k[1]
        * (
            dph * dps
            + w * dph * cph * sps * sth
            + w * dph * cps * sph
            - w * dps * sps * cth
            - 0.5 * w2 * math.sin(2 * th) * sps**2 * cph
            - 0.5 * w2 * cth * sph * math.sin(2 * ps)
            + 1.5 * w2 * math.sin(2 * th) * cph
        )
    )
    out[2] = (
        w * dph * sph * sps * sth
        - w * dps * cph * cps * sth
        - w * dth * cph * sps * cth
        + w * dps * sps * sph
        - w * dph * cps * cph
        + k[2]
        * (
            dph * dth
            + w * dph * cps * cph
            - w * dph * sps * sth * sph
            - w * dth * sps * cth
            - 0.5 * w2 * math.sin(2 * ps) * cth * cph
            + 0.5 * w2 * sps**2 * sph * math.sin(2 * th)
            + sigma * 1.5 * w2 * math.sin(2 * th) * sph
        )
    )


@numba.njit(cache=True, nogil=True)
def rates(x, ua, d, k, w, sigma, J, dx, f):
    drift(x, k, w, sigma, f)
    for i in range(3):
        dx[i] = x[3 + i]
        acc = f[i] + d[i]
        for j in range(ua.size):
            acc += J[i, j] * ua[j]
        dx[3 + i] = acc


@numba.njit(cache=True, nogil=True)
def run(n_steps, h, x0, lam, bias, J_true, J_nom, J_pinv, every, out_e, out_x, r, status):
    """One run; records e every ``every`` steps into out_e[:, :, r] and the states (plant,
    then χ̂₂) into out_x[:, :, r] when out_x has rows.  Returns the status code."""
    P = PAPER_ARR
    k, w, sigma = P[0:3], P[3], P[4]
    q, l1, l2, l3 = P[5], P[6], P[7], P[8]
    lam1, lam2, nu = P[9], P[10], P[11]
    phi0, phi_inf, delta = P[12], P[13], P[14]
    N = int(round(P[15] / h))
    m = lam.size
    x = x0[0:6].copy()
    xhat = x0[3:6].copy()
    dhist = np.zeros((N, 3))
    xhist = np.zeros((N, 3))
    head = 0  # ring buffer: entry k steps old sits at (head + k) % N
    f = np.empty(3)
    fo = np.empty(3)
    u = np.empty(m)
    ua = np.empty(m)
    d = np.empty(3)
    k1, k2, k3, k4, tmp = np.empty(6), np.empty(6), np.empty(6), np.empty(6), np.empty(6)
    dhat = np.empty(3)
    xt = np.empty(3)
    acc = np.empty(3)
    keep_x = out_x.shape[0] > 0
    j = 0
    for step in range(n_steps + 1):
        t = step * h
        for i in range(6):
            if not (abs(x[i]) <= DIVERGENCE_LIMIT and math.isfinite(x[i])):
                status[r] = DIVERGED
                return DIVERGED
        yd = (1.8, 0.1, 0.6 * math.cos(1.5 * t))
        yd1 = (0.0, 0.0, -0.9 * math.sin(1.5 * t))
        yd2 = (0.0, 0.0, -1.35 * math.cos(1.5 * t))
        decay = (phi0 - phi_inf) * math.exp(-delta * t)
        phi, phid, phidd = decay + phi_inf, -delta * decay, delta * delta * decay
        oldest = (head + N - 1) % N
        drift(x, k, w, sigma, f)
        for i in range(3):
            e = x[i] - yd[i]
            if not (-phi < e < phi):
                status[r] = BOUND_LOST
                return BOUND_LOST
            ed = x[3 + i] - yd1[i]
            beta = e / phi
            z1 = 0.5 * math.log(beta + 1.0) - 0.5 * math.log(1.0 - beta)
            hh = 2.0 * (e + phi) * (phi - e) / (2.0 * phi)  # η⁻¹ (ϕ̲ = ϕ̄ = 1)
            eta = 1.0 / hh
            hdot = (-2.0 * e * ed + 2.0 * phi * phid) / phi - hh * phid / phi
            z1d = eta * (ed - phid * e / phi)
            a1 = -lam1 * hh * z1 + yd1[i] + phid / phi * e
            a1d = (
                -lam1 * (hdot * z1 + hh * z1d)
                + yd2[i]
                + (phidd / phi - phid * phid / (phi * phi)) * e
                + phid / phi * ed
            )
            xt[i] = x[3 + i] - xhat[i]
            dhat[i] = l1 * dhist[oldest, i] + l2 * xt[i] + l3 * xhist[oldest, i]
            z2 = x[3 + i] - a1
            sgn = 1.0 if z2 > 0 else (-1.0 if z2 < 0 else 0.0)
            acc[i] = -eta * z1 - f[i] - dhat[i] + a1d - lam2 * z2 - nu * sgn
            if step % every == 0:
                out_e[j, i, r] = e
        for a in range(m):
            s = 0.0
            for i in range(3):
                s += J_pinv[a, i] * acc[i]
            u[a] = s
            ua[a] = lam[a] * u[a] + bias[a]
        if keep_x and step % every == 0:
            for i in range(6):
                out_x[j, i, r] = x[i]
            for i in range(3):
                out_x[j, 6 + i, r] = xhat[i]
        if step % every == 0:
            j += 1
        if step == n_steps:
            break
        d[0], d[1], d[2] = 1.5 * math.sin(t), 2.0 * math.cos(0.5 * t), 1.0
        # Observer (forward Euler) with the measured state and the commanded thrust.
        for i in range(3):
            s = 0.0
            for a in range(m):
                s += J_nom[i, a] * u[a]
            fo[i] = f[i] + s + q * xt[i] + dhat[i]
        # Plant: one RK4 step with u_a and d held.
        rates(x, ua, d, k, w, sigma, J_true, k1, f)
        for i in range(6):
            tmp[i] = x[i] + 0.5 * h * k1[i]
        rates(tmp, ua, d, k, w, sigma, J_true, k2, f)
        for i in range(6):
            tmp[i] = x[i] + 0.5 * h * k2[i]
        rates(tmp, ua, d, k, w, sigma, J_true, k3, f)
        for i in range(6):
            tmp[i] = x[i] + h * k3[i]
        rates(tmp, ua, d, k, w, sigma, J_true, k4, f)
        for i in range(6):
            x[i] = x[i] + h / 6.0 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i])
        for i in range(3):
            xhat[i] = xhat[i] + h * fo[i]
        head = (head + N - 1) % N
        for i in range(3):
            dhist[head, i] = dhat[i]
            xhist[head, i] = xt[i]
    status[r] = OK
    return OK


PAPER_ARR = np.array(
    [
        *PAPER["k"],
        PAPER["omega0"],
        PAPER["sigma"],
        PAPER["q"],
        PAPER["l1"],
        PAPER["l2"],
        PAPER["l3"],
        PAPER["lambda1"],
        PAPER["lambda2"],
        PAPER["nu"],
        PAPER["phi0"],
        PAPER["phi_inf"],
        PAPER["delta"],
        PAPER["delay"],
    ]
)


@numba.njit(cache=True, parallel=True)
def run_batch(n_steps, h, x0, lam, bias, J_true, J_nom, J_pinv, every, out_e, out_x, status):
    """Runs b = 0..B-1 in parallel (lam, bias (m, B); J_true (3, m, B))."""
    for b in prange(lam.shape[1]):
        run(n_steps, h, x0, lam[:, b].copy(), bias[:, b].copy(),
            J_true[:, :, b].copy(), J_nom, J_pinv, every, out_e, out_x, b, status)  # fmt: skip


def pinv(J):
    """Right pseudo-inverse Jᵀ(JJᵀ)⁻¹."""
    return J.T @ np.linalg.inv(J @ J.T)


def simulate_limit(t_final, h=1e-3, *, every=1, keep_states=True, lam=None, bias=None, J=None):
    """One run of the limit: (e (nrec, 3), states (nrec, 9) or None, status)."""
    n = int(round(t_final / h))
    nrec = n // every + 1
    x0 = np.concatenate([PAPER["chi1_0"], PAPER["chi2_0"]])
    lam = PAPER["effectiveness"] if lam is None else lam
    bias = PAPER["bias"] if bias is None else bias
    J_true = PAPER["J"] if J is None else J
    out_e = np.full((nrec, 3, 1), np.nan)
    out_x = np.full((nrec, 9, 1) if keep_states else (0, 0, 1), np.nan)
    status = np.zeros(1, np.int64)
    run(n, h, x0, lam.astype(float), bias.astype(float), np.ascontiguousarray(J_true, float),
        PAPER["J"], pinv(PAPER["J"]), every, out_e, out_x, 0, status)  # fmt: skip
    return out_e[:, :, 0], (out_x[:, :, 0] if keep_states else None), int(status[0])


def simulate_limit_batch(t_final, lam, bias, J_true, h=1e-3, *, every=10):
    """B runs in parallel; e recorded every ``every`` steps: (e (nrec, 3, B), status (B,))."""
    n = int(round(t_final / h))
    B = lam.shape[1]
    x0 = np.concatenate([PAPER["chi1_0"], PAPER["chi2_0"]])
    out_e = np.full((n // every + 1, 3, B), np.nan)
    status = np.zeros(B, np.int64)
    run_batch(n, h, x0, np.ascontiguousarray(lam, float), np.ascontiguousarray(bias, float),
              np.ascontiguousarray(J_true, float), PAPER["J"], pinv(PAPER["J"]), every, out_e,
              np.zeros((0, 0, B)), status)  # fmt: skip
    return out_e, status
