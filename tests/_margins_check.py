"""A check shared by the continuous and sampled opening tests: python-control's own margin
functions take an opening of the library and agree with the library's margins."""

from __future__ import annotations

import control as ct
import numpy as np
from numpy.testing import assert_allclose

from ftcblocks.linear import classical_margins, disk_margin, multiloop_disk_margin


def python_control_margins_agree(lt, w):
    """python-control's own margin functions on the opening agree with the library's."""
    L00 = lt.L[0, 0]
    gm, pm, _, wpc, wgc, _ = ct.stability_margins(lt.frd(w)[0, 0])
    ours = classical_margins(L00, w)
    assert np.isfinite([gm, pm, wpc, wgc]).all()
    assert_allclose(
        [gm, pm, wpc, wgc],
        [ours["gain_margin"], ours["phase_margin_deg"], ours["phase_crossover_rad_s"],
         ours["gain_crossover_rad_s"]],
        rtol=1e-4,
    )  # fmt: skip
    # Disk margins straight from the state space: the channel alone and all loops at once.
    assert_allclose(ct.disk_margins(L00, w)[0], disk_margin(L00, w)["disk_margin"], rtol=1e-3)
    ml = multiloop_disk_margin(lt, w)["disk_margin"]
    assert_allclose(ct.disk_margins(lt.L, w)[0], ml, rtol=1e-3)
