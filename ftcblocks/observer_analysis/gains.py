"""The paper's observer gains and the argument check of a gain set (q, l1, l2, l3, T)."""

from __future__ import annotations

from .._validation import as_positive_scalar, as_real_scalar

__all__ = ["PAPER_ILO", "PAPER_TLO"]

#: The paper's ILO gains (Section 5): Q = 16, l1 = 0.88, l2 = 9, l3 = 13, T = 0.02 s.
PAPER_ILO: dict[str, float] = {"q": 16.0, "l1": 0.88, "l2": 9.0, "l3": 13.0, "T": 0.02}
#: The TLO used for comparison: the same gains with l3 = 0 (spec §4).
PAPER_TLO: dict[str, float] = {"q": 16.0, "l1": 0.88, "l2": 9.0, "l3": 0.0, "T": 0.02}

#: Names of the gains, in the order of the positional arguments of the analysis functions.
GAIN_NAMES = ("q", "l1", "l2", "l3", "T")


def positive(value, name: str) -> float:
    """``value`` as a finite float > 0; a ValueError naming it otherwise (also for non-numbers)."""
    return as_positive_scalar(as_real_scalar(value, name), name)


def check_gains(q, l1, l2, l3, T) -> tuple[float, float, float, float, float]:
    """Validated ``(q, l1, l2, l3, T)`` as floats: q and T > 0, the others finite."""
    return (
        positive(q, "q (observer gain Q)"),
        as_real_scalar(l1, "l1"),
        as_real_scalar(l2, "l2"),
        as_real_scalar(l3, "l3"),
        positive(T, "T (learning delay, s)"),
    )
