"""Gain sets shared by the tests of ftcblocks.observer_analysis (test_observer_analysis_*.py)."""

from ftcblocks import observer_analysis as oa

KEYS = oa.GAIN_NAMES
ILO = tuple(oa.PAPER_ILO[k] for k in KEYS)
TLO = tuple(oa.PAPER_TLO[k] for k in KEYS)

GAIN_SETS = {
    "ILO": ILO,
    "TLO": TLO,
    "l1 negative": (16.0, -0.5, 9.0, 13.0, 0.02),
    "retarded l1=0": (16.0, 0.0, 9.0, 13.0, 0.02),
    "unstable l1=1.2": (16.0, 1.2, 9.0, 13.0, 0.02),
    "slow delay": (5.0, 0.7, 3.0, -2.0, 0.2),
    "l2 negative": (16.0, 0.88, -1.5, 0.5, 0.02),
}
