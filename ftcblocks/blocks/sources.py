"""Signal sources: the attitude reference y_d (with ẏ_d, ÿ_d) and the external disturbance d(t).

A source given in the parametric :class:`Harmonic` form, per axis

    s(t) = offset + a cos(ωt + φ) + b sin(ωt + φ),
    ṡ(t) = ω [−a sin(ωt + φ) + b cos(ωt + φ)],    s̈(t) = −ω² [a cos(ωt + φ) + b sin(ωt + φ)],

becomes a kernel block whose offsets, amplitudes, frequencies and phases are parameters
(``reference.offset``, ``.cos``, ``.sin``, ``.frequency``, ``.phase``; the same under
``disturbance.``), so a batch or a campaign can disperse them.  The paper's
y_d = [1.8, 0.1, 0.6 cos 1.5t] and d = [1.5 sin t, 2 cos 0.5t, 1] are of this form.  A
signal given as Python callables becomes a plain Python block (no kernel: the engines fall
back to calling it).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_vector, timebase_dt
from ..kernels import OK, Kernel, LayoutTemplate, Param, inline_kernel, kernel, kernel_system
from ..signals import signal_names

__all__ = [
    "Harmonic",
    "harmonic_terms",
    "ReferenceSignal",
    "DisturbanceSignal",
    "reference_source",
    "disturbance_source",
]

Vector3Fn = Callable[[float], ArrayLike]


def _check_vector_fn(fn: Vector3Fn, name: str) -> None:
    value = np.asarray(fn(0.0), dtype=float)
    if value.shape != (3,):
        raise ValueError(
            f"{name}(t) must return 3 values (roll, pitch, yaw); got shape {value.shape} at t = 0"
        )


def _check_derivative(
    fn: Vector3Fn, dfn: Vector3Fn, name: str, times: ArrayLike, rtol: float
) -> None:
    # A user who passes y_d with a wrong ẏ_d gets a wrong α₁ silently: catch it here.
    step = 1e-5
    for t in np.asarray(times, dtype=float):
        fd = (np.asarray(fn(t + step)) - np.asarray(fn(t - step))) / (2 * step)
        given = np.asarray(dfn(t), dtype=float)
        scale = max(1.0, float(np.max(np.abs(fd))))
        if np.max(np.abs(fd - given)) > rtol * scale:
            raise ValueError(
                f"{name} does not match the finite difference of its integral at t = {t:g} s: "
                f"given {given}, finite difference {fd}; pass consistent derivatives "
                "(or check_derivatives=False for a non-smooth signal)"
            )


HARMONIC_FIELDS = ("offset", "cos", "sin", "frequency", "phase")


@inline_kernel
def harmonic_terms(t, offset, a, b, w, phase):
    """(s, ṡ, s̈) of s = offset + a cos(ωt + φ) + b sin(ωt + φ) on one axis (scalars).

    Parameters
    ----------
    t : float
        Time [s].
    offset, a, b : float
        Offset and the cosine and sine amplitudes.
    w : float
        Angular frequency ω [rad/s].
    phase : float
        Phase φ [rad].
    """
    arg = w * t + phase
    if arg == 0.0:  # a constant axis (ω = φ = 0): the exact values, without the calls
        c, s = 1.0, arg
    else:
        c, s = math.cos(arg), math.sin(arg)
    return offset + a * c + b * s, w * (-a * s + b * c), -w * w * (a * c + b * s)


@inline_kernel
def _harmonic_into(t, p, out, derivatives):
    # out = (s, ṡ, s̈) per axis for derivatives = 3, (s,) for 1; p = offset, a, b, ω, φ.
    for i in range(3):
        v, dv, ddv = harmonic_terms(t, p[_H_OFFSET + i], p[_H_COS + i], p[_H_SIN + i],
                                    p[_H_FREQUENCY + i], p[_H_PHASE + i])  # fmt: skip
        out[i] = v
        if derivatives == 3:
            out[3 + i] = dv
            out[6 + i] = ddv


@kernel
def harmonic_reference_output(t, x, u, p, y, info):
    """Reference kernel: y = (y_d, ẏ_d, ÿ_d) of the harmonic form."""
    _harmonic_into(t, p, y, 3)
    return OK


@kernel
def harmonic_disturbance_output(t, x, u, p, y, info):
    """Disturbance kernel: y = d of the harmonic form."""
    _harmonic_into(t, p, y, 1)
    return OK


def _check_finite(value, key):
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{key} must be finite on every axis; got {value!r}")
    return arr


#: A harmonic source's parameter layout (3 values per field); its kernels read the offsets.
HARMONIC_PARAMS = LayoutTemplate([Param(key, (3,), check=_check_finite) for key in HARMONIC_FIELDS])
_H_OFFSET, _H_COS, _H_SIN, _H_FREQUENCY, _H_PHASE = (
    HARMONIC_PARAMS.offset(k) for k in HARMONIC_FIELDS
)


class _HarmonicTerm:
    """``t -> harmonic.terms(t)[order]`` (value, rate or acceleration), as an object that
    pickles (a lambda would not: loops travel to worker processes)."""

    def __init__(self, harmonic, order: int):
        self.harmonic, self.order = harmonic, order

    def __call__(self, t):
        return self.harmonic.terms(t)[self.order]


@dataclass(frozen=True)
class Harmonic:
    """A per-axis signal offset + a cos(ωt + φ) + b sin(ωt + φ), with its derivatives.

    Parameters
    ----------
    offset : array_like, shape (3,)
        Constant part.
    cos, sin : array_like, shape (3,)
        Amplitudes a (of the cosine) and b (of the sine).
    frequency : array_like, shape (3,)
        Angular frequency ω [rad/s].
    phase : array_like, shape (3,)
        Phase φ [rad].
    """

    offset: ArrayLike = 0.0
    cos: ArrayLike = 0.0
    sin: ArrayLike = 0.0
    frequency: ArrayLike = 0.0
    phase: ArrayLike = 0.0

    def __post_init__(self):
        for key in HARMONIC_FIELDS:
            object.__setattr__(self, key, as_vector(getattr(self, key), 3, key))

    def _vector(self) -> np.ndarray:
        return np.concatenate([getattr(self, key) for key in HARMONIC_FIELDS])

    def terms(self, t: float) -> np.ndarray:
        """(s, ṡ, s̈) at ``t``, shape (3, 3): rows value, rate, acceleration.

        Parameters
        ----------
        t : float
            Time [s].
        """
        out = np.empty(9)
        _harmonic_into(float(t), self._vector(), out, 3)
        return out.reshape(3, 3)

    def params(self, prefix: str) -> dict:
        """Parameter dict, keys ``prefix + '.' + field``.

        Parameters
        ----------
        prefix : str
            The source block's name.
        """
        return {f"{prefix}.{key}": getattr(self, key) for key in HARMONIC_FIELDS}


@dataclass(frozen=True)
class ReferenceSignal:
    """A desired attitude y_d(t) with its first two derivatives.

    Parameters
    ----------
    value : callable
        ``value(t) -> (3,)`` desired (φ, θ, ψ) [rad].
    rate : callable
        ``rate(t) -> (3,)`` its derivative [rad/s].
    acceleration : callable
        ``acceleration(t) -> (3,)`` its second derivative [rad/s²].
    description : str
        Human-readable formula.
    check_derivatives : bool, optional
        Check ``rate`` and ``acceleration`` against finite differences at a few times.
    harmonic : Harmonic, optional
        The parametric form the callables come from (set by :meth:`from_harmonic`): the
        source block then has a kernel.
    """

    value: Vector3Fn
    rate: Vector3Fn
    acceleration: Vector3Fn
    description: str = "user reference"
    check_derivatives: bool = True
    harmonic: Harmonic | None = None

    def __post_init__(self):
        for fn, nm in (
            (self.value, "y_d"),
            (self.rate, "y_d_dot"),
            (self.acceleration, "y_d_ddot"),
        ):
            _check_vector_fn(fn, nm)
        if self.check_derivatives:
            times = (0.0, 0.37, 1.9, 7.3)
            _check_derivative(self.value, self.rate, "y_d_dot", times, 1e-4)
            _check_derivative(self.rate, self.acceleration, "y_d_ddot", times, 1e-4)

    @classmethod
    def from_harmonic(cls, harmonic: Harmonic, description: str) -> ReferenceSignal:
        """A reference in the parametric form (the source block gets a kernel).

        Parameters
        ----------
        harmonic : Harmonic
            offset + a cos(ωt + φ) + b sin(ωt + φ) per axis.
        description : str
            Human-readable formula.
        """
        return cls(
            value=_HarmonicTerm(harmonic, 0),
            rate=_HarmonicTerm(harmonic, 1),
            acceleration=_HarmonicTerm(harmonic, 2),
            description=description,
            check_derivatives=False,
            harmonic=harmonic,
        )

    @classmethod
    def paper(cls) -> ReferenceSignal:
        """The paper's reference y_d = [1.8, 0.1, 0.6 cos 1.5t] rad (its Section 5)."""
        return cls.from_harmonic(
            Harmonic(offset=[1.8, 0.1, 0.0], cos=[0.0, 0.0, 0.6], frequency=[0.0, 0.0, 1.5]),
            "y_d = [1.8, 0.1, 0.6 cos(1.5 t)] rad",
        )

    @classmethod
    def constant(cls, attitude: ArrayLike) -> ReferenceSignal:
        """A constant attitude (rates and accelerations zero).

        Parameters
        ----------
        attitude : array_like, shape (3,)
            (φ, θ, ψ) [rad].
        """
        att = as_vector(attitude, 3, "attitude")
        return cls.from_harmonic(Harmonic(offset=att), f"y_d = {att.tolist()} rad (constant)")


