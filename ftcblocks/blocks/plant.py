"""Rigid spacecraft attitude plant of the paper (equations: :doc:`/model`).

The state is χ = [χ₁, χ₂] with χ₁ = [φ, θ, ψ] (roll, pitch, yaw, rad) and χ₂ their rates
(rad/s):

    χ̇₁ = χ₂,    χ̇₂ = f(χ) + J u_a + d(t).

J u_a and d enter directly as angular accelerations; the inertias appear only through the
ratios k₁ = (I_y−I_z)/I_x, k₂ = (I_z−I_x)/I_y, k₃ = (I_x−I_y)/I_z in f.  f is the paper's
printed (approximate, orbit-relative) design model, reproduced as printed; its last term in
f₃ carries the sign σ (−1 as printed, +1 from the rigid-body derivation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_integer, as_positive_scalar, as_vector
from ..kernels import (
    BUILD,
    DIVERGED,
    OK,
    Kernel,
    LayoutTemplate,
    Param,
    SignalState,
    inline_kernel,
    kernel,
    kernel_system,
    rk4_update,
)
from ..signals import signal_names

__all__ = [
    "DEFAULT_THRUSTER_MATRIX",
    "PAPER_OMEGA0",
    "LEO_OMEGA0",
    "PlantModel",
    "attitude_f",
    "attitude_f_terms",
    "attitude_f_into",
    "plant_rates",
    "check_state",
    "thruster_pseudo_inverse",
    "validate_thruster_matrix",
    "attitude_plant",
    "model_params",
    "check_omega0",
    "check_sigma",
    "check_thruster_matrix",
    "PLANT_PARAMS",
    "MODEL_ENTRIES",
    "MODEL_PSEUDO_INVERSE",
    "model_defaults",
    "PLANT_INTEGRATION",
    "integration_constants",
    "PLANT_INITIAL_STATE",
    "rk4_step",
    "plant_integration",
]

#: Default thruster matrix J (3×4) [G]: the paper kept only magnitudes; signs chosen so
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


def check_omega0(value, key: str = "omega0") -> float:
    """An orbit rate ω₀ as a float, finite and ≥ 0 [rad/s], else ValueError naming ``key``.

    The one check of ω₀: the model dataclasses run it on construction and the blocks'
    parameter layouts on a value given at run time.

    Parameters
    ----------
    value : float or array_like of size 1
        The value.
    key : str, optional
        Name used in the message (a parameter key such as ``'plant.omega0'``).
    """
    val = float(np.asarray(value, dtype=float).reshape(-1)[0]) if np.size(value) == 1 else None
    if val is None or not np.isfinite(val) or val < 0:
        raise ValueError(f"{key} must be a finite orbit rate >= 0 rad/s; got {value!r}")
    return val


def check_sigma(value, key: str = "sigma") -> float:
    """The sign σ of f₃'s last term, −1 (as printed) or +1 (derived), else ValueError.

    Parameters
    ----------
    value : float or array_like of size 1
        The value.
    key : str, optional
        Name used in the message.
    """
    if np.size(value) != 1 or float(np.asarray(value).reshape(-1)[0]) not in (-1.0, 1.0):
        raise ValueError(f"{key} must be -1 (as printed) or +1 (derived); got {value!r}")
    return float(np.asarray(value).reshape(-1)[0])


def check_thruster_matrix(value, key: str = "J") -> np.ndarray:
    """:func:`validate_thruster_matrix` in the ``check(value, key)`` form of a :class:`Param`.

    Parameters
    ----------
    value : array_like
        Thruster matrix, 3 × m.
    key : str, optional
        Name used in the message.
    """
    return validate_thruster_matrix(value, name=key)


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
        # The same checks the block's parameter layout runs on a value given at run time.
        object.__setattr__(self, "inertia", as_vector(self.inertia, 3, "inertia", positive=True))
        object.__setattr__(self, "omega0", check_omega0(self.omega0, "omega0"))
        object.__setattr__(self, "sigma", check_sigma(self.sigma, "sigma"))
        object.__setattr__(self, "J", check_thruster_matrix(self.J, "J"))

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


@inline_kernel
def attitude_f_terms(ph, th, ps, dph, dth, dps, k1, k2, k3, w, sigma):
    """f(χ) of :doc:`/model` on scalars: the one place the equation is written (compiled).

    Parameters
    ----------
    ph, th, ps : float
        Euler angles φ, θ, ψ [rad].
    dph, dth, dps : float
        Their rates [rad/s].
    k1, k2, k3 : float
        Inertia ratios.
    w : float
        Orbit rate ω₀ [rad/s].
    sigma : float
        Sign of the last term of f₃.

    Returns
    -------
    tuple of float
        (f₁, f₂, f₃) [rad/s²].
    """
    w2 = w * w
    sph, cph = math.sin(ph), math.cos(ph)
    sth, cth = math.sin(th), math.cos(th)
    sps, cps = math.sin(ps), math.cos(ps)
    s2ph, s2th, s2ps = math.sin(2 * ph), math.sin(2 * th), math.sin(2 * ps)
    # Laid out term by term as on the docs page *The model*, for checking against it.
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
    return f1, f2, f3


@kernel
def attitude_f_into(chi1, chi2, k, omega0, sigma, out):
    """``out[:] = f(χ)`` for one run (the form kernels call).

    Parameters
    ----------
    chi1, chi2 : ndarray, shape (3,)
        Angles and rates.
    k : ndarray, shape (3,)
        Inertia ratios.
    omega0, sigma : float
        Orbit rate and the sign of f₃'s last term.
    out : ndarray, shape (3,)
        Written with f(χ).
    """
    f1, f2, f3 = attitude_f_terms(
        chi1[0], chi1[1], chi1[2], chi2[0], chi2[1], chi2[2], k[0], k[1], k[2], omega0, sigma
    )
    out[0] = f1
    out[1] = f2
    out[2] = f3


@kernel
def _attitude_f_columns(chi1, chi2, k, omega0, sigma, out):
    for b in range(out.shape[1]):
        f1, f2, f3 = attitude_f_terms(
            chi1[0, b], chi1[1, b], chi1[2, b], chi2[0, b], chi2[1, b], chi2[2, b],
            k[0, b], k[1, b], k[2, b], omega0[b], sigma[b],
        )  # fmt: skip
        out[0, b] = f1
        out[1, b] = f2
        out[2, b] = f3


def attitude_f(
    chi1: ArrayLike, chi2: ArrayLike, k: ArrayLike, omega0: float, sigma: float
) -> np.ndarray:
    """The paper's attitude drift f(χ) (:doc:`/model`), vectorized over a trailing batch axis.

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
    chi1, chi2, k = (np.asarray(a, dtype=float) for a in (chi1, chi2, k))
    omega0, sigma = np.asarray(omega0, dtype=float), np.asarray(sigma, dtype=float)
    if chi1.ndim == chi2.ndim == k.ndim == 1 and omega0.ndim == sigma.ndim == 0:
        return np.array(attitude_f_terms(*chi1, *chi2, *k, float(omega0), float(sigma)))
    batch = np.broadcast_shapes(chi1.shape[1:], chi2.shape[1:], k.shape[1:], omega0.shape,
                                sigma.shape)  # fmt: skip
    cols = batch[0] if batch else 1

    def wide(a, rows):
        a = a.reshape((rows, -1)) if rows else a.reshape(-1)
        return np.ascontiguousarray(np.broadcast_to(a, ((rows, cols) if rows else (cols,))))

    out = np.empty((3, cols))
    _attitude_f_columns(wide(chi1, 3), wide(chi2, 3), wide(k, 3), wide(omega0, 0),
                        wide(sigma, 0), out)  # fmt: skip
    return out if batch else out[:, 0]


