"""A new block with a kernel: thrust saturation u_sat = clip(u, -limit, limit) per thruster."""

import numpy as np

from ftcblocks.kernels import OK, Kernel, Param, ParamLayout, kernel, kernel_system
from ftcblocks.signals import signal_names


@kernel  # numba, compiled at module level and cached on disk
def saturation_output(t, x, u, p, y, info):
    # p is the packed parameter vector: here the m limits, in layout order.
    for i in range(u.size):
        y[i] = min(max(u[i], -p[i]), p[i])
    return OK  # or BOUND_LOST / DIVERGED with info = [index, value, edge]


def _check_limit(value, key):
    value = np.asarray(value, dtype=float)
    if np.any(~(value > 0)):
        raise ValueError(f"{key} must be > 0 per thruster; got {value}")
    return value


def saturation(m=4, limit=5.0, *, h=1e-3, inputs="u_cmd", outputs="u", name="saturation"):
    """Saturate m thrust commands at +-limit (signals ``inputs[i]`` -> ``outputs[i]``)."""
    layout = ParamLayout([Param(f"{name}.limit", (m,), check=_check_limit)])
    kern = Kernel(name, 0, m, m, layout, saturation_output)  # no state: no update
    return kernel_system(
        kern,
        inputs=signal_names(inputs, m),
        outputs=signal_names(outputs, m),
        params={f"{name}.limit": np.full(m, limit)},
        dt=h,
    )
