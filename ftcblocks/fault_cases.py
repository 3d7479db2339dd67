"""Fault cases for diagnosis campaigns: one fault type on a set of thrusters, by number.

A campaign disperses scalars; a fault library campaign needs "a loss on thrusters 1 and 3
at severity s from time t₀".  :func:`fault_case` is the library's actuator fault
(:mod:`ftcblocks.blocks.faults`, the same compiled equations) whose per-thruster schedule is made,
at every step, from five numbers a campaign can grid or draw:

- ``fault.case_kind``: 0 none, 1 loss, 2 bias, 3 stuck, 4 drift, 5 intermittent
  (:data:`FAULT_KINDS`);
- ``fault.case_thrusters``: the faulty thrusters as a bit mask (thruster i ↔ 2ⁱ; 1..2ᵐ−1);
- ``fault.case_severity``: loss and intermittent: the effectiveness λ after the fault;
  bias: the bias; drift: its rate [thrust units/s]; stuck: unused (the thrust freezes);
- ``fault.case_onset`` [s]; for intermittent faults ``fault.case_window`` [s],
  ``fault.case_duty`` and ``fault.case_seed`` (see :class:`~ftcblocks.blocks.faults.ActuatorFault`).

:func:`fdi_study_loop` is the loop such campaigns run: the paper's loop with the diagnosis
(passive, or reconfiguring), this fault block and seeded rate-gyro noise on χ₂.
"""

from __future__ import annotations

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from ._validation import timebase_dt
from .blocks.diagnosis import DiagnosisSettings
from .blocks.faults import _fault_outputs, fault_update
from .blocks.plant import DEFAULT_THRUSTER_MATRIX, validate_thruster_matrix
from .kernels import OK, Kernel, Param, ParamLayout, inline_kernel, kernel, kernel_system
from .signals import signal_names

__all__ = ["FAULT_KINDS", "fault_case", "case_schedule", "thruster_set", "fdi_study_loop"]

#: Fault kinds by code (``fault.case_kind``).
FAULT_KINDS = ("none", "loss", "bias", "stuck", "drift", "intermittent")

_KEYS = ("kind", "thrusters", "severity", "onset", "window", "duty", "seed")


def thruster_set(mask: float) -> tuple[int, ...]:
    """The 0-based thruster indices of a bit mask (``5`` → ``(0, 2)``).

    Parameters
    ----------
    mask : float
        Whole number >= 0.
    """
    mask = int(round(float(mask)))
    return tuple(i for i in range(64) if mask >> i & 1)


def _check_kind(value, key):
    v = float(np.asarray(value, float).reshape(-1)[0])
    if v not in range(len(FAULT_KINDS)):
        codes = ", ".join(f"{i} {k}" for i, k in enumerate(FAULT_KINDS))
        raise ValueError(f"{key} must be a fault kind code ({codes}); got {value!r}")
    return v


def _mask_check(m):
    def check(value, key):
        v = float(np.asarray(value, float).reshape(-1)[0])
        if v != round(v) or not 0 <= v < 2**m:
            raise ValueError(
                f"{key} must be a thruster bit mask, a whole number in [0, {2**m - 1}] "
                f"(thruster i is bit 2**i); got {value!r}"
            )
        return v

    return check


def _finite(value, key):
    v = float(np.asarray(value, float).reshape(-1)[0])
    if not np.isfinite(v):
        raise ValueError(f"{key} must be finite; got {value!r}")
    return v


def _nonneg(value, key):
    v = _finite(value, key)
    if v < 0:
        raise ValueError(f"{key} must be >= 0; got {value!r}")
    return v


def _duty(value, key):
    v = _finite(value, key)
    if not 0 <= v <= 1:
        raise ValueError(f"{key} is a fraction of windows: in [0, 1]; got {value!r}")
    return v


