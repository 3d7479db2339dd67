"""Actuator faults u → u_a per thruster (equations: :doc:`/model`, *Actuator faults*).

Per thruster i, with onset time t_on,i and the fault's progress

    ρᵢ(t) = 0 for t < t_on,i;   min(1, (t − t_on,i)/τᵢ) if τᵢ > 0 (incipient);   1 if τᵢ = 0,

the kinds below combine freely on each thruster:

- **loss of effectiveness** λᵢ ∈ [0, 1] (1 healthy, 0 outage):  Λᵢ(t) = 1 + (λᵢ − 1) ρᵢ(t) aᵢ(t);
- **bias** bᵢ and **drift** rᵢ (a bias growing at rᵢ thrust units per second after onset):
  Δuᵢ(t) = [bᵢ ρᵢ(t) + rᵢ max(t − t_on,i, 0)] aᵢ(t);
- **intermittent** (window Wᵢ > 0, duty fraction Dᵢ ∈ [0, 1], integer seed sᵢ): after onset,
  time is cut into windows k = ⌊(t − t_on,i)/Wᵢ⌋ and the fault is present in window k iff
  H(sᵢ, k) < Dᵢ, with H a fixed integer hash onto [0, 1) (:func:`window_draw`); a pure function
  of (seed, window), so the pattern is reproducible and needs no state.  aᵢ(t) = 1 in a
  present window (and always when Wᵢ = 0), 0 otherwise;
- **thrust limit** Lᵢ > 0 (``fault.thrust_limit``; +inf, the default, is no limit and gives
  today's unsaturated thrust bit for bit): sat(v) clips v to [−Lᵢ, Lᵢ].  The command is
  clipped (a thruster cannot be driven beyond its maximum) and so is what it delivers (a
  biased or drifting thruster still cannot exceed its maximum), so that abs(u_a,i) ≤ Lᵢ always:

    u_a,i(t) = sat(Λᵢ(t) sat(uᵢ(t)) + Δuᵢ(t));

- **stuck / lock-in-place** (flag ``stuck``ᵢ = 1): the delivered thrust freezes at its value
  at the first sample tₖ* ≥ t_on,i:  u_a,i(tₖ) = u_a,i(tₖ*) for every k ≥ k*.  This needs a
  state holding that value, so it exists in the sampled timebase only (exact there, with
  ``lock_in_place=True``, the default when the schedule has a stuck thruster); a block
  without those states (and any continuous one) refuses ``stuck`` = 1 with a ValueError when
  its parameters are packed, before any run.

The plant sees χ̇₂ = f + J u + d_l with the lumped disturbance the observers estimate,

    d_l = J (u_a − u) + d        (= J Δu + J (Λ − I) u + d without saturation),

J the true thruster matrix ``plant.J``.  Parameter keys: ``fault.effectiveness``,
``fault.bias``, ``fault.onset``, ``fault.ramp``, ``fault.drift``, ``fault.stuck``,
``fault.intermittent_window``, ``fault.intermittent_duty``, ``fault.intermittent_seed``,
``fault.thrust_limit`` (the block's name as prefix, one value per thruster), so a campaign
can disperse any of them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_vector, timebase_dt
from ..kernels import OK, Kernel, LayoutTemplate, Param, inline_kernel, kernel, kernel_system
from ..signals import signal_names
from .plant import DEFAULT_THRUSTER_MATRIX, validate_thruster_matrix

__all__ = [
    "ActuatorFault",
    "FAULT_FIELDS",
    "fault_fraction_value",
    "window_draw",
    "actuator_fault",
    "delivered_effectiveness",
    "effectiveness_grid",
]

#: Per-thruster fields of :class:`ActuatorFault`, in parameter-vector order.
FAULT_FIELDS = (
    "effectiveness",
    "bias",
    "onset",
    "ramp",
    "drift",
    "stuck",
    "intermittent_window",
    "intermittent_duty",
    "intermittent_seed",
)


def _check_effectiveness(value, key):
    lam = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(lam)) or np.any((lam < 0) | (lam > 1)):
        raise ValueError(f"{key} must lie in [0, 1] (1 healthy, 0 outage); got {value!r}")
    return lam


def _check_finite(value, key):
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{key} must be finite; got {value!r}")
    return arr


def _check_nonnegative(value, key):
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"{key} must be finite and >= 0 per thruster; got {value!r}")
    return arr


def _check_flag(value, key):
    arr = np.asarray(value, dtype=float)
    if not np.all((arr == 0) | (arr == 1)):
        raise ValueError(f"{key} must be 0 or 1 (False/True) per thruster; got {value!r}")
    return arr


def _check_no_stuck_continuous(value, key):
    arr = _check_flag(value, key)
    if np.any(arr):
        raise ValueError(
            f"{key}: lock-in-place holds the thrust sampled at onset, which needs the sampled "
            "timebase (a state holding that value); build the fault block with "
            "timebase='sampled', or leave stuck = 0 in continuous time"
        )
    return arr


def _check_no_stuck_stateless(value, key):
    arr = _check_flag(value, key)
    if np.any(arr):
        raise ValueError(
            f"{key}: this fault block was built without lock-in-place states; build it with "
            "actuator_fault(..., lock_in_place=True) (sampled) to give stuck = 1"
        )
    return arr


def _check_duty(value, key):
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)) or np.any((arr < 0) | (arr > 1)):
        raise ValueError(
            f"{key} is the fraction of windows with the fault: in [0, 1]; got {value!r}"
        )
    return arr


def _check_seed(value, key):
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)) or np.any(arr < 0) or np.any(arr != np.round(arr)):
        raise ValueError(f"{key} must be integers >= 0 per thruster; got {value!r}")
    if np.any(arr >= 2.0**53):
        raise ValueError(f"{key} must be < 2**53 (exact in float64); got {value!r}")
    return arr


def _check_J(value, key):
    return validate_thruster_matrix(value, name=key)


def _check_limit(value, key):
    arr = np.asarray(value, dtype=float)
    if np.any(np.isnan(arr)) or np.any(arr <= 0):
        raise ValueError(f"{key} must be > 0 per thruster (inf for none); got {value!r}")
    return arr


_CHECKS = dict(
    effectiveness=_check_effectiveness,
    bias=_check_finite,
    onset=_check_nonnegative,
    ramp=_check_nonnegative,
    drift=_check_finite,
    stuck=_check_flag,
    intermittent_window=_check_nonnegative,
    intermittent_duty=_check_duty,
    intermittent_seed=_check_seed,
)


@dataclass(frozen=True)
class ActuatorFault:
    """A fault schedule for m thrusters (see the module for the equations).

    Parameters
    ----------
    effectiveness : array_like, shape (m,)
        Effectiveness λᵢ after the fault, in [0, 1] (1: healthy, 0: outage).
    bias : array_like, shape (m,)
        Additive bias bᵢ after the fault (thrust units).
    onset : array_like, shape (m,), optional
        Fault onset time per thruster [s] (default 0: from the start).
    ramp : array_like, shape (m,), optional
        Duration of the linear build-up of λ and b per thruster [s] (0: abrupt step).
    drift : array_like, shape (m,), optional
        Rate rᵢ of a bias growing after onset [thrust units/s] (0: none).
    stuck : array_like of bool, shape (m,), optional
        Lock-in-place: the delivered thrust frozen at its value at onset (sampled only).
    intermittent_window : array_like, shape (m,), optional
        Window length Wᵢ [s] of an intermittent fault (0: the fault is permanent).
    intermittent_duty : array_like, shape (m,), optional
        Fraction Dᵢ of windows in which the intermittent fault is present, in [0, 1].
    intermittent_seed : array_like of int, shape (m,), optional
        Seed of each thruster's on/off pattern.
    """

    effectiveness: ArrayLike
    bias: ArrayLike
    onset: ArrayLike = 0.0
    ramp: ArrayLike = 0.0
    drift: ArrayLike = 0.0
    stuck: ArrayLike = False
    intermittent_window: ArrayLike = 0.0
    intermittent_duty: ArrayLike = 1.0
    intermittent_seed: ArrayLike = 0

    def __post_init__(self):
        lam = np.asarray(self.effectiveness, dtype=float)
        if lam.ndim != 1 or lam.size < 1:
            raise ValueError(f"effectiveness must be a vector of m values; got shape {lam.shape}")
        m = lam.size
        for key in FAULT_FIELDS:
            val = as_vector(np.asarray(getattr(self, key), dtype=float), m, key)
            object.__setattr__(self, key, _CHECKS[key](val, key).astype(float))

    @property
    def n_thrusters(self) -> int:
        """Number of thrusters m."""
        return self.effectiveness.size

    @classmethod
    def healthy(cls, m: int = 4) -> ActuatorFault:
        """No fault on any of ``m`` thrusters.

        Parameters
        ----------
        m : int, optional
            Number of thrusters.
        """
        return cls(np.ones(m), np.zeros(m))

    def _thruster(self, thruster: int) -> int:
        if not 0 <= thruster < self.n_thrusters:
            raise ValueError(f"thruster must be in 0..{self.n_thrusters - 1}; got {thruster}")
        return thruster

    def _set(self, thruster: int, **values) -> ActuatorFault:
        i = self._thruster(thruster)
        changes = {}
        for key, val in values.items():
            arr = getattr(self, key).copy()
            arr[i] = val
            changes[key] = arr
        return replace(self, **changes)

    def with_outage(self, thruster: int, *, onset: float = 0.0) -> ActuatorFault:
        """A copy with thruster ``thruster`` completely lost (λ = 0, no bias) from ``onset``.

        Parameters
        ----------
        thruster : int
            Index of the thruster (0-based).
        onset : float, optional
            Time of the outage [s].
        """
        return self._set(thruster, effectiveness=0.0, bias=0.0, onset=onset, ramp=0.0, drift=0.0)

    def with_stuck(self, thruster: int, *, onset: float = 0.0) -> ActuatorFault:
        """A copy with thruster ``thruster`` locked in place from ``onset``.

        Parameters
        ----------
        thruster : int
            Index of the thruster (0-based).
        onset : float, optional
            Time the thrust freezes [s].
        """
        return self._set(thruster, stuck=1.0, onset=onset)

    def params(self, prefix: str) -> dict:
        """Parameter dict for the fault block, keys ``prefix + '.' + field``.

        Parameters
        ----------
        prefix : str
            The block's name.
        """
        return {f"{prefix}.{key}": getattr(self, key) for key in FAULT_FIELDS}


# --- the equations, once (compiled) ----------------------------------------------------------

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)


@inline_kernel
def window_draw(seed, window):
    """H(seed, k) in [0, 1): the draw deciding whether an intermittent fault is present.

    SplitMix64's finaliser of ``seed·φ64 + (k + 1)·M1`` (mod 2⁶⁴), top 53 bits scaled to
    [0, 1); φ64 = 0x9E3779B97F4A7C15, M1 = 0xBF58476D1CE4E5B9, M2 = 0x94D049BB133111EB.

    Parameters
    ----------
    seed : int
        Thruster's seed, >= 0.
    window : int
        Window index k, >= 0.
    """
    z = np.uint64(seed) * _GOLDEN + np.uint64(window + 1) * _MIX1
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    z = z ^ (z >> _S31)
    return float(z >> _S11) * (1.0 / 9007199254740992.0)


@inline_kernel
def fault_fraction_value(t, onset, ramp):
    """ρ(t): 0 before onset, the linear build-up over ``ramp`` seconds, then 1.

    Parameters
    ----------
    t : float
        Time [s].
    onset, ramp : float
        Onset time and build-up duration [s].
    """
    if t < onset:
        return 0.0
    if ramp > 0:
        return min(max((t - onset) / ramp, 0.0), 1.0)
    return 1.0


#: The fault block's parameter layout: the FAULT_FIELDS (m each, in order), thrust_limit (m), the
#: true plant's J (3 × m, another block's key); every entry starts at a multiple of m, read
#: by the kernels from here.
FAULT_PARAMS = LayoutTemplate(
    [Param(key, ("m",), check=_CHECKS[key]) for key in FAULT_FIELDS]
    + [
        Param("thrust_limit", ("m",), check=_check_limit),
        Param("plant.J", (3, "m"), check=_check_J),
    ]
)


def _stride(key):
    const, per_m = FAULT_PARAMS.linear_offset(key, "m")
    assert const == 0  # every entry is sized by m: it starts at per_m * m
    return per_m


_F_LAM, _F_BIAS, _F_ON, _F_RAMP, _F_DRIFT, _F_STUCK, _F_WIN, _F_DUTY, _F_SEED, _F_LIMIT, _F_J = (
    _stride(k) for k in (*FAULT_FIELDS, "thrust_limit", "plant.J")
)


@inline_kernel
def _effectiveness_bias(t, i, p, m):
    """(Λᵢ(t), Δuᵢ(t)) of thruster i (lock-in-place aside)."""
    onset = p[_F_ON * m + i]
    rho = fault_fraction_value(t, onset, p[_F_RAMP * m + i])
    present = 1.0
    window = p[_F_WIN * m + i]
    if window > 0 and t >= onset:
        k = int(math.floor((t - onset) / window))
        if window_draw(int(p[_F_SEED * m + i]), k) >= p[_F_DUTY * m + i]:
            present = 0.0
    lam = 1.0 + (p[_F_LAM * m + i] - 1.0) * rho * present
    bias = (p[_F_BIAS * m + i] * rho + p[_F_DRIFT * m + i] * max(t - onset, 0.0)) * present
    return lam, bias


@inline_kernel
def _unstuck_thrust(t, i, ui, p, m):
    """sat(Λᵢ(t) sat(uᵢ) + Δuᵢ(t)) for thruster i."""
    lam, bias = _effectiveness_bias(t, i, p, m)
    limit = p[_F_LIMIT * m + i]
    return min(max(lam * min(max(ui, -limit), limit) + bias, -limit), limit)


@inline_kernel
def _fault_outputs(t, x, u, p, y, stateful):
    m = u.size - 3
    jt = _F_J * m
    for i in range(m):
        if stateful and x[m + i] != 0.0:  # locked: the thrust held since onset
            y[i] = x[i]
        else:
            y[i] = _unstuck_thrust(t, i, u[i], p, m)
    for r in range(3):
        acc = 0.0
        for j in range(m):
            acc += p[jt + r * m + j] * (y[j] - u[j])
        y[m + r] = acc + u[m + r]


@kernel
def effectiveness_grid(times, p, m, out):
    """out[k, i] = the effectiveness thruster i delivers at times[k]: Λᵢ(tₖ), 0 once stuck.

    A stuck thruster no longer answers its command, so from its onset its effectiveness is
    0 (its frozen thrust acts as a bias).  ``p`` is the fault block's parameter vector (its
    :data:`FAULT_FIELDS` part is read).
    """
    for k in range(times.size):
        t = times[k]
        for i in range(m):
            lam, bias = _effectiveness_bias(t, i, p, m)
            if p[_F_STUCK * m + i] != 0.0 and t >= p[_F_ON * m + i]:
                lam = 0.0
            out[k, i] = lam


def delivered_effectiveness(
    times: ArrayLike, values: Mapping, *, prefix: str = "fault"
) -> np.ndarray:
    """The effectiveness each thruster delivers over time, Λ_eff(t), shape (nt, m).

    Λ_eff,i(t) = Λᵢ(t) of the module's equations (onset, build-up, intermittent windows
    included), and 0 from the onset of a stuck thruster (its thrust no longer follows the
    command).  The same compiled equations as the fault block.

    Parameters
    ----------
    times : array_like, shape (nt,)
        Times [s].
    values : mapping
        Parameter values with the fault block's keys (``prefix + '.effectiveness'``, ...;
        a missing field takes its healthy default).
    prefix : str, optional
        The fault block's name.
    """
    times = np.ascontiguousarray(np.atleast_1d(np.asarray(times, dtype=float)))
    key = f"{prefix}.effectiveness"
    if key not in values:
        raise ValueError(f"no {key!r} among the parameters; is {prefix!r} the fault block?")
    m = np.size(values[key])
    healthy = ActuatorFault.healthy(m)
    parts = []
    for field_name in FAULT_FIELDS:
        raw = values.get(f"{prefix}.{field_name}", getattr(healthy, field_name))
        arr = np.broadcast_to(np.asarray(raw, dtype=float), (m,))
        parts.append(_CHECKS[field_name](arr, f"{prefix}.{field_name}"))
    p = np.concatenate(parts + [np.full(m, np.inf)])
    out = np.empty((times.size, m))
    effectiveness_grid(times, p, m, out)
    return out


@kernel
def fault_output(t, x, u, p, y, info):
    """Fault kernel: y = (u_a, d_l) from u = (u, d); x = (held u_a, locked flags) if sampled."""
    _fault_outputs(t, x, u, p, y, x.size > 0)
    return OK


@kernel
def fault_update(t, x, u, p, xn, info):
    """Lock-in-place states: latch each stuck thruster's delivered thrust at its onset sample."""
    m = u.size - 3
    for i in range(m):
        if x[m + i] != 0.0:
            xn[i] = x[i]
            xn[m + i] = 1.0
        elif p[_F_STUCK * m + i] != 0.0 and t >= p[_F_ON * m + i]:
            xn[i] = _unstuck_thrust(t, i, u[i], p, m)
            xn[m + i] = 1.0
        else:
            xn[i] = 0.0
            xn[m + i] = 0.0
    return OK


