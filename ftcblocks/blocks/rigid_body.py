"""An exact rigid-body truth plant, a drop-in for the paper's approximate one.

The paper's f (:doc:`/model`) is an approximate design model.  This block integrates the exact
physics with the same signals (inputs ``ua``, ``d``; outputs ``chi1``, ``chi2``; the same
state), so it swaps in for :func:`~ftcblocks.blocks.plant.attitude_plant` while the observer and
controller keep the paper's model: the mismatch becomes part of the lumped disturbance d_l.

Frames and conventions (decided here, documented in ``docs/variants.rst``):

- the orbiting frame O is LVLH: x along the velocity, z towards nadir, y along the negative
  orbit normal, so O turns at ω_O = −ω₀ ŷ_O relative to inertial space;
- χ₁ = (φ, θ, ψ) are 3-2-1 Euler angles of the body B relative to O, C = C_BO =
  R₁(φ) R₂(θ) R₃(ψ) maps O-components to B-components, χ₂ their rates;
- body rate ω = E(φ, θ) χ₂ + ω₀ c with c = −C ŷ (the orbit rate seen in B) and
  E = [[1, 0, −sθ], [0, cφ, sφcθ], [0, −sφ, cφcθ]];
- Euler's equations with the full inertia tensor I and the gravity-gradient torque
  3ω₀² n × I n (n = C ẑ, the nadir in B):
  I ω̇ = −ω × I ω + 3ω₀² n × I n + I (J u_a + d);
- the thrusters enter as in the paper, as a body angular acceleration: J u_a (and d) is the
  acceleration they give, the torque is I J u_a.  At small angles (E ≈ I) χ̈₁ then gets
  J u_a + d exactly as in the paper's χ̇₂ = f + J u_a + d;
- χ̈₁ = E⁻¹(ω̇ − Ė χ₂ + ω₀ ω_r × c), ω_r = E χ₂ (from ċ = −ω_r × c).

How it relates to the paper's f: with ω₀ = 0, f is exactly Euler's equations in body rates
(ω̇ = f(χ₁, ω) at any attitude, for principal inertias); the printed model takes the Euler
rates χ₂ for the body rate, so the exact plant adds the kinematic coupling (E(χ₁) ≠ I and
Ė χ₂, second order in the rates).  With ω₀ > 0 the exact linear orbit-coupling terms are those
of the textbook linearized LVLH equations (φ̈ = −4k₁ω₀²φ + (1−k₁)ω₀ψ̇, θ̈ = 3k₂ω₀²θ,
ψ̈ = k₃ω₀²ψ − (1+k₃)ω₀φ̇): pitch agrees with the printed f, roll and yaw do not (f₁ has
(1+k₁)ω₀ψ̇ − 2k₁ω₀²φ): the paper's "mixed-up rotation" (:doc:`/model`, item 2) is a model error
already at first order.  The loop's observer sees all of it as part of d_l.

3-2-1 angles are singular at θ = ±90° (E loses rank): the kernels stop the run there with a
:class:`~ftcblocks.errors.SimulationDivergedError` on state 1 (θ) rather than return NaNs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from ..kernels import (
    DIVERGED,
    OK,
    Kernel,
    LayoutTemplate,
    Param,
    kernel,
    kernel_system,
    rk4_update,
)
from ..signals import signal_names
from .plant import (
    DEFAULT_THRUSTER_MATRIX,
    PAPER_OMEGA0,
    PLANT_INITIAL_STATE,
    PLANT_INTEGRATION,
    PlantModel,
    check_omega0,
    check_state,
    check_thruster_matrix,
    integration_constants,
    plant_integration,
)

__all__ = [
    "RigidBodyModel",
    "validate_inertia",
    "dcm_321",
    "body_rate",
    "rigid_body_accel",
    "rigid_body_plant",
    "GIMBAL_LOCK_COS",
    "RIGID_BODY_PARAMS",
    "check_inertia",
]

#: The run stops when abs(cos θ) falls below this (3-2-1 Euler angles are singular there).
GIMBAL_LOCK_COS = 1e-6


def validate_inertia(inertia: ArrayLike, *, name: str = "inertia") -> np.ndarray:
    """Return a valid inertia tensor as a (3, 3) float array, else raise ValueError.

    Parameters
    ----------
    inertia : array_like, shape (3,) or (3, 3)
        Principal inertias (a diagonal tensor) or the full tensor with products of inertia
        [kg m²].
    name : str, optional
        Name used in error messages.

    Returns
    -------
    ndarray, shape (3, 3)
        The tensor; it is symmetric, positive definite and its principal moments satisfy
        the triangle inequalities (each at most the sum of the other two).
    """
    arr = np.asarray(inertia, dtype=float)
    if arr.shape == (3,):
        arr = np.diag(arr)
    if arr.shape != (3, 3):
        raise ValueError(
            f"{name} must be 3 principal inertias or a 3 x 3 tensor; got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite; got {arr.tolist()}")
    if not np.allclose(arr, arr.T, rtol=1e-12, atol=1e-12 * np.abs(arr).max()):
        raise ValueError(f"{name} must be symmetric (I_xy = I_yx, ...); got {arr.tolist()}")
    moments = np.linalg.eigvalsh(arr)
    if moments[0] <= 0:
        raise ValueError(
            f"{name} must be positive definite; its principal moments are {moments.tolist()}"
        )
    # A real mass distribution has each principal moment at most the sum of the others.
    for i in range(3):
        others = moments.sum() - moments[i]
        if moments[i] > others * (1 + 1e-12):
            raise ValueError(
                f"{name} violates the triangle inequality: principal moment {moments[i]:g} "
                f"exceeds the sum {others:g} of the other two (no rigid body has it); "
                f"principal moments {moments.tolist()}"
            )
    return 0.5 * (arr + arr.T)


@dataclass(frozen=True)
class RigidBodyModel:
    """Parameters of the exact rigid-body plant.

    Parameters
    ----------
    inertia : array_like, shape (3,) or (3, 3)
        Inertia tensor (products of inertia allowed) or principal inertias [kg m²].
    omega0 : float
        Orbit rate ω₀ [rad/s], ≥ 0.
    J : array_like, shape (3, m)
        Thruster matrix (body angular acceleration per unit thrust), rank 3.
    """

    inertia: ArrayLike = (200.0, 400.0, 200.0)
    omega0: float = PAPER_OMEGA0
    J: ArrayLike = field(default_factory=lambda: DEFAULT_THRUSTER_MATRIX.copy())

    def __post_init__(self):
        # The same checks the block's parameter layout runs on a value given at run time.
        object.__setattr__(self, "inertia", check_inertia(self.inertia, "inertia"))
        object.__setattr__(self, "omega0", check_omega0(self.omega0, "omega0"))
        object.__setattr__(self, "J", check_thruster_matrix(self.J, "J"))

    @classmethod
    def from_plant_model(cls, model: PlantModel) -> RigidBodyModel:
        """The rigid body the paper's model approximates (its principal inertias, ω₀, J).

        Parameters
        ----------
        model : PlantModel
            The paper's plant parameters.
        """
        return cls(inertia=np.diag(model.inertia), omega0=model.omega0, J=model.J)

    @property
    def n_thrusters(self) -> int:
        """Number of thrusters m."""
        return self.J.shape[1]

    def params(self, prefix: str) -> dict:
        """Parameter dict for a python-control block, keys ``prefix + '.' + name``.

        Parameters
        ----------
        prefix : str
            Block name.
        """
        return {
            f"{prefix}.inertia": self.inertia,
            f"{prefix}.omega0": self.omega0,
            f"{prefix}.J": self.J,
        }


@kernel
def dcm_321(ph, th, ps, C):
    """``C[:] = R₁(φ) R₂(θ) R₃(ψ)``, the 3-2-1 rotation from the orbit frame to the body.

    Parameters
    ----------
    ph, th, ps : float
        Roll, pitch, yaw [rad].
    C : ndarray, shape (3, 3)
        Written with the matrix.
    """
    sph, cph = math.sin(ph), math.cos(ph)
    sth, cth = math.sin(th), math.cos(th)
    sps, cps = math.sin(ps), math.cos(ps)
    C[0, 0] = cth * cps
    C[0, 1] = cth * sps
    C[0, 2] = -sth
    C[1, 0] = sph * sth * cps - cph * sps
    C[1, 1] = sph * sth * sps + cph * cps
    C[1, 2] = sph * cth
    C[2, 0] = cph * sth * cps + sph * sps
    C[2, 1] = cph * sth * sps - sph * cps
    C[2, 2] = cph * cth


@kernel
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@kernel
def _relative_and_body_rate(x, w0, C, wr, w):
    """wr = E χ₂ (rate relative to O), w = wr + ω₀ c (inertial body rate); returns cos θ."""
    sph, cph = math.sin(x[0]), math.cos(x[0])
    sth, cth = math.sin(x[1]), math.cos(x[1])
    dph, dth, dps = x[3], x[4], x[5]
    dcm_321(x[0], x[1], x[2], C)
    wr[0] = dph - sth * dps
    wr[1] = cph * dth + sph * cth * dps
    wr[2] = -sph * dth + cph * cth * dps
    for i in range(3):
        w[i] = wr[i] - w0 * C[i, 1]
    return cth


@kernel
def rigid_body_accel(x, u, inertia, inertia_inv, w0, J, out):
    """``out[:] = χ̈₁``, the Euler-angle accelerations of the exact rigid body.

    Parameters
    ----------
    x : ndarray, shape (6,)
        State (χ₁, χ₂).
    u : ndarray, shape (m + 3,)
        Delivered thrust then external disturbance (angular acceleration).
    inertia, inertia_inv : ndarray, shape (3, 3)
        Inertia tensor and its inverse.
    w0 : float
        Orbit rate ω₀ [rad/s].
    J : ndarray, shape (3, m)
        Thruster matrix.
    out : ndarray, shape (3,)
        Written with χ̈₁.

    Returns
    -------
    float
        cos θ (the caller stops the run near the 3-2-1 singularity).
    """
    m = u.size - 3
    C = np.empty((3, 3))
    wr, w, Iw, n, In, tq = (
        np.empty(3),
        np.empty(3),
        np.empty(3),
        np.empty(3),
        np.empty(3),
        np.empty(3),
    )
    cth = _relative_and_body_rate(x, w0, C, wr, w)
    for i in range(3):
        n[i] = C[i, 2]
    for i in range(3):
        acc_w = 0.0
        acc_n = 0.0
        for j in range(3):
            acc_w += inertia[i, j] * w[j]
            acc_n += inertia[i, j] * n[j]
        Iw[i] = acc_w
        In[i] = acc_n
    g0, g1, g2 = _cross(w[0], w[1], w[2], Iw[0], Iw[1], Iw[2])
    t0, t1, t2 = _cross(n[0], n[1], n[2], In[0], In[1], In[2])
    k = 3.0 * w0 * w0
    tq[0], tq[1], tq[2] = -g0 + k * t0, -g1 + k * t1, -g2 + k * t2
    # c = -C ŷ, so ċ = -ω_r × c and ω₀ ω_r × c enters with a + sign; in terms of C ŷ:
    ce0, ce1, ce2 = -C[0, 1], -C[1, 1], -C[2, 1]
    q0, q1, q2 = _cross(wr[0], wr[1], wr[2], ce0, ce1, ce2)
    sph, cph = math.sin(x[0]), math.cos(x[0])
    sth = math.sin(x[1])
    dph, dth, dps = x[3], x[4], x[5]
    # Ė χ₂, from differentiating E(φ, θ) along the motion.
    ed0 = -cth * dth * dps
    ed1 = -sph * dph * dth + (cph * dph * cth - sph * sth * dth) * dps
    ed2 = -cph * dph * dth + (-sph * dph * cth - cph * sth * dth) * dps
    r = np.empty(3)
    for i in range(3):
        acc = 0.0
        for j in range(3):
            acc += inertia_inv[i, j] * tq[j]
        for j in range(m):
            acc += J[i, j] * u[j]
        r[i] = acc + u[m + i]
    r[0] += -ed0 + w0 * q0
    r[1] += -ed1 + w0 * q1
    r[2] += -ed2 + w0 * q2
    # Solve E a = r (E is upper block-triangular in φ̈).
    out[1] = cph * r[1] - sph * r[2]
    out[2] = (sph * r[1] + cph * r[2]) / cth
    out[0] = r[0] + sth * out[2]
    return cth


def check_inertia(value, key: str = "inertia") -> np.ndarray:
    """:func:`validate_inertia` in the ``check(value, key)`` form of a :class:`Param`.

    Parameters
    ----------
    value : array_like, shape (3,) or (3, 3)
        Principal inertias or the tensor [kg m²].
    key : str, optional
        Name used in the message.
    """
    return validate_inertia(value, name=key)


def _inverse_inertia(values):
    return np.linalg.inv(values["inertia"])


#: The rigid body's parameter layout (keys relative to the block's name); its kernels read
#: their offsets from it.  J, sized by the thruster count m, comes last.
RIGID_BODY_PARAMS = LayoutTemplate(
    [
        Param("inertia", (3, 3), check=check_inertia),
        Param("inertia_inv", (3, 3), derive=_inverse_inertia),
        Param("omega0", (), check=check_omega0),
        *PLANT_INTEGRATION,
        Param("J", (3, "m"), check=check_thruster_matrix),
    ]
)
_P_I, _P_IINV, _P_W, _P_J = (
    RIGID_BODY_PARAMS.offset(k) for k in ("inertia", "inertia_inv", "omega0", "J")
)
_P_LIMIT, _P_H, _P_SUBSTEPS = (RIGID_BODY_PARAMS.offset(e.key) for e in PLANT_INTEGRATION)


@kernel
def _rates(x, u, p, dx):
    m = u.size - 3
    inertia = p[_P_I : _P_I + 9].reshape((3, 3))
    inertia_inv = p[_P_IINV : _P_IINV + 9].reshape((3, 3))
    J = p[_P_J : _P_J + 3 * m].reshape((3, m))
    cth = rigid_body_accel(x, u, inertia, inertia_inv, p[_P_W], J, dx[3:6])
    for i in range(3):
        dx[i] = x[3 + i]
    return cth


@kernel
def _lock(x, info):
    info[0] = 1
    info[1] = x[1]
    info[2] = math.pi / 2
    return DIVERGED


@kernel
def rigid_body_derivative(t, x, u, p, dx, info):
    """Continuous kernel: the rates, after the divergence and 3-2-1 singularity checks."""
    code = check_state(x, p[_P_LIMIT], info)
    if code != OK:
        return code
    if abs(_rates(x, u, p, dx)) < GIMBAL_LOCK_COS:
        return _lock(x, info)
    return OK


@kernel
def rigid_body_update(t, x, u, p, xn, info):
    """Sampled kernel: RK4 over one step h with inputs held (ZOH), in substeps."""
    return rk4_update(rigid_body_derivative, t, x, u, p, xn, info, p[_P_H],
                      int(p[_P_SUBSTEPS]))  # fmt: skip


@kernel
def rigid_body_output(t, x, u, p, y, info):
    """The plant outputs its state (χ₁, χ₂)."""
    y[:] = x
    return OK


def body_rate(chi1: ArrayLike, chi2: ArrayLike, omega0: float) -> np.ndarray:
    """Inertial body rate ω = E(χ₁) χ₂ + ω₀ c(χ₁) [rad/s] (body components).

    Parameters
    ----------
    chi1, chi2 : array_like, shape (3,)
        Euler angles relative to the orbit frame and their rates.
    omega0 : float
        Orbit rate ω₀ [rad/s].
    """
    x = np.concatenate([np.asarray(chi1, float), np.asarray(chi2, float)])
    C, wr, w = np.empty((3, 3)), np.empty(3), np.empty(3)
    _relative_and_body_rate(x, float(omega0), C, wr, w)
    return w


def rigid_body_plant(
    model: RigidBodyModel | None = None,
    *,
    timebase: str = "continuous",
    h: float | None = None,
    substeps: int = 1,
    divergence_limit: float = 1e6,
    name: str = "plant",
) -> ct.NonlinearIOSystem:
    """The exact rigid-body attitude plant as a python-control block.

    Parameters
    ----------
    model : RigidBodyModel, optional
        Inertia tensor, orbit rate and J (the paper's principal inertias, ω₀ and J if
        omitted).
    timebase : {'continuous', 'sampled'}
        ``'continuous'``: ẋ = (χ₂, χ̈₁).  ``'sampled'``: a discrete block of step ``h``
        integrating the continuous plant over each step with its inputs held (ZOH) by RK4
        with ``substeps`` sub-steps (as :func:`~ftcblocks.blocks.plant.attitude_plant`).
    h : float, optional
        Sample time [s], required for ``'sampled'``.
    substeps : int, optional
        RK4 sub-steps per sample (sampled timebase).
    divergence_limit : float, optional
        A state whose magnitude exceeds this (or is non-finite) stops the run with
        :class:`~ftcblocks.errors.SimulationDivergedError`; so does abs(cos θ) below
        :data:`GIMBAL_LOCK_COS`.
    name : str, optional
        Block name; parameter keys are ``name + '.inertia'``, ``'.omega0'``, ``'.J'``.

    Returns
    -------
    NonlinearIOSystem
        Inputs ``ua[0..m-1]``, ``d[0..2]``; outputs ``chi1[0..2]``, ``chi2[0..2]``; states
        ``phi, theta, psi, phi_dot, theta_dot, psi_dot`` (the paper plant's signals).
    """
    model = RigidBodyModel() if model is None else model
    m = model.n_thrusters
    sampled, h, substeps, limit = plant_integration(timebase, h, substeps, divergence_limit)
    constants = integration_constants(sampled, h, substeps, limit)
    layout = RIGID_BODY_PARAMS.build(name, sizes={"m": m}, constants=constants)
    kern = Kernel(
        name,
        6,
        m + 3,
        6,
        layout,
        rigid_body_output,
        update=rigid_body_update if sampled else None,
        derivative=None if sampled else rigid_body_derivative,
        feedthrough=np.zeros((6, m + 3), bool),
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
