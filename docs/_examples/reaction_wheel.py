"""A new block with state: a reaction-wheel assembly whose wheels saturate in momentum.

Each of the n channels is a wheel that delivers the commanded actuation u_i while its
stored momentum h_i can absorb it.  Sampled at step T with the command held over the step
(zero-order hold), the wheel delivers as much of u_i as keeps |h_i| <= h_max,

    y_i = clip(u_i, (-h_max - h_i) / T, (h_max - h_i) / T),      h_i+ = h_i + T y_i,

so the momentum integrates exactly what was delivered and stops at +-h_max: a saturated
wheel delivers nothing that would push it further, and everything that unloads it.
Units: y and u are the channel's (thrust [N] on the paper's u), h is the channel's unit
times seconds (N s); the block outputs y (as ``output[i]``) and h (as ``name_h[i]``).
"""

import numpy as np

from ftcblocks.kernels import (
    BUILD,
    OK,
    ConstantState,
    Kernel,
    LayoutTemplate,
    Param,
    inline_kernel,
    kernel,
    kernel_system,
)
from ftcblocks.signals import signal_names
from ftcblocks.validation import EntryCheck, as_integer, as_vector, timebase_dt

# 1. The parameter layout, written once.  Keys are relative to the block's name (the block
#    "wheel" reads "wheel.h_max"); sizes may be named ("n", given when the block is built);
#    a build-time constant (the step) is marked BUILD.  Named-size entries come last, so
#    every offset below is a constant the kernels read.
WHEEL_PARAMS = LayoutTemplate(
    [
        Param("step", (), constant=BUILD),  # T [s]
        Param("h_max", ("n",), check=EntryCheck(positive=True)),  # [unit of u * s]
    ]
)
_STEP, _HMAX = WHEEL_PARAMS.offset("step"), WHEEL_PARAMS.offset("h_max")


# 2. The equations, once, as compiled kernels on flat arrays (numba, cached on disk).
@inline_kernel
def _delivered(x, u, p, i):
    T = p[_STEP]
    hmax = p[_HMAX + i]
    return min(max(u[i], (-hmax - x[i]) / T), (hmax - x[i]) / T)


@kernel
def wheel_output(t, x, u, p, y, info):
    """y = (delivered actuation, momentum) from the momentum x and the command u."""
    n = u.size
    for i in range(n):
        y[i] = _delivered(x, u, p, i)
        y[n + i] = x[i]
    return OK


@kernel
def wheel_update(t, x, u, p, xn, info):
    """h+ = h + T y: the momentum after one step of the held delivered actuation."""
    for i in range(u.size):
        xn[i] = x[i] + p[_STEP] * _delivered(x, u, p, i)
    return OK


# 3. The builder: checks its arguments, declares the kernel, names the signals.
def reaction_wheel(h_max, n=4, *, h0=0.0, h=1e-3, signal="u", output=None, name="wheel"):
    """Reaction wheels with momentum saturation on an n-element signal (sampled at ``h``).

    Parameters
    ----------
    h_max : float or array_like, shape (n,)
        Momentum limit per wheel [unit of the signal * s], > 0 (parameter ``name.h_max``).
    n : int, optional
        Number of wheels (channels).
    h0 : float or array_like, shape (n,), optional
        Initial momentum, within +-h_max (the block's initial state).
    h : float, optional
        Sample time T [s].
    signal, output : str, optional
        Base names of the command read and the actuation delivered (default
        ``signal + '_' + name``).
    name : str, optional
        Block name; the momentum is output as ``name + '_h[i]'``.
    """
    n = as_integer(n, "n")
    h_max = as_vector(h_max, n, "h_max", positive=True)
    h0 = as_vector(h0, n, "h0")
    if np.any(np.abs(h0) > h_max):
        raise ValueError(f"h0 must lie within +-h_max on every wheel; got {h0} for {h_max}")
    dt = timebase_dt("sampled", h)  # validates h > 0
    layout = WHEEL_PARAMS.build(name, sizes={"n": n}, constants={"step": dt})
    feedthrough = np.zeros((2 * n, n), bool)
    feedthrough[:n] = np.eye(n, dtype=bool)  # y_i reads u_i now; the momentum does not
    kern = Kernel(name, n, n, 2 * n, layout, wheel_output, update=wheel_update,
                  feedthrough=feedthrough, initial_state=ConstantState(tuple(h0)))  # fmt: skip
    out = output or f"{signal}_{name}"
    return kernel_system(
        kern,
        inputs=signal_names(signal, n),
        outputs=signal_names(out, n) + signal_names(f"{name}_h", n),
        states=signal_names(f"{name}_momentum", n),
        params={f"{name}.h_max": h_max},
        dt=dt,
    )