def actuator_fault(
    fault: ActuatorFault | None = None,
    *,
    J: ArrayLike | None = None,
    limit: ArrayLike = np.inf,
    timebase: str = "sampled",
    h: float | None = 1e-3,
    lock_in_place: bool | None = None,
    name: str = "fault",
) -> ct.NonlinearIOSystem:
    """The actuator fault as a block.

    Parameters
    ----------
    fault : ActuatorFault, optional
        The fault schedule (healthy thrusters if omitted).
    J : array_like, shape (3, m), optional
        The true thruster matrix for d_l when the block is used alone (the paper's J); in a
        diagram the plant block's ``plant.J`` is read.
    limit : float or array_like, shape (m,), optional
        Thrust magnitude limit per thruster, > 0 (``inf``: no saturation, the paper's
        assumption); parameter ``name + '.thrust_limit'``.  The delivered thrust never
        exceeds it in magnitude; the saturated thrust is part of d_l.
    timebase : {'sampled', 'continuous'}
        Timebase of the block.
    h : float, optional
        Sample time [s] for ``'sampled'``.
    lock_in_place : bool, optional
        Give the block the 2m states lock-in-place needs (each thruster's held thrust and
        locked flag; sampled timebase only).  Default: whether ``fault`` has a stuck
        thruster.  Without them the block is static and ``fault.stuck`` must stay 0 (a
        campaign dispersing it builds the block with ``lock_in_place=True``).
    name : str, optional
        Block name, the prefix of the keys of :data:`FAULT_FIELDS` and ``'.thrust_limit'``.

    Returns
    -------
    KernelBlock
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
    _check_limit(limit, "limit")
    dt = timebase_dt(timebase, h)
    if lock_in_place is None:
        lock_in_place = bool(np.any(fault.stuck)) and dt != 0
    if lock_in_place and dt == 0:
        _check_no_stuck_continuous(np.ones(1), "lock_in_place")
    stateful = bool(lock_in_place)
    checks = {}
    if not stateful:
        checks["stuck"] = _check_no_stuck_stateless if dt else _check_no_stuck_continuous
    layout = FAULT_PARAMS.build(name, sizes={"m": m}, checks=checks, defaults={"plant.J": J})
    params = {**fault.params(name), f"{name}.thrust_limit": limit}
    nx = 2 * m if stateful else 0
    # u_a,i reads u_i only; d_l reads every command and d.
    feedthrough = np.zeros((m + 3, m + 3), bool)
    feedthrough[:m, :m] = np.eye(m, dtype=bool)
    feedthrough[m:, :] = True
    kern = Kernel(name, nx, m + 3, m + 3, layout, fault_output,
                  update=fault_update if stateful else None, feedthrough=feedthrough)  # fmt: skip
    states = (
        [f"ua_held[{i}]" for i in range(m)] + [f"locked[{i}]" for i in range(m)]
        if stateful
        else None
    )
    return kernel_system(
        kern,
        inputs=signal_names("u", m) + signal_names("d", 3),
        outputs=signal_names("ua", m) + signal_names("d_l", 3),
        states=states,
        params=params,
        dt=dt,
    )