def _seed(value, key):
    v = _nonneg(value, key)
    if v != round(v) or v >= 2.0**53:
        raise ValueError(f"{key} must be a whole number in [0, 2**53); got {value!r}")
    return v


def _check_J(value, key):
    return validate_thruster_matrix(value, name=key)


_CHECKS = dict(severity=_finite, onset=_nonneg, window=_nonneg, duty=_duty, seed=_seed)

# Case parameters first (7), then the thrust limit (m), then plant.J (3m).
_NC = len(_KEYS)


@inline_kernel
def _schedule(p, m, out):
    """The fault library's parameter vector (FAULT_FIELDS, limit, J) of the case in p."""
    kind, mask, sev = int(p[0]), int(p[1]), p[2]
    for i in range(m):
        on = (mask >> i) & 1 == 1 and kind != 0
        out[0 * m + i] = sev if on and (kind == 1 or kind == 5) else 1.0
        out[1 * m + i] = sev if on and kind == 2 else 0.0
        out[2 * m + i] = p[3]
        out[3 * m + i] = 0.0
        out[4 * m + i] = sev if on and kind == 4 else 0.0
        out[5 * m + i] = 1.0 if on and kind == 3 else 0.0
        out[6 * m + i] = p[4] if on and kind == 5 else 0.0
        out[7 * m + i] = p[5] if on and kind == 5 else 1.0
        out[8 * m + i] = p[6] + i
        out[9 * m + i] = p[_NC + i]
    for k in range(3 * m):
        out[10 * m + k] = p[_NC + m + k]


@kernel
def case_output(t, x, u, p, y, info):
    """Fault-case kernel: the fault library's outputs (u_a, d_l) for the case's schedule."""
    m = u.size - 3
    pf = np.empty(13 * m)
    _schedule(p, m, pf)
    _fault_outputs(t, x, u, pf, y, True)
    return OK


@kernel
def case_update(t, x, u, p, xn, info):
    """Fault-case kernel: the library's lock-in-place states."""
    m = u.size - 3
    pf = np.empty(13 * m)
    _schedule(p, m, pf)
    return fault_update(t, x, u, pf, xn, info)


def case_schedule(params: dict, m: int = 4, name: str = "fault") -> dict:
    """The per-thruster schedule (ActuatorFault fields) of a case's parameters.

    Parameters
    ----------
    params : dict
        Holds ``name + '.case_kind'`` etc.
    m : int, optional
        Number of thrusters.
    name : str, optional
        Block name.
    """
    p = np.concatenate([[float(np.asarray(params[f"{name}.case_{k}"]).reshape(-1)[0])
                         for k in _KEYS], np.full(m, np.inf), np.zeros(3 * m)])  # fmt: skip
    out = np.empty(13 * m)
    _schedule(p, m, out)
    fields = ("effectiveness", "bias", "onset", "ramp", "drift", "stuck",
              "intermittent_window", "intermittent_duty", "intermittent_seed")  # fmt: skip
    return {f: out[i * m : (i + 1) * m].copy() for i, f in enumerate(fields)}


