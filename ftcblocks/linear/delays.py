"""The loop's frequency response with the observer's exact delay e^{−jωTᵢ}.

python-control has no delay element, so the continuous design model replaces e^{−sTᵢ} by
Padé approximants.  Here the delay is kept exact in the frequency domain:

1. :func:`open_delay_observer` is the learning observer with its two delay channels
   *opened*: the delayed signals w = [d̂(t−Tᵢ), χ̃₂(t−Tᵢ)] are inputs, the signals to be
   delayed z = [d̂(t), χ̃₂(t)] are outputs (built from
   :func:`ftcblocks.blocks.observers.learning_law` and
   :func:`~ftcblocks.blocks.observers.observer_rate`, so no equation is rewritten);
2. the loop, opened at the analysis signal as well, is linearized into P with inputs
   (w, s_inj) and outputs (z, s);
3. at each frequency the delay channels are closed, w = Δ(jω) z with
   Δ = e^{−jωTᵢ} I₆ (a lower LFT):

.. math::

    G(j\\omega) = P_{22} + P_{21} \\Delta (I - P_{11} \\Delta)^{-1} P_{12}, \\qquad
    L(j\\omega) = -G(j\\omega).

Replacing Δ by the Padé approximant of order n reproduces, to rounding, the linearization
of the Padé loop (checked in the tests); with the exact Δ it is the exact-delay response.

The operating point must be an equilibrium (a trim point): there the delayed signals equal
their current values.  A Padé approximant has unit DC gain, so the Padé loop's equilibrium
is also the exact-delay loop's.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import control as ct
import numpy as np

from ..blocks.observers import LearningObserverGains, learning_law, observer_rate
from ..blocks.plant import model_params
from ..loop import loop_roles
from ..signals import signal_names
from .openings import rebuild_open, signal_value
from .response import evaluator
from .trim import OperatingPoint, require_smooth

__all__ = [
    "open_delay_observer",
    "DelayResponse",
    "exact_delay_response",
    "pade_response",
    "DELAY_INPUTS",
    "DELAY_OUTPUTS",
]

#: Delayed signals (inputs of the open-delay observer): d̂(t−Tᵢ), χ̃₂(t−Tᵢ).
DELAY_INPUTS = signal_names("dhat_del", 3) + signal_names("xtilde_del", 3)
#: Signals that are delayed (outputs): d̂(t), χ̃₂(t).
DELAY_OUTPUTS = signal_names("dhat", 3) + signal_names("xtilde", 3)


def open_delay_observer(
    params: dict, *, m: int = 4, name: str = "observer"
) -> ct.NonlinearIOSystem:
    """The learning observer with its delay channels opened.

    Parameters
    ----------
    params : dict
        The observer block's parameters, e.g. ``learning_observer(...).params`` (merged with
        the loop's, for the plant's ``plant.*`` keys): the keys of
        :meth:`~ftcblocks.blocks.observers.LearningObserverGains.params` and of the nominal model
        (:func:`~ftcblocks.blocks.plant.model_params`: ``model.*``, falling back to ``plant.*``).
    m : int, optional
        Number of thrusters.
    name : str, optional
        Block name (the parameter prefix).

    Returns
    -------
    NonlinearIOSystem
        Inputs ``chi1``, ``chi2``, ``u[0..m-1]``, ``dhat_del``, ``xtilde_del``; outputs
        ``dhat``, ``chi2hat``, ``xtilde``; states ``chi2hat`` (3).
    """
    # The block's parameter keys as the observer module defines them: its gains, then the
    # nominal model's entries (model.*, each falling back to the true plant's plant.*).
    params = dict(params)
    keys = list(LearningObserverGains().params(name))
    for entry in model_params(m, pseudo_inverse=False):
        if entry.key not in params and entry.fallback in params:
            params[entry.key] = params[entry.fallback]
        keys.append(entry.key)
    key = {k.rsplit(".", 1)[1]: k for k in keys}
    missing = [k for k in keys if k not in params]
    if missing:
        raise ValueError(
            f"observer parameters missing {missing}; pass the learning observer block's params"
        )

    def split(u):
        return (u[0:3], u[3:6], u[6 : 6 + m], u[6 + m : 9 + m], u[9 + m : 12 + m])

    def estimate(x, u, p):
        _, chi2, _, dhat_del, xtilde_del = split(u)
        xtilde = chi2 - x[0:3]
        dhat = learning_law(dhat_del, xtilde, xtilde_del, p[key["l1"]], p[key["l2"]], p[key["l3"]])
        return dhat, xtilde

    def updfcn(t, x, u, p):
        chi1, chi2, ucmd, _, _ = split(u)
        dhat, _ = estimate(x, u, p)
        model = (p[key[k]] for k in ("k", "omega0", "sigma", "J"))
        return observer_rate(chi1, chi2, x[0:3], ucmd, dhat, p[key["q"]], *model)

    def outfcn(t, x, u, p):
        dhat, xtilde = estimate(x, u, p)
        return np.concatenate([dhat, x[0:3], xtilde])

    inputs = signal_names("chi1", 3) + signal_names("chi2", 3) + signal_names("u", m) + DELAY_INPUTS
    outputs = signal_names("dhat", 3) + signal_names("chi2hat", 3) + signal_names("xtilde", 3)
    return ct.nlsys(
        updfcn,
        outfcn,
        inputs=inputs,
        outputs=outputs,
        states=signal_names("chi2hat", 3),
        params=dict(params),
        name=name,
    )


def _lft(Pw: np.ndarray, Dw: np.ndarray, nd: int) -> np.ndarray:
    """Lower LFT per frequency: P22 + P21 Δ (I − P11 Δ)⁻¹ P12, Δ = diag(Dw) (nd × nd)."""
    P = Pw.transpose(2, 0, 1)
    P11, P12, P21, P22 = P[:, :nd, :nd], P[:, :nd, nd:], P[:, nd:, :nd], P[:, nd:, nd:]
    Delta = Dw.T[:, :, None] * np.eye(nd)[None]
    inner = np.linalg.solve(np.eye(nd)[None] - P11 @ Delta, P12)
    return (P22 + P21 @ Delta @ inner).transpose(1, 2, 0)


def _pade_fresp(delay: float, order: int, w: np.ndarray) -> np.ndarray:
    num, den = ct.pade(delay, order)
    s = 1j * w
    return np.polyval(num, s) / np.polyval(den, s)


@dataclass
class DelayResponse:
    """Frequency response of an opened loop with the delay channels closed per frequency.

    Parameters
    ----------
    P : StateSpace
        Linearization with inputs (delayed signals w, injected signal) and outputs
        (signals to delay z, returned signal).
    delay : float
        Tᵢ [s].
    signal : str
        Opened signal.
    to : tuple of str
        Cut destinations.
    channels : list of str
        Channel labels ``<signal>[i]``.
    pade_order : int or None
        None: exact e^{−jωTᵢ}; n: the Padé approximant of order n (for comparison).
    info : dict
        Loop labels (observer, controller, robust, epsilon...).
    omega : ndarray
        Default grid of :attr:`L`, :attr:`S`, :attr:`T`.
    """

    P: ct.StateSpace
    delay: float
    signal: str
    to: tuple
    channels: list
    pade_order: int | None = None
    info: dict = field(default_factory=dict)
    omega: np.ndarray | None = None
    #: ω ↦ P(jω), built at first use (one Hessenberg reduction of P for every evaluation)
    #: and remembering its last grid; shared by :meth:`with_pade` copies (the same P).
    _P_response: Callable | None = field(default=None, init=False, repr=False, compare=False)

    @property
    def model(self) -> str:
        """``'exact-delay'`` or ``'pade-<n> (LFT)'``."""
        return "exact-delay" if self.pade_order is None else f"pade-{self.pade_order} (LFT)"

    def delay_response(self, omega: np.ndarray) -> np.ndarray:
        """Δ(jω) per delay channel, shape (6, len(omega)).

        Parameters
        ----------
        omega : ndarray
            Frequencies [rad/s].
        """
        w = np.atleast_1d(np.asarray(omega, float))
        if self.pade_order is None:
            one = np.exp(-1j * w * self.delay)
        else:
            one = _pade_fresp(self.delay, self.pade_order, w)
        return np.broadcast_to(one, (len(DELAY_INPUTS), w.size))

    def evaluate(self, omega: np.ndarray) -> np.ndarray:
        """L(jω) = −G(jω), complex (n, n, len(omega)).

        Parameters
        ----------
        omega : ndarray
            Frequencies [rad/s].
        """
        w = np.atleast_1d(np.asarray(omega, float))
        if self._P_response is None:
            self._P_response = _last_grid(evaluator(self.P))
        Pw = self._P_response(w)
        return -_lft(Pw, self.delay_response(w), len(DELAY_INPUTS))

    def _frd(self, data, name):
        return ct.frd(
            data,
            self.omega,
            inputs=[f"{c.split('[')[0]}_inj[{c.split('[')[1]}" for c in self.channels],
            outputs=list(self.channels),
            name=name,
        )

    @property
    def L(self) -> ct.FrequencyResponseData:
        """L(jω) on :attr:`omega` as FrequencyResponseData."""
        return self._frd(self.evaluate(self.omega), f"L({self.signal}, {self.model})")

    @property
    def S(self) -> ct.FrequencyResponseData:
        """(I + L)⁻¹ on :attr:`omega`."""
        from .margins import sensitivity_response

        S = sensitivity_response(self, self.omega)
        return self._frd(S, f"S({self.signal}, {self.model})")

    @property
    def T(self) -> ct.FrequencyResponseData:
        """I − S on :attr:`omega`."""
        from .margins import sensitivity_response

        n = len(self.channels)
        S = sensitivity_response(self, self.omega)
        return self._frd(np.eye(n)[:, :, None] - S, f"T({self.signal}, {self.model})")

    def with_pade(self, order: int | None) -> DelayResponse:
        """The same P with the delay closed by a Padé approximant (None: exact).

        Parameters
        ----------
        order : int or None
            Padé order n ≥ 1, or None for the exact delay.
        """
        if order is not None and (int(order) != order or order < 1):
            raise ValueError(f"Padé order must be an integer >= 1 or None; got {order!r}")
        other = DelayResponse(
            self.P,
            self.delay,
            self.signal,
            self.to,
            self.channels,
            None if order is None else int(order),
            self.info,
            self.omega,
        )
        other._P_response = self._P_response  # the same P: its Hessenberg form is shared
        return other


def _last_grid(fun: Callable) -> Callable:
    """``fun`` remembering its value on the last grid it was given (not on single points).

    The margins, the figures and every Padé order of one P evaluate it on the same grid.
    """
    memo: dict = {}

    def cached(w: np.ndarray) -> np.ndarray:
        if w.size < 2:
            return fun(w)
        key = w.tobytes()
        if memo.get("key") != key:
            memo.update(key=key, value=fun(w))
        return memo["value"]

    return cached


def _state_slices(loop) -> dict[str, slice]:
    out, k = {}, 0
    for role, sys in loop_roles(loop):
        out[role] = slice(k, k + sys.nstates)
        k += sys.nstates
    return out


def exact_delay_response(
    loop: ct.InterconnectedSystem,
    signal: str,
    point: OperatingPoint,
    *,
    to: str | Sequence[str] | None = None,
    delay: float | None = None,
    omega: np.ndarray | None = None,
    eps: float = 1e-6,
) -> DelayResponse:
    """The opened loop's response with the observer's exact delay e^{−jωTᵢ}.

    Parameters
    ----------
    loop : InterconnectedSystem
        A continuous loop with a learning observer (its Padé states are discarded) and the
        boundary-layer robust term.
    signal : str
        Signal to open (see :func:`~ftcblocks.linear.openings.open_loop`).
    point : OperatingPoint
        An equilibrium of ``loop`` (from :func:`~ftcblocks.linear.trim.trim_loop`).
    to : str or sequence of str, optional
        Destinations to cut (default all).
    delay : float, optional
        Tᵢ [s] (default: the loop scenario's observer delay).
    omega : ndarray, optional
        Grid of the returned FRDs (default :func:`~ftcblocks.linear.margins.frequency_grid`).
    eps : float, optional
        Finite-difference step of :func:`control.linearize`.

    Returns
    -------
    DelayResponse
        ``.L``, ``.S``, ``.T`` are ``control.FrequencyResponseData``; ``.evaluate(ω)`` gives
        L at any frequency; ``.with_pade(n)`` the same LFT closed by a Padé approximant.
    """
    from .margins import frequency_grid

    labels = require_smooth(loop)
    if not isinstance(point, OperatingPoint):
        raise ValueError(
            "the exact-delay response needs an equilibrium (an OperatingPoint "
            "from trim_loop): at a non-equilibrium state the delayed signals "
            "are not known from the state"
        )
    info = loop.ftc
    if delay is None:
        if info.scenario is None:
            raise ValueError("give delay= (T_i [s]): the loop has no scenario")
        delay = float(info.scenario.observer_gains.delay)
    obs = info.blocks["observer"]
    m = info.blocks["plant"].ninputs - 3
    # The diagram's parameters: the observer reads the plant's plant.* keys.
    open_obs = open_delay_observer({**loop.params, **obs.params}, m=m, name=obs.name)
    sl = _state_slices(loop)
    parts = []
    for role, _sys in loop_roles(loop):
        xs = point.x[sl[role]]
        parts.append(xs[:3] if role == "observer" else xs)
    x = np.concatenate(parts)
    z_eq = np.concatenate(
        [
            signal_value(loop, "dhat", point.x, point.t),
            signal_value(loop, "chi2", point.x, point.t) - point.x[sl["observer"]][:3],
        ]
    )
    broken = rebuild_open(
        loop,
        signal,
        to=to,
        replace={"observer": open_obs},
        extra_inputs=DELAY_INPUTS,
        extra_outputs=DELAY_OUTPUTS,
    )
    inj = signal_value(loop, signal, point.x, point.t)
    P = ct.linearize(broken, x, np.concatenate([z_eq, inj]), t=point.t, eps=eps)
    n = len(inj)
    return DelayResponse(
        P=P,
        delay=float(delay),
        signal=signal,
        to=broken.ftc_opening["to"],
        channels=signal_names(signal, n),
        pade_order=None,
        info={**labels, "pade_order": None},
        omega=frequency_grid() if omega is None else np.asarray(omega, float),
    )


def pade_response(response: DelayResponse, order: int) -> DelayResponse:
    """``response`` with its delay closed by the Padé approximant of order ``order``.

    Parameters
    ----------
    response : DelayResponse
        From :func:`exact_delay_response`.
    order : int
        Padé order n ≥ 1.
    """
    return response.with_pade(order)
