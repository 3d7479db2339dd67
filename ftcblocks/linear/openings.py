"""Loop openings at a named signal of an assembled diagram.

Opening a loop at signal ``s`` rebuilds the interconnection with ``s`` cut: the block that
produces ``s`` keeps driving an output named ``s[i]`` (the *returned* signal), and the cut
destinations read a new input ``s_inj[i]`` (the *injected* signal).  Every other path is
left as it was: opening ``u`` at the fault only (``to='fault'``) keeps the observer reading
the commanded thrust.

Sign convention (negative feedback, as Simulink Control Design):

.. math::

    L = -\\frac{\\partial s}{\\partial s_{inj}}, \\qquad S = (I + L)^{-1}, \\qquad
    T = I - S = L (I + L)^{-1},

so that closing the loop (s_inj = s) gives the closed loop whose poles are those of
``control.feedback(L, I)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import control as ct
import numpy as np

from ..loop import loop_roles
from ..signals import signal_names
from .response import ss_response
from .trim import OperatingPoint, require_smooth

__all__ = [
    "loop_signals",
    "open_loop",
    "rebuild_open",
    "signal_value",
    "loop_transfers",
    "LoopTransfers",
    "INJECTED_SUFFIX",
]

#: Suffix of the injected input's base name: opening ``u`` gives inputs ``u_inj[i]``.
INJECTED_SUFFIX = "_inj"


def _base(label: str) -> str:
    return label.split("[")[0]


def loop_signals(loop: ct.InterconnectedSystem) -> dict[str, dict]:
    """The loop's signals: who produces each and who reads it.

    Parameters
    ----------
    loop : InterconnectedSystem
        A loop from :func:`~ftcblocks.loop.closed_loop` / :func:`~ftcblocks.paper.paper_loop`.

    Returns
    -------
    dict
        Base name → ``{'source': role, 'destinations': [roles], 'size': n}``.
    """
    pairs = loop_roles(loop)
    signals: dict[str, dict] = {}
    for role, sys in pairs:
        for lab in sys.output_labels:
            entry = signals.setdefault(_base(lab), {"source": role, "destinations": [], "size": 0})
            entry["size"] += 1
    for role, sys in pairs:
        for base in dict.fromkeys(_base(lab) for lab in sys.input_labels):
            if base in signals and role not in signals[base]["destinations"]:
                signals[base]["destinations"].append(role)
    return signals


def _openable(signals: dict) -> list[str]:
    return sorted(name for name, entry in signals.items() if entry["destinations"])


def _resolve(loop, signal: str, to) -> tuple[dict, tuple[str, ...]]:
    signals = loop_signals(loop)
    valid = _openable(signals)
    if signal not in valid:
        raise ValueError(
            f"cannot open the loop at {signal!r}: not a signal that a block of "
            f"this loop reads. Valid signal names: {valid}"
        )
    entry = signals[signal]
    dests = entry["destinations"]
    if to is None:
        cut = tuple(dests)
    else:
        cut = (to,) if isinstance(to, str) else tuple(to)
        bad = [role for role in cut if role not in dests]
        if bad or not cut:
            raise ValueError(
                f"signal {signal!r} goes to {dests}; cannot cut it at {bad or cut}."
                f" Give to= one or more of {dests} (or None for all)"
            )
    return entry, cut


def open_loop(
    loop: ct.InterconnectedSystem,
    signal: str,
    *,
    to: str | Sequence[str] | None = None,
) -> ct.InterconnectedSystem:
    """Rebuild the loop with ``signal`` cut.

    Parameters
    ----------
    loop : InterconnectedSystem
        An assembled loop (``loop.ftc`` holds its blocks by role).
    signal : str
        Base name of the signal to open (``'u'``, ``'ua'``, ``'chi2'``, ``'dhat'``...).
    to : str or sequence of str, optional
        Destination roles to cut (default: every block that reads the signal).  E.g.
        ``open_loop(loop, 'u', to='fault')`` breaks the controller → fault path while the
        observer keeps reading the commanded thrust.

    Returns
    -------
    InterconnectedSystem
        Inputs ``<signal>_inj[i]`` (injected), outputs ``<signal>[i]`` (returned); the same
        state vector as ``loop``.  ``.ftc_opening`` records the signal and the cut.

    Raises
    ------
    ValueError
        If ``signal`` is not a signal read by a block (the message lists the valid names) or
        ``to`` names a block that does not read it.
    """
    return rebuild_open(loop, signal, to=to)


def rebuild_open(
    loop: ct.InterconnectedSystem,
    signal: str,
    *,
    to: str | Sequence[str] | None = None,
    replace: dict | None = None,
    extra_inputs: Sequence[str] = (),
    extra_outputs: Sequence[str] = (),
) -> ct.InterconnectedSystem:
    """:func:`open_loop` with blocks replaced and extra external signals.

    Parameters
    ----------
    loop : InterconnectedSystem
        An assembled loop.
    signal : str
        Signal to open.
    to : str or sequence of str, optional
        Destinations to cut (default all).
    replace : dict, optional
        Role → block to use instead of the loop's (same position in the state vector).
    extra_inputs, extra_outputs : sequence of str
        Further external inputs (placed before the injected ones) and outputs (before the
        returned ones), e.g. the open delay channels of :mod:`~ftcblocks.linear.delays`.
    """
    entry, cut = _resolve(loop, signal, to)
    replace = replace or {}
    n = entry["size"]
    names = signal_names(signal, n)
    injected = signal_names(signal + INJECTED_SUFFIX, n)
    rename = dict(zip(names, injected, strict=True))
    syslist = []
    for role, sys in loop_roles(loop):
        sys = replace.get(role, sys)
        if role in cut:
            new = sys.copy(name=sys.name)
            new.update_names(inputs=[rename.get(lab, lab) for lab in sys.input_labels])
            syslist.append(new)
        else:
            syslist.append(sys)
    broken = ct.interconnect(
        syslist,
        inputs=list(extra_inputs) + injected,
        outputs=list(extra_outputs) + names,
        name=f"{loop.name}-open-{signal}",
        dt=loop.dt,
        check_unused=False,
    )
    # The blocks carry their own defaults; values set on the loop (loop.params) must
    # follow it into the opened copy, or a linearization would silently use the defaults.
    broken.params.update({k: v for k, v in loop.params.items() if k in broken.params})
    broken.ftc_opening = {"signal": signal, "to": cut, "source": entry["source"]}
    return broken


def signal_value(loop: ct.InterconnectedSystem, signal: str, x: np.ndarray, t: float) -> np.ndarray:
    """Value of ``signal`` in the closed loop at state ``x`` and time ``t``.

    Parameters
    ----------
    loop : InterconnectedSystem
        An assembled loop.
    signal : str
        Base name of the signal.
    x : ndarray
        State of the loop.
    t : float
        Time [s].
    """
    entry = loop_signals(loop).get(signal)
    if entry is None:
        raise ValueError(f"no signal {signal!r} in this loop")
    probe = ct.interconnect(
        [sys for _, sys in loop_roles(loop)],
        inputs=[],
        outputs=signal_names(signal, entry["size"]),
        dt=loop.dt,
        check_unused=False,
        name=f"{loop.name}-probe",
    )
    return np.asarray(probe.output(t, np.asarray(x, float), np.zeros(0)), dtype=float)


def _named(sys: ct.StateSpace, inputs, outputs, name) -> ct.StateSpace:
    return ct.ss(sys.A, sys.B, sys.C, sys.D, sys.dt, inputs=inputs, outputs=outputs, name=name)


@dataclass
class LoopTransfers:
    """Loop transfer, sensitivity and complementary sensitivity at one loop opening.

    Parameters
    ----------
    L : StateSpace
        L = −∂(returned)/∂(injected), inputs ``<signal>_inj[i]``, outputs ``<signal>[i]``.
    S : StateSpace
        (I + L)⁻¹.
    T : StateSpace
        I − S = L (I + L)⁻¹.
    signal : str
        Opened signal.
    to : tuple of str
        Cut destination roles.
    t : float
        Time at which the loop was linearized [s].
    x : ndarray
        State at which it was linearized.
    injected_value : ndarray
        Value of the signal there (the injected input of the linearization).
    info : dict
        Loop labels (observer, controller, robust, epsilon...).
    """

    L: ct.StateSpace
    S: ct.StateSpace
    T: ct.StateSpace
    signal: str
    to: tuple
    t: float
    x: np.ndarray
    injected_value: np.ndarray
    info: dict = field(default_factory=dict)

    @property
    def channels(self) -> list[str]:
        """Channel labels, ``<signal>[i]``."""
        return list(self.L.output_labels)

    def evaluate(self, omega: np.ndarray) -> np.ndarray:
        """L(jω) (or L(e^{jωh}) for a sampled-data loop), complex (n, n, len(omega)).

        Parameters
        ----------
        omega : ndarray
            Frequencies [rad/s].
        """
        return ss_response(self.L, omega)

    def frd(self, omega: np.ndarray | None = None) -> ct.FrequencyResponseData:
        """L on a frequency grid, as python-control frequency-response data.

        python-control's classical margins (:func:`control.stability_margins`,
        :func:`control.margin`) turn a state-space system into a transfer function and
        solve polynomial equations in ω.  For a loop of this size (tens of states, poles
        up to ~10³ rad/s) the coefficients of those polynomials overflow (a continuous loop
        raises ``LinAlgError: Array must not contain infs or NaNs``) or lose every digit
        (a sampled loop of a hundred states gives margins that are simply wrong).  The
        response itself is well conditioned: this evaluates it from the state space
        (:func:`~ftcblocks.linear.response.ss_response`) and returns it as a smooth
        (interpolating) FRD, which those functions take, channel by channel:
        ``ct.stability_margins(lt.frd()[0, 0])``.  :func:`control.disk_margins` takes
        ``lt.L`` itself.

        Parameters
        ----------
        omega : ndarray, optional
            Frequencies [rad/s] (default: the margins' grid,
            :func:`~ftcblocks.linear.margins.frequency_grid`, or up to 0.999 of Nyquist,
            :func:`~ftcblocks.linear.margins.sampled_frequency_grid`, when sampled).

        Returns
        -------
        FrequencyResponseData
            Inputs and outputs named as ``L``'s; ``dt`` as ``L``'s.
        """
        from .grids import frequency_grid, sampled_frequency_grid

        sampled = self.L.isdtime(strict=True)
        if omega is None:
            omega = sampled_frequency_grid(float(self.L.dt)) if sampled else frequency_grid()
        w = np.asarray(omega, float)
        if w.ndim != 1 or w.size < 2 or not np.all(np.isfinite(w)) or np.any(np.diff(w) <= 0):
            raise ValueError("omega must be an increasing 1-D grid of finite frequencies [rad/s]")
        if sampled and w[-1] >= np.pi / self.L.dt:
            raise ValueError(
                f"omega reaches {w[-1]:.6g} rad/s, past the Nyquist frequency "
                f"pi/h = {np.pi / self.L.dt:.6g} rad/s of this sampled loop"
            )
        return ct.frd(
            ss_response(self.L, w),
            w,
            dt=self.L.dt,
            smooth=True,
            inputs=self.L.input_labels,
            outputs=self.L.output_labels,
            name=self.L.name,
        )

    def closed_loop_poles(self) -> np.ndarray:
        """Poles of ``control.feedback(L, I)`` (the closed loop's, by the sign convention)."""
        n = self.L.ninputs
        return ct.feedback(self.L, np.eye(n)).poles()


def loop_transfers(
    loop: ct.InterconnectedSystem,
    signal: str,
    point: OperatingPoint | np.ndarray,
    *,
    t: float | None = None,
    to: str | Sequence[str] | None = None,
    eps: float = 1e-6,
) -> LoopTransfers:
    """Linearize the loop opened at ``signal``: L, S and T as named StateSpace systems.

    A sampled-data loop gives discrete-time L, S, T (dt = h) by finite differences of its
    update map: the observer's shift registers are states, so the learning delay is exactly
    z⁻ᴺ, and the plant's step integrates with its inputs held (the ZOH).

    Parameters
    ----------
    loop : InterconnectedSystem
        A loop (continuous or sampled) with the boundary-layer robust term.
    signal : str
        Signal to open (see :func:`open_loop`).
    point : OperatingPoint or ndarray
        Where to linearize: a trim point, or a loop state (e.g. from a simulation; then the
        loop is linearized *frozen* at time ``t``, not at an equilibrium).
    t : float, optional
        Time [s]; default ``point.t`` for an OperatingPoint, required for a bare state.
    to : str or sequence of str, optional
        Destinations to cut (default all).
    eps : float, optional
        Finite-difference step of :func:`control.linearize`.

    Returns
    -------
    LoopTransfers
    """
    labels = require_smooth(loop, timebase=None)
    if isinstance(point, OperatingPoint):
        x = point.x
        t = point.t if t is None else t
    else:
        x = np.asarray(point, dtype=float)
        if t is None:
            raise ValueError(
                "give the time t [s] at which to freeze the loop when point is a bare state vector"
            )
    if x.shape != (loop.nstates,):
        raise ValueError(f"the state must have shape ({loop.nstates},); got {x.shape}")
    broken = open_loop(loop, signal, to=to)
    u_inj = signal_value(loop, signal, x, t)
    G = ct.linearize(broken, x, u_inj, t=t, eps=eps)
    inputs, outputs = list(broken.input_labels), list(broken.output_labels)
    n = len(inputs)
    L = _named(-G, inputs, outputs, f"L({signal})")
    eye = ct.ss(np.zeros((0, 0)), np.zeros((0, n)), np.zeros((n, 0)), np.eye(n), dt=G.dt)
    S = _named(ct.feedback(eye, L), inputs, outputs, f"S({signal})")
    T = _named(ct.feedback(L, eye), inputs, outputs, f"T({signal})")
    return LoopTransfers(
        L=L,
        S=S,
        T=T,
        signal=signal,
        to=broken.ftc_opening["to"],
        t=float(t),
        x=x,
        injected_value=u_inj,
        info={**labels, "model": _model(loop, labels)},
    )


def _model(loop, labels: dict) -> str:
    """How the loop's delays are modelled: ``'pade-<n>'`` or ``'sampled h=<h>'``."""
    if getattr(loop, "dt", 0):
        return f"sampled h={loop.dt:g}"
    return f"pade-{labels['pade_order']}" if labels.get("pade_order") else "state-space"