def fault_case(
    kind: str = "none",
    thrusters: tuple[int, ...] = (),
    *,
    severity: float = 0.5,
    onset: float = 0.0,
    window: float = 0.5,
    duty: float = 0.5,
    seed: int = 0,
    J: ArrayLike | None = None,
    h: float = 1e-3,
    name: str = "fault",
) -> ct.NonlinearIOSystem:
    """A fault block whose schedule is one fault kind on a set of thrusters (sampled).

    Parameters
    ----------
    kind : str
        One of :data:`FAULT_KINDS` (the default value of ``fault.case_kind``).
    thrusters : tuple of int
        Faulty thrusters, 0-based (the default ``fault.case_thrusters`` mask).
    severity, onset, window, duty, seed : float
        Defaults of the other case parameters (see the module).
    J : array_like, shape (3, m), optional
        True thruster matrix when used alone (in a loop ``plant.J``).
    h : float, optional
        Sample time [s].
    name : str, optional
        Block name (the parameters' prefix).

    Returns
    -------
    KernelBlock
        The signals of :func:`~ftcblocks.blocks.faults.actuator_fault` (inputs ``u``, ``d``;
        outputs ``ua``, ``d_l``), with its 2m lock-in-place states.
    """
    if kind not in FAULT_KINDS:
        raise ValueError(f"kind must be one of {FAULT_KINDS}; got {kind!r}")
    J = validate_thruster_matrix(DEFAULT_THRUSTER_MATRIX if J is None else J)
    m = J.shape[1]
    if any(int(i) != i or not 0 <= i < m for i in thrusters):
        raise ValueError(f"thrusters must be indices in 0..{m - 1}; got {thrusters!r}")
    mask = float(sum(1 << int(i) for i in set(thrusters)))
    dt = timebase_dt("sampled", h)
    checks = dict(_CHECKS, kind=_check_kind, thrusters=_mask_check(m))
    entries = [Param(f"{name}.case_{k}", (), check=checks[k]) for k in _KEYS]
    entries += [Param(f"{name}.limit", (m,)),
                Param("plant.J", (3, m), check=_check_J, default=J)]  # fmt: skip
    values = dict(kind=float(FAULT_KINDS.index(kind)), thrusters=mask, severity=severity,
                  onset=onset, window=window, duty=duty, seed=seed)  # fmt: skip
    params = {f"{name}.case_{k}": float(v) for k, v in values.items()}
    params[f"{name}.limit"] = np.full(m, np.inf)
    feedthrough = np.zeros((m + 3, m + 3), bool)
    feedthrough[:m, :m] = np.eye(m, dtype=bool)
    feedthrough[m:, :] = True
    kern = Kernel(name, 2 * m, m + 3, m + 3, ParamLayout(entries), case_output,
                  update=case_update, feedthrough=feedthrough)  # fmt: skip
    return kernel_system(
        kern,
        inputs=signal_names("u", m) + signal_names("d", 3),
        outputs=signal_names("ua", m) + signal_names("d_l", 3),
        states=[f"ua_held[{i}]" for i in range(m)] + [f"locked[{i}]" for i in range(m)],
        params=params,
        dt=dt,
    )


def fdi_study_loop(
    scenario: str = "paper",
    *,
    reconfigure: bool = False,
    noise_sigma: float = 5e-4,
    observer: str = "ilo",
    controller: str = "ppb",
    h: float = 1e-3,
    diagnosis: DiagnosisSettings | None = None,
) -> ct.InterconnectedSystem:
    """The loop of a diagnosis campaign: paper loop, :func:`fault_case`, diagnosis, noise.

    Parameters
    ----------
    scenario : str
        Scenario name (its own fault is replaced by the case block).
    reconfigure : bool, optional
        Active (allocator on the alarm) instead of passive.
    noise_sigma : float, optional
        White rate-gyro noise on χ₂ seen by the observer and the controller [rad/s per
        sample] (``noise.sigma``; seed ``noise.seed``); 0 for none.
    observer, controller : str, optional
        Variants of :func:`~ftcblocks.paper.paper_loop`.
    h : float, optional
        Sample time [s].
    diagnosis : DiagnosisSettings, optional
        Tuning of the diagnosis.
    """
    from .blocks.sensors import sensor_noise
    from .paper import paper_loop
    from .scenarios import get_scenario

    sc = get_scenario(scenario)
    loop = paper_loop(
        sc, fault=fault_case(J=sc.plant.J, h=h), observer=observer, controller=controller,
        h=h, fdi=True, reconfigure=reconfigure, diagnosis=diagnosis,
    )  # fmt: skip
    noise = sensor_noise(3, sigma=noise_sigma, seed=0, h=h, signal="chi2")
    return loop.insert(noise, "chi2", to=["observer", "controller"])
