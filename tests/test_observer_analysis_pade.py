"""Tests of ftcblocks.observer_analysis.pade: the Padé error model.

Tolerances are stated at each assertion. Independent truths: the exact roots and the exact
DC gain.
"""

from __future__ import annotations

import numpy as np
from _observer_analysis_cases import ILO, TLO
from numpy.testing import assert_allclose

from ftcblocks import observer_analysis as oa


def test_pade_eigenvalues_converge_to_exact_roots():
    tab = oa.pade_convergence(*ILO, orders=(2, 4, 6, 8, 10))
    for _tgt, grp in tab.groupby(tab["target"].astype(str)):
        err = grp.sort_values("order")["error"].to_numpy()
        # Monotone improvement down to round-off (1e-10).
        assert np.all((np.diff(err) < 0) | (err[1:] < 1e-10))
    at10 = tab[tab.order == 10].sort_values("error")["error"].to_numpy()
    assert at10[0] < 1e-9  # the low-frequency root
    assert at10[1] < 1e-5  # the first chain member


def test_pade_system_dc_gain_is_exact():
    import control as ct

    for g in (ILO, TLO):
        sys = oa.pade_error_system(*g, 4)
        # P(0) = 1 for every Padé order, so the DC gain is exact.
        dc = ct.dcgain(sys)
        assert_allclose(np.ravel(dc)[1], oa.estimation_dc_gain(*g[:4]), rtol=1e-10)