def rk4_step(fun, x: np.ndarray, h: float, substeps: int = 1) -> np.ndarray:
    """Advance ``x`` by ``h`` with classical Runge–Kutta on ``fun(x)`` (inputs held).

    A Python reference (tests, analysis); the compiled plant steps with the same scheme
    inside its kernel (:func:`plant_update`).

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


#: The build-time constants of a plant block's layout (see :func:`plant_integration`).
PLANT_INTEGRATION = (
    Param("divergence_limit", (), constant=BUILD),
    Param("h", (), constant=BUILD),
    Param("substeps", (), constant=BUILD),
)

#: The plant's parameter layout (keys relative to the block's name); its kernels read their
#: offsets from it.  J, sized by the thruster count m, comes last so every offset is constant.
PLANT_PARAMS = LayoutTemplate(
    [
        Param("k", (3,)),
        Param("omega0", (), check=check_omega0),
        Param("sigma", (), check=check_sigma),
        *PLANT_INTEGRATION,
        Param("J", (3, "m"), check=check_thruster_matrix),
    ]
)
_P_K, _P_W, _P_SIGMA, _P_J = (PLANT_PARAMS.offset(k) for k in ("k", "omega0", "sigma", "J"))
_P_LIMIT, _P_H, _P_SUBSTEPS = (PLANT_PARAMS.offset(e.key) for e in PLANT_INTEGRATION)
#: Initial state of a plant block from the loop's initial χ₁(0), χ₂(0).
PLANT_INITIAL_STATE = SignalState((("chi1", 3), ("chi2", 3)))


@inline_kernel
def check_state(x, limit, info):
    """DIVERGED (with index, value, limit in ``info``) if x is non-finite or beyond limit.

    Parameters
    ----------
    x : ndarray
        A state vector.
    limit : float
        Largest magnitude allowed.
    info : ndarray, shape (3,)
        Filled on failure.
    """
    for i in range(x.size):
        if not (abs(x[i]) <= limit and math.isfinite(x[i])):
            info[0] = i
            info[1] = x[i]
            info[2] = limit
            return DIVERGED
    return OK


@inline_kernel
def _input_axis(u, p, m, i):
    acc = 0.0
    for j in range(m):
        acc += p[_P_J + i * m + j] * u[j]
    return acc + u[m + i]


@inline_kernel
def _input_acceleration(u, p):
    """(J u_a + d) per axis, with u = (u_a, d): held over a sample, so formed once per step."""
    m = u.size - 3
    return _input_axis(u, p, m, 0), _input_axis(u, p, m, 1), _input_axis(u, p, m, 2)


@inline_kernel
def _rates_terms(x0, x1, x2, x3, x4, x5, g0, g1, g2, k1, k2, k3, w, sigma):
    """(χ₂, f(χ) + g) on scalars, g = J u_a + d (the plant's state equation)."""
    f1, f2, f3 = attitude_f_terms(x0, x1, x2, x3, x4, x5, k1, k2, k3, w, sigma)
    return x3, x4, x5, f1 + g0, f2 + g1, f3 + g2


@kernel
def plant_rates(x, u, p, dx):
    """dx = (χ₂, f(χ) + J u_a + d) with u = (u_a, d) and p the plant's parameter vector.

    Parameters
    ----------
    x : ndarray, shape (6,)
        State (χ₁, χ₂).
    u : ndarray, shape (m + 3,)
        Delivered thrust then external disturbance.
    p : ndarray
        Parameter vector (k, ω₀, σ, J, ...).
    dx : ndarray, shape (6,)
        Written with the derivative.
    """
    g0, g1, g2 = _input_acceleration(u, p)
    d = _rates_terms(x[0], x[1], x[2], x[3], x[4], x[5], g0, g1, g2,
                     p[_P_K], p[_P_K + 1], p[_P_K + 2], p[_P_W], p[_P_SIGMA])  # fmt: skip
    dx[0], dx[1], dx[2], dx[3], dx[4], dx[5] = d


@kernel
def plant_derivative(t, x, u, p, dx, info):
    """Continuous plant kernel: the rates, after the divergence check."""
    code = check_state(x, p[_P_LIMIT], info)
    if code != OK:
        return code
    plant_rates(x, u, p, dx)
    return OK


@kernel
def plant_update(t, x, u, p, xn, info):
    """Sampled plant kernel: RK4 over one step h with inputs held (ZOH), in substeps."""
    return rk4_update(plant_derivative, t, x, u, p, xn, info, p[_P_H], int(p[_P_SUBSTEPS]))


@kernel
def plant_output(t, x, u, p, y, info):
    """The plant outputs its state (χ₁, χ₂)."""
    for i in range(6):  # elementwise: a slice copy would check for overlap and allocate
        y[i] = x[i]
    return OK


def integration_constants(sampled: bool, h: float | None, substeps: int, limit: float) -> dict:
    """The values of :data:`PLANT_INTEGRATION` for a block's layout.

    Parameters
    ----------
    sampled, h, substeps, limit
        As returned by :func:`plant_integration`.
    """
    return {"divergence_limit": limit, "h": h if sampled else 0.0, "substeps": float(substeps)}


def plant_integration(
    timebase: str, h: float | None, substeps: int, divergence_limit: float
) -> tuple[bool, float | None, int, float]:
    """Checked integration settings of a plant block: (sampled, h, substeps, limit).

    Parameters
    ----------
    timebase : {'continuous', 'sampled'}
        Timebase of the block.
    h : float or None
        Sample time [s], required for ``'sampled'``.
    substeps : int
        RK4 sub-steps per sample (sampled timebase).
    divergence_limit : float
        Largest state magnitude before the run stops (``inf`` disables the check).
    """
    if timebase not in ("continuous", "sampled"):
        raise ValueError(f"timebase must be 'continuous' or 'sampled'; got {timebase!r}")
    sampled = timebase == "sampled"
    if sampled:
        if h is None:
            raise ValueError("a sampled plant needs the sample time h > 0 [s]")
        h = as_positive_scalar(h, "h")
    substeps = as_integer(substeps, "substeps")
    limit = float(divergence_limit)
    if not limit > 0:
        raise ValueError(f"divergence_limit must be > 0 (inf disables it); got {limit!r}")
    return sampled, h, substeps, limit


def attitude_plant(
    model: PlantModel | None = None,
    *,
    timebase: str = "sampled",
    h: float | None = 1e-3,
    substeps: int = 1,
    divergence_limit: float = 1e6,
    name: str = "plant",
) -> ct.NonlinearIOSystem:
    """The attitude plant as a python-control block.

    Parameters
    ----------
    model : PlantModel, optional
        Inertias, orbit rate, σ and J (the paper's defaults if omitted).
    timebase : {'sampled', 'continuous'}
        ``'sampled'`` (the default of every block): a discrete block of step ``h`` whose
        update integrates the continuous plant over one step with its inputs held
        (zero-order hold), by RK4 with ``substeps`` sub-steps.  ``'continuous'``:
        ẋ = (χ₂, f + J u_a + d).
    h : float, optional
        Sample time [s] of ``'sampled'`` (default 1 ms; ignored for ``'continuous'``).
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
    sampled, h, substeps, limit = plant_integration(timebase, h, substeps, divergence_limit)
    constants = integration_constants(sampled, h, substeps, limit)
    layout = PLANT_PARAMS.build(name, sizes={"m": m}, constants=constants)
    feedthrough = np.zeros((6, m + 3), bool)  # outputs are the state
    kern = Kernel(
        name,
        6,
        m + 3,
        6,
        layout,
        plant_output,
        update=plant_update if sampled else None,
        derivative=None if sampled else plant_derivative,
        feedthrough=feedthrough,
        initial_state=PLANT_INITIAL_STATE,
    )
    return kernel_system(
        kern,
        inputs=signal_names("ua", m) + signal_names("d", 3),
        outputs=signal_names("chi1", 3) + signal_names("chi2", 3),
        states=["phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot"],
        params=model.params(name),
        dt=h if sampled else 0,
    )


# Old private names of the checks (other modules import them).
_check_omega0, _check_sigma, _check_J = check_omega0, check_sigma, check_thruster_matrix


def _pseudo_inverse_of_model(values):
    return thruster_pseudo_inverse(values["model.J"])


#: The nominal-model entries of a block's layout template (the paper's f and J): keys are
#: absolute (``model.*``, each falling back to the truth plant's ``plant.*``), J is sized by
#: the thruster count m; :func:`model_defaults` gives their values for a block used alone.
MODEL_ENTRIES = (
    Param("model.k", (3,), fallback="plant.k"),
    Param("model.omega0", (), fallback="plant.omega0", check=check_omega0),
    Param("model.sigma", (), fallback="plant.sigma", check=check_sigma),
    Param("model.J", (3, "m"), fallback="plant.J", check=check_thruster_matrix),
)
#: The entry J⁺ (m × 3) derived from the nominal J at packing time (after J).
MODEL_PSEUDO_INVERSE = Param("model.J_pinv", ("m", 3), derive=_pseudo_inverse_of_model)


def model_defaults(plant: PlantModel | None = None) -> dict:
    """The values of :data:`MODEL_ENTRIES` used when neither ``model.*`` nor ``plant.*`` is
    given, by template key (``defaults=`` of :meth:`~ftcblocks.kernels.LayoutTemplate.build`).

    Parameters
    ----------
    plant : PlantModel, optional
        The model (the paper's if omitted).
    """
    plant = PlantModel() if plant is None else plant
    return {"model.k": plant.k, "model.omega0": plant.omega0, "model.sigma": plant.sigma,
            "model.J": plant.J}  # fmt: skip


def model_params(m: int, plant: PlantModel | None = None, *, pseudo_inverse: bool = True
                 ) -> list[Param]:  # fmt: skip
    """The nominal-model entries of a block's parameter layout.

    ``model.k`` (3), ``model.omega0``, ``model.sigma``, ``model.J`` (3 × m), each falling
    back to the true plant's ``plant.*`` key and, when neither is given (a block used
    alone), to ``plant``'s values; then (if ``pseudo_inverse``) J⁺ (m × 3) derived from the
    nominal J at packing time (:data:`MODEL_ENTRIES`, :data:`MODEL_PSEUDO_INVERSE`).

    Parameters
    ----------
    m : int
        Number of thrusters.
    plant : PlantModel, optional
        Values used when neither key is in the parameter dict (the paper's if omitted).
    pseudo_inverse : bool, optional
        Append the derived entry ``model.J_pinv``.
    """
    entries = MODEL_ENTRIES + ((MODEL_PSEUDO_INVERSE,) if pseudo_inverse else ())
    layout = LayoutTemplate(entries).build("model", sizes={"m": m},
                                           defaults=model_defaults(plant))  # fmt: skip
    return list(layout.params)
