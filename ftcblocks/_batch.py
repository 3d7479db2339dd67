"""Broadcasting helpers for the trailing batch axis.

Every block function accepts signals of shape ``(n,)`` (one run) or ``(n, B)`` (B runs at
once) and parameters of shape ``(n,)`` or ``(n, B)``.  A per-component parameter of
shape ``(n,)`` must be turned into a column before it meets an ``(n, B)`` signal.
"""

from __future__ import annotations

import numpy as np


def column(param: np.ndarray, like: np.ndarray) -> np.ndarray:
    """Return ``param`` shaped to broadcast against ``like`` along the leading axis.

    Parameters
    ----------
    param : ndarray
        Scalar, ``(n,)`` or ``(n, B)``.
    like : ndarray
        Signal of shape ``(n,)`` or ``(n, B)``.
    """
    # Called dozens of times per step: the one-run case must cost next to nothing.
    if getattr(like, "ndim", 0) == 2:
        param = np.asarray(param)
        if param.ndim == 1:
            return param[:, None]
    return param
