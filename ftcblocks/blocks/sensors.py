"""Sensor blocks to insert between the plant and its readers: noise (white, bias, random
walk), quantization and measurement delay.

The noise is computed inside the kernel from a counter-based hash of (seed, step index,
channel, stream) turned into normals by Box–Muller, so a run's noise depends only on its
seed and the step, never on a Python RNG state nor on which other runs share a batch:

    y_k = u_k + bias + b_k + σ w_k,    b_{k+1} = b_k + q √h ν_k,    w_k, ν_k ~ N(0, 1) iid,

with the step index k = round(t / h).  The random walk's variance grows as q² t.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from ..kernels import BUILD, OK, Kernel, LayoutTemplate, Param, kernel, kernel_system
from ..signals import signal_names
from ..validation import EntryCheck, as_integer, as_vector, timebase_dt
from .actuators import transport_delay

__all__ = [
    "counter_uniform",
    "counter_normal",
    "sensor_noise",
    "quantizer",
    "measurement_delay",
]

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


@kernel
def _mix64(z):
    # SplitMix64's finaliser: a bijection of uint64 with full avalanche.
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


@kernel
def counter_uniform(seed, step, channel, stream):
    """A uniform number in (0, 1) determined by its integer coordinates alone.

    Parameters
    ----------
    seed, step, channel, stream : int
        Non-negative integers (the run's seed, the step index, the channel, the draw).
    """
    z = _mix64(np.uint64(seed) + _GOLDEN)
    z = _mix64(z ^ (np.uint64(step) + _GOLDEN))
    z = _mix64(z ^ (np.uint64(channel * 16 + stream) + _GOLDEN))
    return (float(z >> np.uint64(11)) + 0.5) * (1.0 / 9007199254740992.0)


@kernel
def counter_normal(seed, step, channel, stream):
    """A standard normal number from two counter-based uniforms (Box–Muller).

    Parameters
    ----------
    seed, step, channel, stream : int
        Non-negative integers; streams ``stream`` and ``stream + 8`` give its two uniforms.
    """
    u1 = counter_uniform(seed, step, channel, stream)
    u2 = counter_uniform(seed, step, channel, stream + 8)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


_WHITE, _WALK = 0, 1


@kernel
def _step_index(t, h):
    return int(math.floor(t / h + 0.5))


@kernel
def _noise_output(t, x, u, p, y, info):
    n = u.size
    h = p[_N_H]
    seed = int(p[_N_SEED])
    k = _step_index(t, h)
    sigma, bias = _N_SIGMA[0] + _N_SIGMA[1] * n, _N_BIAS[0] + _N_BIAS[1] * n
    for i in range(n):
        w = counter_normal(seed, k, i, _WHITE) if p[sigma + i] != 0.0 else 0.0
        y[i] = u[i] + p[bias + i] + x[i] + p[sigma + i] * w
    return OK


@kernel
def _noise_update(t, x, u, p, xn, info):
    n = u.size
    h = p[_N_H]
    seed = int(p[_N_SEED])
    k = _step_index(t, h)
    walk = _N_WALK[0] + _N_WALK[1] * n
    for i in range(n):
        q = p[walk + i]
        xn[i] = x[i] + (q * math.sqrt(h) * counter_normal(seed, k, i, _WALK) if q != 0.0 else 0.0)
    return OK


def _check_seed(value, key):
    val = np.asarray(value, dtype=float)
    if val.size != 1 or not (0 <= float(val.reshape(-1)[0]) < 2**53) or float(val) != int(val):
        raise ValueError(f"{key} must be an integer seed in [0, 2**53); got {value!r}")
    return float(val)


#: The noise block's parameter layout (n channels); its kernels read the offsets below.
NOISE_PARAMS = LayoutTemplate(
    [
        Param("seed", (), check=_check_seed),
        Param("h", (), constant=BUILD),
        Param("sigma", ("n",), check=EntryCheck(nonnegative=True)),
        Param("bias", ("n",)),
        Param("walk", ("n",), check=EntryCheck(nonnegative=True)),
    ]
)
_N_SEED, _N_H = NOISE_PARAMS.offset("seed"), NOISE_PARAMS.offset("h")
_N_SIGMA, _N_BIAS, _N_WALK = (NOISE_PARAMS.linear_offset(k, "n") for k in ("sigma", "bias", "walk"))


def sensor_noise(
    n: int = 3,
    *,
    sigma: ArrayLike = 0.0,
    bias: ArrayLike = 0.0,
    walk: ArrayLike = 0.0,
    seed: int = 0,
    h: float = 1e-3,
    signal: str = "chi2",
    output: str | None = None,
    name: str = "noise",
) -> ct.NonlinearIOSystem:
    """Additive sensor noise at the sample rate: white, constant bias and random walk.

    Parameters
    ----------
    n : int, optional
        Number of channels.
    sigma : float or array_like, shape (n,)
        Standard deviation of the white noise per sample (parameter ``name + '.sigma'``).
    bias : float or array_like, shape (n,)
        Constant bias (``name + '.bias'``).
    walk : float or array_like, shape (n,)
        Random-walk intensity q [units/√s]: the drift's variance grows as q² t
        (``name + '.walk'``).
    seed : int, optional
        Seed of the run (``name + '.seed'``; give one per run in a batch).
    h : float, optional
        Sample time [s]: one white draw per sample.
    signal, output : str, optional
        Base names of the input and output.
    name : str, optional
        Block name.

    Returns
    -------
    NonlinearIOSystem
        Sampled; states: the random-walk drift (starts at 0); direct feedthrough.
    """
    n = as_integer(n, "n")
    dt = timebase_dt("sampled", h)
    values = {
        f"{name}.seed": _check_seed(seed, "seed"),
        f"{name}.sigma": as_vector(sigma, n, "sigma", nonnegative=True),
        f"{name}.bias": as_vector(bias, n, "bias"),
        f"{name}.walk": as_vector(walk, n, "walk", nonnegative=True),
    }
    layout = NOISE_PARAMS.build(name, sizes={"n": n}, constants={"h": dt})
    kern = Kernel(name, n, n, n, layout, _noise_output, update=_noise_update,
                  feedthrough=np.eye(n, dtype=bool))  # fmt: skip
    return kernel_system(
        kern,
        inputs=signal_names(signal, n),
        outputs=signal_names(output or f"{signal}_{name}", n),
        states=signal_names(f"{name}_walk", n),
        params=values,
        dt=dt,
    )


#: The quantizer's parameter layout: the quantum per channel.
QUANTIZER_PARAMS = LayoutTemplate([Param("step", ("n",), check=EntryCheck(positive=True))])
_Q_STEP = QUANTIZER_PARAMS.offset("step")


@kernel
def _quantizer_output(t, x, u, p, y, info):
    for i in range(u.size):
        y[i] = p[_Q_STEP + i] * math.floor(u[i] / p[_Q_STEP + i] + 0.5)
    return OK


def quantizer(
    step: ArrayLike,
    n: int = 3,
    *,
    signal: str = "chi1",
    output: str | None = None,
    name: str = "quantizer",
) -> ct.NonlinearIOSystem:
    """Mid-tread quantization, y = Δ·floor(u/Δ + ½) (static: adopts the loop's timebase).

    Parameters
    ----------
    step : float or array_like, shape (n,)
        Quantum Δ > 0 per channel (parameter ``name + '.step'``).
    n : int, optional
        Number of channels.
    signal, output : str, optional
        Base names of the input and output.
    name : str, optional
        Block name.
    """
    n = as_integer(n, "n")
    step = as_vector(step, n, "step", positive=True)
    layout = QUANTIZER_PARAMS.build(name, sizes={"n": n})
    kern = Kernel(name, 0, n, n, layout, _quantizer_output, feedthrough=np.eye(n, dtype=bool))
    return kernel_system(  # dt=None: static, it adopts the loop's timebase
        kern,
        inputs=signal_names(signal, n),
        outputs=signal_names(output or f"{signal}_{name}", n),
        params={f"{name}.step": step},
    )


def measurement_delay(
    delay: ArrayLike | None = None,
    n: int = 3,
    *,
    steps: ArrayLike | None = None,
    timebase: str = "sampled",
    h: float | None = 1e-3,
    pade_order: int = 5,
    signal: str = "chi2",
    output: str | None = None,
    name: str = "measurement_delay",
) -> ct.NonlinearIOSystem:
    """A delay on a measurement: :func:`~ftcblocks.blocks.actuators.transport_delay` on a sensor.

    Parameters
    ----------
    delay : float or array_like, shape (n,), optional
        Delays [s] (sampled: whole multiples of ``h``).
    n : int, optional
        Number of channels.
    steps : int or array_like of int, optional
        Sampled delays in samples, instead of ``delay``.
    timebase : {'sampled', 'continuous'}
        Exact shift register or Padé approximant.
    h : float, optional
        Sample time [s] (sampled).
    pade_order : int, optional
        Padé order (continuous).
    signal, output : str, optional
        Base names of the input and output.
    name : str, optional
        Block name.
    """
    return transport_delay(
        delay, n, steps=steps, timebase=timebase, h=h, pade_order=pade_order,
        signal=signal, output=output, name=name,
    )  # fmt: skip
