"""The nominal model in control-affine form: χ̈₁ = F(χ₁, χ₂) + G(χ₁) (J u_a + d).

The controller, the observers and the allocation of an *exact-model* loop read F and G from
here, for either nominal model:

- ``'paper'``: the paper's design model, F = f(χ) (:func:`~ftcblocks.blocks.plant.attitude_f_terms`)
  and G = I;
- ``'rigid-body'``: the exact rigid body of :mod:`ftcblocks.blocks.rigid_body` (full inertia tensor
  with products of inertia, 3-2-1 Euler angles relative to LVLH, gravity gradient, orbit
  rate).  With the body rate ω = E(χ₁) χ₂ + ω₀ c(χ₁) and Euler's equations
  I ω̇ = −ω × Iω + 3ω₀² n × In + I (J u_a + d) (J u_a is a body angular acceleration, the
  torque is I J u_a),

      G(χ₁) = E(χ₁)⁻¹ = [[1, sφ tθ, cφ tθ], [0, cφ, −sφ], [0, sφ/cθ, cφ/cθ]],
      F(χ)  = E⁻¹ [ I⁻¹(−ω × Iω + 3ω₀² n × In) − Ė χ₂ + ω₀ (E χ₂) × c ],

  c = −C ŷ the orbit rate's direction and n = C ẑ the nadir, both in body axes
  (C = R₁(φ)R₂(θ)R₃(ψ)).  G depends on φ and θ only; it is singular at θ = ±90°.

The model's parameters sit in a block's parameter vector as one *model entry*:
:func:`affine_model_params` lays it out (the kind first, a build-time constant) and the
kernels find every piece from its offset.  Parameter keys: ``'paper'`` reads ``model.k``,
``model.omega0``, ``model.sigma``, ``model.J``; ``'rigid-body'`` reads ``model.inertia``
(3 × 3, products of inertia allowed), ``model.omega0``, ``model.J``; each falls back to the
truth plant's ``plant.*`` key (so a deliberate mismatch is a ``model.*`` value).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from .. import names
from ..kernels import LayoutTemplate, Param, inline_kernel, kernel
from .plant import (
    MODEL_ENTRIES,
    MODEL_PSEUDO_INVERSE,
    PlantModel,
    attitude_f_terms,
    check_omega0,
    check_thruster_matrix,
    model_defaults,
)
from .rigid_body import RigidBodyModel, validate_inertia

__all__ = [
    "MODELS",
    "PAPER_MODEL",
    "RIGID_BODY_MODEL",
    "AFFINE_SIZE",
    "MODEL_ENTRY",
    "affine_model_entries",
    "affine_model_defaults",
    "affine_model_params",
    "model_size",
    "model_j_offset",
    "affine_terms",
    "affine_model",
]

#: Nominal models the exact-model blocks take by name; defined once, in
#: :data:`ftcblocks.names.MODELS`, where the commands' ``--help`` reads them.
MODELS = names.MODELS
#: Kind codes stored as the first float of a model entry.
PAPER_MODEL, RIGID_BODY_MODEL = 0, 1
#: Length of the array :func:`affine_terms` fills: F (3), G (3 × 3), G⁻¹ = E (3 × 3).
AFFINE_SIZE = 21



@inline_kernel
def model_size(p, off, m, pinv):
    """Floats the model entry at ``p[off]`` takes (kind, parameters, J, J⁺ if ``pinv``)."""
    body = _PAPER_SIZE if p[off] == PAPER_MODEL else _RIGID_SIZE
    return 1 + body + 3 * m + (3 * m if pinv else 0)


@inline_kernel
def model_j_offset(p, off):
    """Offset of J (3 × m, C order) in the model entry at ``p[off]``; J⁺ follows it."""
    return off + 1 + (_PAPER_SIZE if p[off] == PAPER_MODEL else _RIGID_SIZE)


@inline_kernel
def _identity(out):
    for k in range(3, AFFINE_SIZE):
        out[k] = 0.0
    for i in range(3):
        out[3 + 4 * i] = 1.0
        out[12 + 4 * i] = 1.0


@inline_kernel
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@inline_kernel
def _rigid_terms(x0, x1, x2, x3, x4, x5, p, off, out):
    sph, cph = math.sin(x0), math.cos(x0)
    sth, cth = math.sin(x1), math.cos(x1)
    sps, cps = math.sin(x2), math.cos(x2)
    ia, iv, w0 = off + _RIGID_I, off + _RIGID_IINV, p[off + _RIGID_W]
    # E (body rate per Euler rate) and G = E⁻¹.
    E = out[12:21]
    E[0], E[1], E[2] = 1.0, 0.0, -sth
    E[3], E[4], E[5] = 0.0, cph, sph * cth
    E[6], E[7], E[8] = 0.0, -sph, cph * cth
    G = out[3:12]
    tth = sth / cth
    G[0], G[1], G[2] = 1.0, sph * tth, cph * tth
    G[3], G[4], G[5] = 0.0, cph, -sph
    G[6], G[7], G[8] = 0.0, sph / cth, cph / cth
    # Columns ŷ and ẑ of the orbit frame in body axes: C ŷ and n = C ẑ.
    y0, y1, y2 = cth * sps, sph * sth * sps + cph * cps, cph * sth * sps - sph * cps
    n0, n1, n2 = -sth, sph * cth, cph * cth
    wr0 = x3 - sth * x5
    wr1 = cph * x4 + sph * cth * x5
    wr2 = -sph * x4 + cph * cth * x5
    # c = −C ŷ: ω = ω_r + ω₀ c.
    w_0, w_1, w_2 = wr0 - w0 * y0, wr1 - w0 * y1, wr2 - w0 * y2
    Iw0 = p[ia] * w_0 + p[ia + 1] * w_1 + p[ia + 2] * w_2
    Iw1 = p[ia + 3] * w_0 + p[ia + 4] * w_1 + p[ia + 5] * w_2
    Iw2 = p[ia + 6] * w_0 + p[ia + 7] * w_1 + p[ia + 8] * w_2
    In0 = p[ia] * n0 + p[ia + 1] * n1 + p[ia + 2] * n2
    In1 = p[ia + 3] * n0 + p[ia + 4] * n1 + p[ia + 5] * n2
    In2 = p[ia + 6] * n0 + p[ia + 7] * n1 + p[ia + 8] * n2
    g0, g1, g2 = _cross(w_0, w_1, w_2, Iw0, Iw1, Iw2)
    t0, t1, t2 = _cross(n0, n1, n2, In0, In1, In2)
    k = 3.0 * w0 * w0
    tq0, tq1, tq2 = k * t0 - g0, k * t1 - g1, k * t2 - g2
    # ω̇ − (J u_a + d) = I⁻¹ (−ω × Iω + gravity gradient).
    a0 = p[iv] * tq0 + p[iv + 1] * tq1 + p[iv + 2] * tq2
    a1 = p[iv + 3] * tq0 + p[iv + 4] * tq1 + p[iv + 5] * tq2
    a2 = p[iv + 6] * tq0 + p[iv + 7] * tq1 + p[iv + 8] * tq2
    # Ė χ₂ (E differentiated along the motion) and ω₀ ω_r × c (from ċ = −ω_r × c).
    ed0 = -cth * x4 * x5
    ed1 = -sph * x3 * x4 + (cph * x3 * cth - sph * sth * x4) * x5
    ed2 = -cph * x3 * x4 + (-sph * x3 * cth - cph * sth * x4) * x5
    q0, q1, q2 = _cross(wr0, wr1, wr2, -y0, -y1, -y2)
    r0 = a0 - ed0 + w0 * q0
    r1 = a1 - ed1 + w0 * q1
    r2 = a2 - ed2 + w0 * q2
    out[0] = G[0] * r0 + G[1] * r1 + G[2] * r2
    out[1] = G[4] * r1 + G[5] * r2
    out[2] = G[7] * r1 + G[8] * r2
    return cth


@inline_kernel
def affine_terms(x0, x1, x2, x3, x4, x5, p, off, out):
    """Fill ``out`` with F(χ) (3), G(χ₁) (3 × 3) and E(χ₁) = G⁻¹ (3 × 3), C order.

    The one place the control-affine model is written; every exact-model kernel calls it.

    Parameters
    ----------
    x0, x1, x2 : float
        χ₁ = (φ, θ, ψ) [rad].
    x3, x4, x5 : float
        χ₂, their rates [rad/s].
    p : ndarray
        The block's parameter vector.
    off : int
        Offset of the model entry (its kind code).
    out : ndarray, shape (AFFINE_SIZE,)
        Written with (F, G, E).

    Returns
    -------
    float
        cos θ (1 for the paper's model): G is singular where it vanishes.
    """
    if p[off] == PAPER_MODEL:
        f1, f2, f3 = attitude_f_terms(
            x0, x1, x2, x3, x4, x5, p[off + _PAPER_K], p[off + _PAPER_K + 1],
            p[off + _PAPER_K + 2], p[off + _PAPER_W], p[off + _PAPER_SIGMA],
        )  # fmt: skip
        out[0], out[1], out[2] = f1, f2, f3
        _identity(out)
        return 1.0
    return _rigid_terms(x0, x1, x2, x3, x4, x5, p, off, out)


@kernel
def _affine_terms_call(x, p, off, out):
    return affine_terms(x[0], x[1], x[2], x[3], x[4], x[5], p, off, out)


def _check_inertia(value, key):
    return validate_inertia(value, name=key)


def _check_model(model: str) -> str:
    if model not in MODELS:
        raise ValueError(f"model must be one of {MODELS}; got {model!r}")
    return model


def _inverse_inertia(values):
    return np.linalg.inv(values["model.inertia"])


#: The model entry of each nominal model, as layout-template entries (absolute keys, J sized
#: by the thruster count m): the kind code first, then the kind's parameters, then J.
MODEL_ENTRY = {
    "paper": (Param("model_kind", (), constant=float(PAPER_MODEL)), *MODEL_ENTRIES),
    "rigid-body": (
        Param("model_kind", (), constant=float(RIGID_BODY_MODEL)),
        Param("model.inertia", (3, 3), fallback="plant.inertia", check=_check_inertia),
        Param("model.inertia_inv", (3, 3), derive=_inverse_inertia),
        Param("model.omega0", (), fallback="plant.omega0", check=check_omega0),
        Param("model.J", (3, "m"), fallback="plant.J", check=check_thruster_matrix),
    ),
}


_PAPER_TEMPLATE, _RIGID_TEMPLATE = (LayoutTemplate(MODEL_ENTRY[k]) for k in MODELS)
# Offsets inside a model entry (from its kind code), read from the entries: the paper's
# k, ω₀, σ; the rigid body's I, I⁻¹, ω₀; and each kind's size before J.
_PAPER_K, _PAPER_W, _PAPER_SIGMA, _PAPER_SIZE = (
    _PAPER_TEMPLATE.offset(k) for k in ("model.k", "model.omega0", "model.sigma", "model.J")
)
_RIGID_I, _RIGID_IINV, _RIGID_W, _RIGID_SIZE = (
    _RIGID_TEMPLATE.offset(k)
    for k in ("model.inertia", "model.inertia_inv", "model.omega0", "model.J")
)
_PAPER_SIZE, _RIGID_SIZE = _PAPER_SIZE - 1, _RIGID_SIZE - 1  # without the kind code


def affine_model_entries(model: str = "paper", *, pseudo_inverse: bool = True) -> tuple:
    """The model entry of ``model`` for a block's layout template (:data:`MODEL_ENTRY`,
    then J⁺ if ``pseudo_inverse``); :func:`affine_model_defaults` gives its defaults.

    Parameters
    ----------
    model : {'paper', 'rigid-body'}
        Nominal model.
    pseudo_inverse : bool, optional
        Append J⁺ = Jᵀ(JJᵀ)⁻¹ (derived from J at packing time).
    """
    _check_model(model)
    return MODEL_ENTRY[model] + ((MODEL_PSEUDO_INVERSE,) if pseudo_inverse else ())


def affine_model_defaults(model: str = "paper", *, plant: PlantModel | None = None,
                          rigid_body: RigidBodyModel | None = None) -> dict:  # fmt: skip
    """Values of the model entry's keys for a block used alone, by template key.

    Parameters
    ----------
    model : {'paper', 'rigid-body'}
        Nominal model.
    plant : PlantModel, optional
        Defaults of the paper's model (the paper's if omitted).
    rigid_body : RigidBodyModel, optional
        Defaults of the rigid-body model (the rigid body of ``plant`` if omitted).
    """
    _check_model(model)
    plant = PlantModel() if plant is None else plant
    if model == "paper":
        return model_defaults(plant)
    rb = RigidBodyModel.from_plant_model(plant) if rigid_body is None else rigid_body
    return {"model.inertia": rb.inertia, "model.omega0": rb.omega0, "model.J": rb.J}


def affine_model_params(
    m: int,
    model: str = "paper",
    *,
    plant: PlantModel | None = None,
    rigid_body: RigidBodyModel | None = None,
    pseudo_inverse: bool = True,
) -> list[Param]:
    """The model entry of an exact-model block's parameter layout.

    A constant kind code, then the kind's parameters (``'paper'``: ``model.k``,
    ``model.omega0``, ``model.sigma`` as :func:`~ftcblocks.blocks.plant.model_params`;
    ``'rigid-body'``: ``model.inertia`` (3 × 3), its inverse (derived), ``model.omega0``),
    then ``model.J`` and (if ``pseudo_inverse``) J⁺ derived from it.  Every key falls back
    to the truth plant's ``plant.*`` and, failing that, to the values given here.

    Parameters
    ----------
    m : int
        Number of thrusters.
    model : {'paper', 'rigid-body'}
        Nominal model.
    plant : PlantModel, optional
        Defaults of the paper's model (the paper's if omitted).
    rigid_body : RigidBodyModel, optional
        Defaults of the rigid-body model (the rigid body of ``plant`` if omitted).
    pseudo_inverse : bool, optional
        Append J⁺ = Jᵀ(JJᵀ)⁻¹.
    """
    template = LayoutTemplate(affine_model_entries(model, pseudo_inverse=pseudo_inverse))
    defaults = affine_model_defaults(model, plant=plant, rigid_body=rigid_body)
    return list(template.build("model", sizes={"m": m}, defaults=defaults).params)


def affine_model(
    chi1: ArrayLike,
    chi2: ArrayLike,
    model: str = "rigid-body",
    *,
    inertia: ArrayLike = (200.0, 400.0, 200.0),
    omega0: float = 1.0312e-1,
    k: ArrayLike | None = None,
    sigma: float = -1.0,
) -> tuple[np.ndarray, np.ndarray]:
    """(F(χ), G(χ₁)) of a nominal model at one state (the compiled kernel, from Python).

    Parameters
    ----------
    chi1, chi2 : array_like, shape (3,)
        Euler angles [rad] and their rates [rad/s].
    model : {'paper', 'rigid-body'}
        Nominal model.
    inertia : array_like, shape (3,) or (3, 3)
        Inertia tensor [kg m²] (``'rigid-body'``; the paper's k from its diagonal when ``k``
        is omitted).
    omega0 : float
        Orbit rate ω₀ [rad/s].
    k : array_like, shape (3,), optional
        Inertia ratios of the paper's f (``'paper'``).
    sigma : float
        Sign of the last term of f₃ (``'paper'``).

    Returns
    -------
    F : ndarray, shape (3,)
        Drift [rad/s²].
    G : ndarray, shape (3, 3)
        Input map of J u_a + d.
    """
    _check_model(model)
    x = np.concatenate([np.asarray(chi1, float).reshape(3), np.asarray(chi2, float).reshape(3)])
    I = validate_inertia(inertia)
    if model == "paper":
        if k is None:
            k = PlantModel(inertia=np.diag(I), omega0=omega0, sigma=sigma).k
        p = np.concatenate([[PAPER_MODEL], np.asarray(k, float).reshape(3), [omega0, sigma]])
    else:
        p = np.concatenate([[RIGID_BODY_MODEL], I.ravel(), np.linalg.inv(I).ravel(), [omega0]])
    out = np.empty(AFFINE_SIZE)
    _affine_terms_call(x, p, 0, out)
    return out[:3].copy(), out[3:12].reshape(3, 3).copy()