@dataclass(frozen=True)
class DisturbanceSignal:
    """An external disturbance d(t) entering as angular acceleration [rad/s²].

    Parameters
    ----------
    value : callable
        ``value(t) -> (3,)``.
    description : str
        Human-readable formula.
    harmonic : Harmonic, optional
        The parametric form ``value`` comes from (set by :meth:`from_harmonic`).
    """

    value: Vector3Fn
    description: str = "user disturbance"
    harmonic: Harmonic | None = None

    def __post_init__(self):
        _check_vector_fn(self.value, "d")

    @classmethod
    def from_harmonic(cls, harmonic: Harmonic, description: str) -> DisturbanceSignal:
        """A disturbance in the parametric form (the source block gets a kernel).

        Parameters
        ----------
        harmonic : Harmonic
            offset + a cos(ωt + φ) + b sin(ωt + φ) per axis.
        description : str
            Human-readable formula.
        """
        return cls(_HarmonicTerm(harmonic, 0), description=description, harmonic=harmonic)

    @classmethod
    def paper(cls) -> DisturbanceSignal:
        """The paper's d(t) = [1.5 sin t, 2 cos 0.5t, 1] (its Section 5)."""
        return cls.from_harmonic(
            Harmonic(
                offset=[0.0, 0.0, 1.0],
                cos=[0.0, 2.0, 0.0],
                sin=[1.5, 0.0, 0.0],
                frequency=[1.0, 0.5, 0.0],
            ),  # fmt: skip
            "d = [1.5 sin t, 2 cos 0.5t, 1]",
        )

    @classmethod
    def zero(cls) -> DisturbanceSignal:
        """No external disturbance."""
        return cls.constant(np.zeros(3))

    @classmethod
    def constant(cls, value: ArrayLike) -> DisturbanceSignal:
        """A constant disturbance.

        Parameters
        ----------
        value : array_like, shape (3,)
            The disturbance [rad/s²].
        """
        val = as_vector(value, 3, "disturbance")
        return cls.from_harmonic(Harmonic(offset=val), f"d = {val.tolist()} (constant)")


