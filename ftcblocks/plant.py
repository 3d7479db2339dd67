"""Rigid spacecraft attitude plant of the paper (spec §1–2).

The state is χ = [χ₁, χ₂] with χ₁ = [φ, θ, ψ] (roll, pitch, yaw, rad) and χ₂ their rates
(rad/s):

    χ̇₁ = χ₂,    χ̇₂ = f(χ) + J u_a + d(t).

J u_a and d enter directly as angular accelerations; the inertias appear only through the
ratios k₁ = (I_y−I_z)/I_x, k₂ = (I_z−I_x)/I_y, k₃ = (I_x−I_y)/I_z in f.  f is the paper's
printed (approximate, orbit-relative) design model, reproduced as printed; its last term in
f₃ carries the sign σ (−1 as printed, +1 from the rigid-body derivation, spec §1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from ._validation import as_positive_scalar, as_vector
from .errors import SimulationDivergedError
from .signals import signal_names

__all__ = [
    "DEFAULT_THRUSTER_MATRIX",
    "PAPER_OMEGA0",
    "LEO_OMEGA0",
    "PlantModel",
    "attitude_f",
    "thruster_pseudo_inverse",
    "validate_thruster_matrix",
    "attitude_plant",
    "rk4_step",
]

#: Default thruster matrix J (3×4), spec §2 [G]: the copy kept only magnitudes; signs chosen so
#: that J has rank 3 and each column is a unit-norm torque direction.
DEFAULT_THRUSTER_MATRIX = np.array(
    [
        [0.67, 0.67, -0.67, -0.67],
        [0.69, -0.69, -0.69, 0.69],
        [0.28, -0.28, 0.28, -0.28],
    ]
)
#: Orbit rate as printed in the paper [rad/s] (a one-minute orbit).
PAPER_OMEGA0 = 1.0312e-1
#: A real low-Earth-orbit rate [rad/s], offered as the alternative reading.
LEO_OMEGA0 = 1.0312e-3


def validate_thruster_matrix(J: ArrayLike, *, name: str = "J") -> np.ndarray:
    """Return J as a float (3, m) array with m ≥ 3 and rank 3, else raise ValueError.

    Parameters
    ----------
    J : array_like
        Thruster distribution matrix, 3 × m.
    name : str, optional
        Name used in error messages.
    """
    J = np.asarray(J, dtype=float)
    if J.ndim != 2 or J.shape[0] != 3 or J.shape[1] < 3:
        raise ValueError(
            f"{name} must be a 3 x m matrix with m >= 3 thrusters; got shape {J.shape}"
        )
    if not np.all(np.isfinite(J)):
        raise ValueError(f"{name} must be finite")
    rank = np.linalg.matrix_rank(J)
    if rank < 3:
        raise ValueError(
            f"{name} has rank {rank}, but the three axes need rank 3 (J J^T invertible) "
            "for the pseudo-inverse J^+ = J^T (J J^T)^-1; check the signs of its entries"
        )
    return J


def thruster_pseudo_inverse(J: ArrayLike) -> np.ndarray:
    """Right pseudo-inverse J⁺ = Jᵀ(JJᵀ)⁻¹ of a rank-3 thruster matrix (so J J⁺ = I₃).

    Parameters
    ----------
    J : array_like
        Thruster matrix, 3 × m, rank 3.
    """
    J = validate_thruster_matrix(J)
    return J.T @ np.linalg.inv(J @ J.T)


@dataclass(frozen=True)
class PlantModel:
    """Parameters of the attitude model f(χ) and the thruster matrix.

    Parameters
    ----------
    inertia : array_like, shape (3,)
        Principal inertias (I_x, I_y, I_z) [kg m²]; only their ratios matter.
    omega0 : float
        Orbit rate ω₀ [rad/s], ≥ 0.
    sigma : {-1, 1}
        Sign of the last term of f₃ (−1 as printed, +1 from the rigid-body derivation).
    J : array_like, shape (3, m)
        Thruster matrix, rank 3.
    """

    inertia: ArrayLike = (200.0, 400.0, 200.0)
    omega0: float = PAPER_OMEGA0
    sigma: float = -1.0
    J: ArrayLike = field(default_factory=lambda: DEFAULT_THRUSTER_MATRIX.copy())

    def __post_init__(self):
        inertia = as_vector(self.inertia, 3, "inertia", positive=True)
        omega0 = float(self.omega0)
        if not np.isfinite(omega0) or omega0 < 0:
            raise ValueError(f"omega0 must be a finite orbit rate >= 0 rad/s; got {self.omega0!r}")
        if self.sigma not in (-1, 1, -1.0, 1.0):
            raise ValueError(f"sigma must be -1 (as printed) or +1 (derived); got {self.sigma!r}")
        object.__setattr__(self, "inertia", inertia)
        object.__setattr__(self, "omega0", omega0)
        object.__setattr__(self, "sigma", float(self.sigma))
        object.__setattr__(self, "J", validate_thruster_matrix(self.J))

    @property
    def k(self) -> np.ndarray:
        """Inertia ratios (k₁, k₂, k₃)."""
        Ix, Iy, Iz = self.inertia
        return np.array([(Iy - Iz) / Ix, (Iz - Ix) / Iy, (Ix - Iy) / Iz])

    @property
    def n_thrusters(self) -> int:
        """Number of thrusters m."""
        return self.J.shape[1]

    def params(self, prefix: str) -> dict:
        """Parameter dict for a python-control block, keys ``prefix + '.' + name``."""
        return {
            f"{prefix}.k": self.k,
            f"{prefix}.omega0": self.omega0,
            f"{prefix}.sigma": self.sigma,
            f"{prefix}.J": self.J,
        }


def attitude_f(
    chi1: ArrayLike, chi2: ArrayLike, k: ArrayLike, omega0: float, sigma: float
) -> np.ndarray:
    """The paper's attitude drift f(χ) (spec §1), vectorized over a trailing batch axis.

    Parameters
    ----------
    chi1 : array_like, shape (3,) or (3, B)
        Euler angles (φ, θ, ψ) [rad].
    chi2 : array_like, shape (3,) or (3, B)
        Their rates (φ̇, θ̇, ψ̇) [rad/s].
    k : array_like, shape (3,) or (3, B)
        Inertia ratios (k₁, k₂, k₃).
    omega0 : float or array_like, shape (B,)
        Orbit rate ω₀ [rad/s].
    sigma : float or array_like, shape (B,)
        Sign of the last term of f₃.

    Returns
    -------
    ndarray, shape (3,) or (3, B)
        Angular acceleration f(χ) [rad/s²].
    """
    one_run = np.ndim(chi1) == 1 and np.ndim(chi2) == 1
    if one_run and np.ndim(omega0) == 0 and np.ndim(sigma) == 0 and np.ndim(k) == 1:
        # One run: the same expression on Python floats is ~3x faster than on numpy
        # scalars, and this function is called six times per step of the loop.
        ph, th, ps = np.asarray(chi1, dtype=float).tolist()
        dph, dth, dps = np.asarray(chi2, dtype=float).tolist()
        k1, k2, k3 = np.asarray(k, dtype=float).tolist()
        w, sigma = float(omega0), float(sigma)
        sin, cos, pack = math.sin, math.cos, np.array
    else:
        # A batch: states (3, B); k (3,) or (3, B), omega0 and sigma scalars or (B,).
        ph, th, ps = chi1[0], chi1[1], chi1[2]
        dph, dth, dps = chi2[0], chi2[1], chi2[2]
        k1, k2, k3 = k[0], k[1], k[2]
        w = omega0
        sin, cos, pack = np.sin, np.cos, np.stack
    w2 = w * w
    sph, cph, sth, cth, sps, cps = sin(ph), cos(ph), sin(th), cos(th), sin(ps), cos(ps)
    s2ph, s2th, s2ps = sin(2 * ph), sin(2 * th), sin(2 * ps)

    # Laid out term by term as in spec §1, for checking against it.
    # fmt: off
    f1 = (w * dps * cps * cth - w * dth * sps * sth
          + k1 * (dth * dps + w * dth * cph * sps * sth + w * dth * cps * sph
                  + w * dps * cps * cph + 0.5 * w2 * s2ps * cph**2 * sth
                  + 0.5 * w2 * cps**2 * s2ph - w * dps * sps * sth * sph
                  - 0.5 * w2 * sth**2 * sps**2 * s2ph - 1.5 * w2 * cth**2 * s2ph
                  - 0.5 * w2 * s2ps * sth * sph**2))
    f2 = (w * dps * sps * cph + w * dph * cps * sph + w * dps * cps * sth * sph
          + w * dth * sps * cth * sph + w * dph * sps * sth * cph
          + k2 * (dph * dps + w * dph * cph * sps * sth + w * dph * cps * sph
                  - w * dps * sps * cth - 0.5 * w2 * s2th * sps**2 * cph
                  - 0.5 * w2 * cth * sph * s2ps + 1.5 * w2 * s2th * cph))
    f3 = (w * dph * sph * sps * sth - w * dps * cph * cps * sth - w * dth * cph * sps * cth
          + w * dps * sps * sph - w * dph * cps * cph
          + k3 * (dph * dth + w * dph * cps * cph - w * dph * sps * sth * sph
                  - w * dth * sps * cth - 0.5 * w2 * s2ps * cth * cph
                  + 0.5 * w2 * sps**2 * sph * s2th + sigma * 1.5 * w2 * s2th * sph))
    # fmt: on
    return pack([f1, f2, f3])


def _plant_derivative(
    x: np.ndarray, ua: np.ndarray, d: np.ndarray, k, omega0, sigma, J
) -> np.ndarray:
    chi1, chi2 = x[0:3], x[3:6]
    chi2_dot = attitude_f(chi1, chi2, k, omega0, sigma) + J @ ua + d
    return np.concatenate([chi2, chi2_dot])


def rk4_step(fun, x: np.ndarray, h: float, substeps: int = 1) -> np.ndarray:
    """Advance ``x`` by ``h`` with classical Runge–Kutta on ``fun(x)`` (inputs held).

    Parameters
    ----------
    fun : callable
        Right-hand side ``fun(x) -> dx/dt`` (time-invariant over the step: inputs are held).
    x : ndarray
        State at the start of the step, shape (n,) or (n, B).
    h : float
        Step [s].
    substeps : int, optional
        Number of RK4 sub-steps of ``h/substeps``.
    """
    dt = h / substeps
    for _ in range(substeps):
        k1 = fun(x)
        k2 = fun(x + 0.5 * dt * k1)
        k3 = fun(x + 0.5 * dt * k2)
        k4 = fun(x + dt * k3)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def check_finite_state(t: float, x: np.ndarray, limit: float, block: str) -> None:
    """Raise :class:`SimulationDivergedError` if ``x`` is non-finite or beyond ``limit``."""
    bad = ~np.isfinite(x) | (np.abs(x) > limit)
    if np.any(bad):
        idx = np.argwhere(bad)[0]
        run = int(idx[1]) if x.ndim == 2 else None
        where = f" in run {run}" if run is not None else ""
        raise SimulationDivergedError(
            f"{block}: state {int(idx[0])} diverged at t = {t:.6g} s{where} "
            f"(value {x[tuple(idx)]!r}, limit {limit:g})",
            time=t,
            axis=int(idx[0]),
            run=run,
        )


def attitude_plant(
    model: PlantModel | None = None,
    *,
    timebase: str = "continuous",
    h: float | None = None,
    substeps: int = 1,
    divergence_limit: float = 1e6,
    name: str = "plant",
) -> ct.NonlinearIOSystem:
    """The attitude plant as a python-control block.

    Parameters
    ----------
    model : PlantModel, optional
        Inertias, orbit rate, σ and J (the paper's defaults if omitted).
    timebase : {'continuous', 'sampled'}
        ``'continuous'``: ẋ = (χ₂, f + J u_a + d).  ``'sampled'``: a discrete block of step
        ``h`` whose update integrates the continuous plant over one step with its inputs held
        (zero-order hold), by RK4 with ``substeps`` sub-steps.
    h : float, optional
        Sample time [s], required for ``'sampled'``.
    substeps : int, optional
        RK4 sub-steps per sample (sampled timebase).
    divergence_limit : float, optional
        A state whose magnitude exceeds this (or is non-finite) stops the run with
        :class:`~ftcblocks.errors.SimulationDivergedError`.  ``inf`` disables the check.
    name : str, optional
        Block name; parameter keys are ``name + '.k'``, ``'.omega0'``, ``'.sigma'``, ``'.J'``.

    Returns
    -------
    NonlinearIOSystem
        Inputs ``ua[0..m-1]``, ``d[0..2]``; outputs ``chi1[0..2]``, ``chi2[0..2]``; states
        ``phi, theta, psi, phi_dot, theta_dot, psi_dot``.
    """
    model = PlantModel() if model is None else model
    m = model.n_thrusters
    keys = [f"{name}.{key}" for key in ("k", "omega0", "sigma", "J")]

    def derivative(t, x, u, params):
        k, omega0, sigma, J = (params[key] for key in keys)
        return _plant_derivative(x, u[:m], u[m : m + 3], k, omega0, sigma, J)

    states = ["phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot"]
    common = dict(
        inputs=signal_names("ua", m) + signal_names("d", 3),
        outputs=signal_names("chi1", 3) + signal_names("chi2", 3),
        states=states,
        name=name,
        params=model.params(name),
    )

    if timebase == "continuous":

        def updfcn(t, x, u, params):
            check_finite_state(t, x, divergence_limit, name)
            return derivative(t, x, u, params)

        return ct.nlsys(updfcn, lambda t, x, u, params: x, **common)
    if timebase == "sampled":
        h = as_positive_scalar(h, "h") if h is not None else None
        if h is None:
            raise ValueError("a sampled plant needs the sample time h > 0 [s]")
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1; got {substeps!r}")

        def updfcn(t, x, u, params):
            check_finite_state(t, x, divergence_limit, name)
            return rk4_step(lambda xx: derivative(t, xx, u, params), x, h, int(substeps))

        return ct.nlsys(updfcn, lambda t, x, u, params: x, dt=h, **common)
    raise ValueError(f"timebase must be 'continuous' or 'sampled'; got {timebase!r}")
