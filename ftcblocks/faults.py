"""Actuator faults u → u_a = Λ(t) u + Δu(t) (spec §3) and the lumped disturbance.

Per thruster i: effectiveness λᵢ ∈ [0, 1] (1 healthy, 0 complete outage) and additive bias
Δuᵢ, both reached from the healthy values (1, 0) at the onset time t_on,i, abruptly
(``ramp = 0``) or linearly over ``ramp`` seconds (an incipient fault).  Constant faults
from t = 0 are ``onset = 0, ramp = 0``.

With faults the plant sees χ̇₂ = f + J u + d_l with the lumped disturbance

    d_l = J Δu + J (Λ − I) u + d(t)    (= J(u_a − u) + d),

computed here only (:func:`lumped_disturbance`), and output by the fault block.  The block
can also saturate each thruster at ``limit`` (u_a = Λ sat(u) + Δu), a variant the paper
leaves to future work; by default there is no limit.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from ._batch import column
from ._validation import as_vector, timebase_dt
from .plant import DEFAULT_THRUSTER_MATRIX, validate_thruster_matrix
from .signals import signal_names

__all__ = [
    "ActuatorFault",
    "fault_fraction",
    "effectiveness_at",
    "bias_at",
    "fault_state",
    "delivered_thrust",
    "lumped_disturbance",
    "actuator_fault",
]


@dataclass(frozen=True)
class ActuatorFault:
    """A fault schedule for m thrusters.

    Parameters
    ----------
    effectiveness : array_like, shape (m,)
        Effectiveness λᵢ after the fault, in [0, 1] (1: healthy, 0: outage).
    bias : array_like, shape (m,)
        Additive bias Δuᵢ after the fault (thrust units).
    onset : array_like, shape (m,), optional
        Fault onset time per thruster [s] (default 0: from the start).
    ramp : array_like, shape (m,), optional
        Duration of the linear build-up per thruster [s] (0: abrupt step).
    """

    effectiveness: ArrayLike
    bias: ArrayLike
    onset: ArrayLike = 0.0
    ramp: ArrayLike = 0.0

    def __post_init__(self):
        lam = np.asarray(self.effectiveness, dtype=float)
        if lam.ndim != 1 or lam.size < 1:
            raise ValueError(f"effectiveness must be a vector of m values; got shape {lam.shape}")
        m = lam.size
        if np.any((lam < 0) | (lam > 1)) or not np.all(np.isfinite(lam)):
            raise ValueError(f"effectiveness must lie in [0, 1] (1 healthy, 0 outage); got {lam}")
        object.__setattr__(self, "effectiveness", lam)
        object.__setattr__(self, "bias", as_vector(self.bias, m, "bias"))
        object.__setattr__(self, "onset", as_vector(self.onset, m, "onset", nonnegative=True))
        object.__setattr__(self, "ramp", as_vector(self.ramp, m, "ramp", nonnegative=True))

    @property
    def n_thrusters(self) -> int:
        """Number of thrusters m."""
        return self.effectiveness.size

    @classmethod
    def healthy(cls, m: int = 4) -> ActuatorFault:
        """No fault on any of ``m`` thrusters."""
        return cls(np.ones(m), np.zeros(m))

    def with_outage(self, thruster: int, *, onset: float = 0.0) -> ActuatorFault:
        """A copy with thruster ``thruster`` completely lost (λ = 0, no bias) from ``onset``.

        Parameters
        ----------
        thruster : int
            Index of the thruster (0-based).
        onset : float, optional
            Time of the outage [s].
        """
        if not 0 <= thruster < self.n_thrusters:
            raise ValueError(f"thruster must be in 0..{self.n_thrusters - 1}; got {thruster}")
        lam, bias = self.effectiveness.copy(), self.bias.copy()
        on, rp = self.onset.copy(), self.ramp.copy()
        lam[thruster], bias[thruster], on[thruster], rp[thruster] = 0.0, 0.0, onset, 0.0
        return replace(self, effectiveness=lam, bias=bias, onset=on, ramp=rp)

    def params(self, prefix: str) -> dict:
        """Parameter dict for the fault block, keys ``prefix + '.' + name``."""
        return {
            f"{prefix}.effectiveness": self.effectiveness,
            f"{prefix}.bias": self.bias,
            f"{prefix}.onset": self.onset,
            f"{prefix}.ramp": self.ramp,
        }


def fault_fraction(t: float, onset: np.ndarray, ramp: np.ndarray) -> np.ndarray:
    """How far each fault has developed at time ``t``: 0 before onset, 1 once complete.

    Parameters
    ----------
    t : float
        Time [s].
    onset, ramp : ndarray
        Onset times and build-up durations [s] (shape (m,) or (m, B)).
    """
    onset, ramp = np.asarray(onset), np.asarray(ramp)
    onset, ramp = column(onset, ramp), column(ramp, onset)
    growing = ramp > 0
    # Dividing by 1 where ramp = 0 keeps the arithmetic finite without an errstate context.
    progress = np.where(growing, (t - onset) / np.where(growing, ramp, 1.0), 1.0)
    return np.where(t >= onset, np.minimum(np.maximum(progress, 0.0), 1.0), 0.0)


def _developed(final, healthy: float, frac) -> np.ndarray:
    """A fault value part-way from its healthy value to ``final`` (``frac`` in [0, 1])."""
    final = np.asarray(final)
    # Either may carry the batch axis (a batch of fault magnitudes, or of onset times).
    return healthy + (column(final, frac) - healthy) * column(frac, final)


def effectiveness_at(t: float, effectiveness, onset, ramp) -> np.ndarray:
    """Effectiveness Λ(t) (diagonal) at time ``t``; see :class:`ActuatorFault`."""
    return _developed(effectiveness, 1.0, fault_fraction(t, onset, ramp))


def bias_at(t: float, bias, onset, ramp) -> np.ndarray:
    """Additive bias Δu(t) at time ``t``; see :class:`ActuatorFault`."""
    return _developed(bias, 0.0, fault_fraction(t, onset, ramp))


def fault_state(t: float, effectiveness, bias, onset, ramp) -> tuple[np.ndarray, np.ndarray]:
    """(Λ(t), Δu(t)) at time ``t``, the fault's progress computed once for both.

    Parameters
    ----------
    t : float
        Time [s].
    effectiveness, bias : ndarray
        Final effectiveness and bias, shape (m,) or (m, B).
    onset, ramp : ndarray
        Onset times and build-up durations [s].
    """
    frac = fault_fraction(t, onset, ramp)
    return _developed(effectiveness, 1.0, frac), _developed(bias, 0.0, frac)


def delivered_thrust(
    u: np.ndarray, effectiveness: np.ndarray, bias: np.ndarray, limit: np.ndarray | float = np.inf
) -> np.ndarray:
    """u_a = Λ sat(u) + Δu for commanded thrust ``u`` (m,) or (m, B).

    Parameters
    ----------
    u : ndarray
        Commanded thrust.
    effectiveness, bias : ndarray
        Λ and Δu at the current time, shape (m,) or (m, B).
    limit : float or ndarray, optional
        Thrust magnitude limit per thruster (sat clips u to [−limit, limit]); ``inf`` (the
        paper's assumption) leaves u unchanged.
    """
    limit = column(np.asarray(limit, dtype=float), u)
    return column(effectiveness, u) * np.clip(u, -limit, limit) + column(bias, u)


def lumped_disturbance(J: np.ndarray, u: np.ndarray, ua: np.ndarray, d: np.ndarray) -> np.ndarray:
    """d_l = J (u_a − u) + d, the disturbance the observers must estimate.

    Without saturation u_a − u = Δu + (Λ − I)u, so this is the spec's
    d_l = J Δu + J (Λ − I) u + d; with it, the clipped thrust joins the lumped disturbance.

    Parameters
    ----------
    J : ndarray, shape (3, m)
        True thruster matrix.
    u : ndarray, shape (m,) or (m, B)
        Commanded thrust.
    ua : ndarray, shape (m,) or (m, B)
        Delivered thrust.
    d : ndarray, shape (3,) or (3, B)
        External disturbance.
    """
    return J @ (ua - u) + d


def actuator_fault(
    fault: ActuatorFault | None = None,
    *,
    J: ArrayLike | None = None,
    limit: ArrayLike = np.inf,
    timebase: str = "continuous",
    h: float | None = None,
    name: str = "fault",
) -> ct.NonlinearIOSystem:
    """The actuator fault as a static block.

    Parameters
    ----------
    fault : ActuatorFault, optional
        The fault schedule (healthy thrusters if omitted).
    J : array_like, shape (3, m), optional
        The true thruster matrix, used for the lumped disturbance output (the default J).
    limit : float or array_like, shape (m,), optional
        Thrust magnitude limit per thruster, > 0 (``inf``: no saturation, the paper's
        assumption).  The saturated thrust is part of d_l.
    timebase : {'continuous', 'sampled'}
        Timebase of the block.
    h : float, optional
        Sample time [s] for ``'sampled'``.
    name : str, optional
        Block name; parameter keys ``name + '.effectiveness'``, ``'.bias'``, ``'.onset'``,
        ``'.ramp'``, ``'.limit'``, ``'.J'``.

    Returns
    -------
    NonlinearIOSystem
        Inputs ``u[0..m-1]`` (commanded), ``d[0..2]``; outputs ``ua[0..m-1]`` (delivered),
        ``d_l[0..2]`` (lumped disturbance).
    """
    J = validate_thruster_matrix(DEFAULT_THRUSTER_MATRIX if J is None else J)
    m = J.shape[1]
    fault = ActuatorFault.healthy(m) if fault is None else fault
    if fault.n_thrusters != m:
        raise ValueError(
            f"the fault describes {fault.n_thrusters} thrusters but J has {m} "
            "columns; give one effectiveness and bias per thruster"
        )
    limit = np.broadcast_to(np.asarray(limit, dtype=float), (m,)).copy()
    if np.any(np.isnan(limit)) or np.any(limit <= 0):
        raise ValueError(f"limit must be > 0 per thruster (inf for none); got {limit}")
    keys = [f"{name}.{key}" for key in ("effectiveness", "bias", "onset", "ramp", "limit", "J")]

    def out(t, x, inp, params):
        lam_f, bias_f, onset, ramp, lim, J_true = (params[key] for key in keys)
        u, d = inp[:m], inp[m : m + 3]
        lam, bias = fault_state(t, lam_f, bias_f, onset, ramp)
        ua = delivered_thrust(u, lam, bias, lim)
        return np.concatenate([ua, lumped_disturbance(J_true, u, ua, d)])

    return ct.nlsys(
        None,
        out,
        inputs=signal_names("u", m) + signal_names("d", 3),
        outputs=signal_names("ua", m) + signal_names("d_l", 3),
        name=name,
        params={**fault.params(name), f"{name}.limit": limit, f"{name}.J": J},
        dt=timebase_dt(timebase, h),
    )