def _source_block(
    outputs: list[str],
    fn: Callable[[float], np.ndarray],
    harmonic: Harmonic | None,
    output_kernel,
    *,
    timebase: str,
    h: float | None,
    name: str,
) -> ct.NonlinearIOSystem:
    dt = timebase_dt(timebase, h)
    if harmonic is None:  # a user's callables: a plain Python block, no kernel
        return ct.nlsys(
            None, lambda t, x, u, params: fn(t), inputs=0, outputs=outputs, name=name, dt=dt
        )
    layout = HARMONIC_PARAMS.build(name)
    kern = Kernel(name, 0, 0, len(outputs), layout, output_kernel)
    return kernel_system(kern, inputs=[], outputs=outputs, params=harmonic.params(name), dt=dt)


def reference_source(
    reference: ReferenceSignal | None = None,
    *,
    timebase: str = "sampled",
    h: float | None = 1e-3,
    name: str = "reference",
) -> ct.NonlinearIOSystem:
    """The reference as a block with outputs ``yd``, ``yd_dot``, ``yd_ddot`` (3 each).

    Parameters
    ----------
    reference : ReferenceSignal, optional
        The reference (the paper's if omitted).  In the :class:`Harmonic` form the block has
        a kernel and the parameters ``name + '.offset'``, ``'.cos'``, ``'.sin'``,
        ``'.frequency'``, ``'.phase'``; given as callables it is a plain Python block.
    timebase : {'sampled', 'continuous'}
        Timebase of the block.
    h : float, optional
        Sample time [s] for ``'sampled'``.
    name : str, optional
        Block name.
    """
    ref = ReferenceSignal.paper() if reference is None else reference

    def out(t):
        return np.concatenate([ref.value(t), ref.rate(t), ref.acceleration(t)])

    return _source_block(
        signal_names("yd", 3) + signal_names("yd_dot", 3) + signal_names("yd_ddot", 3),
        out,
        ref.harmonic,
        harmonic_reference_output,
        timebase=timebase,
        h=h,
        name=name,
    )


def disturbance_source(
    disturbance: DisturbanceSignal | None = None,
    *,
    timebase: str = "sampled",
    h: float | None = 1e-3,
    name: str = "disturbance",
) -> ct.NonlinearIOSystem:
    """The external disturbance as a block with output ``d[0..2]``.

    Parameters
    ----------
    disturbance : DisturbanceSignal, optional
        The disturbance (the paper's if omitted); in the :class:`Harmonic` form the block
        has a kernel (parameters as for :func:`reference_source`).
    timebase : {'sampled', 'continuous'}
        Timebase of the block.
    h : float, optional
        Sample time [s] for ``'sampled'``.
    name : str, optional
        Block name.
    """
    dist = DisturbanceSignal.paper() if disturbance is None else disturbance
    return _source_block(
        signal_names("d", 3),
        lambda t: np.asarray(dist.value(t), float),
        dist.harmonic,
        harmonic_disturbance_output,
        timebase=timebase,
        h=h,
        name=name,
    )
