"""Signal sources: the attitude reference y_d (with ẏ_d, ÿ_d) and the external disturbance d(t)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from ._validation import as_vector, timebase_dt
from .signals import signal_names

__all__ = [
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
    """

    value: Vector3Fn
    rate: Vector3Fn
    acceleration: Vector3Fn
    description: str = "user reference"
    check_derivatives: bool = True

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
    def paper(cls) -> ReferenceSignal:
        """The paper's reference y_d = [1.8, 0.1, 0.6 cos 1.5t] rad (spec §6)."""
        return cls(
            value=lambda t: np.array([1.8, 0.1, 0.6 * np.cos(1.5 * t)]),
            rate=lambda t: np.array([0.0, 0.0, -0.9 * np.sin(1.5 * t)]),
            acceleration=lambda t: np.array([0.0, 0.0, -1.35 * np.cos(1.5 * t)]),
            description="y_d = [1.8, 0.1, 0.6 cos(1.5 t)] rad",
            check_derivatives=False,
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
        zero = np.zeros(3)
        return cls(
            lambda t: att,
            lambda t: zero,
            lambda t: zero,
            description=f"y_d = {att.tolist()} rad (constant)",
            check_derivatives=False,
        )


@dataclass(frozen=True)
class DisturbanceSignal:
    """An external disturbance d(t) entering as angular acceleration [rad/s²].

    Parameters
    ----------
    value : callable
        ``value(t) -> (3,)``.
    description : str
        Human-readable formula.
    """

    value: Vector3Fn
    description: str = "user disturbance"

    def __post_init__(self):
        _check_vector_fn(self.value, "d")

    @classmethod
    def paper(cls) -> DisturbanceSignal:
        """The paper's d(t) = [1.5 sin t, 2 cos 0.5t, 1] (spec §6)."""
        return cls(
            lambda t: np.array([1.5 * np.sin(t), 2.0 * np.cos(0.5 * t), 1.0]),
            description="d = [1.5 sin t, 2 cos 0.5t, 1]",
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
        return cls(lambda t: val, description=f"d = {val.tolist()} (constant)")


def _source_block(
    outputs: list[str],
    fn: Callable[[float], np.ndarray],
    *,
    timebase: str,
    h: float | None,
    name: str,
) -> ct.NonlinearIOSystem:
    dt = timebase_dt(timebase, h)
    return ct.nlsys(
        None, lambda t, x, u, params: fn(t), inputs=0, outputs=outputs, name=name, dt=dt
    )


def reference_source(
    reference: ReferenceSignal | None = None,
    *,
    timebase: str = "continuous",
    h: float | None = None,
    name: str = "reference",
) -> ct.NonlinearIOSystem:
    """The reference as a block with outputs ``yd``, ``yd_dot``, ``yd_ddot`` (3 each).

    Parameters
    ----------
    reference : ReferenceSignal, optional
        The reference (the paper's if omitted).
    timebase : {'continuous', 'sampled'}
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
        timebase=timebase,
        h=h,
        name=name,
    )


def disturbance_source(
    disturbance: DisturbanceSignal | None = None,
    *,
    timebase: str = "continuous",
    h: float | None = None,
    name: str = "disturbance",
) -> ct.NonlinearIOSystem:
    """The external disturbance as a block with output ``d[0..2]``.

    Parameters
    ----------
    disturbance : DisturbanceSignal, optional
        The disturbance (the paper's if omitted).
    timebase : {'continuous', 'sampled'}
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
        timebase=timebase,
        h=h,
        name=name,
    )
