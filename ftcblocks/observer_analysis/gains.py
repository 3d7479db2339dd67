"""The paper's observer gains as dicts, and the argument check of a gain set.

The gains are owned by :class:`ftcblocks.blocks.observers.LearningObserverGains`; the analysis
functions take them per axis as scalars ``(q, l1, l2, l3, delay)``.
"""

from __future__ import annotations

from .._validation import as_positive_scalar, as_real_scalar
from ..blocks.observers import LearningObserverGains

__all__ = ["PAPER_ILO", "PAPER_TLO", "GAIN_NAMES", "gain_dict"]

#: Names of the gains, in the order of the positional arguments of the analysis functions.
GAIN_NAMES = ("q", "l1", "l2", "l3", "delay")


def gain_dict(gains: LearningObserverGains, axis: int = 0) -> dict[str, float]:
    """One axis of :class:`~ftcblocks.blocks.observers.LearningObserverGains` as ``{name: float}``.

    Parameters
    ----------
    gains : LearningObserverGains
        Observer gains (per-axis vectors and the delay Tᵢ).
    axis : int, optional
        Axis 0, 1 or 2.
    """
    if axis not in (0, 1, 2):
        raise ValueError(f"axis must be 0, 1 or 2; got {axis!r}")
    values = {k: float(getattr(gains, k)[axis]) for k in GAIN_NAMES[:4]}
    return {**values, "delay": float(gains.delay)}


#: The paper's ILO gains (Section 5): Q = 16, l1 = 0.88, l2 = 9, l3 = 13, delay Tᵢ = 0.02 s.
PAPER_ILO: dict[str, float] = gain_dict(LearningObserverGains.paper_ilo())
#: The TLO used for comparison: the same gains with l3 = 0.
PAPER_TLO: dict[str, float] = gain_dict(LearningObserverGains.paper_tlo())


def positive(value, name: str) -> float:
    """``value`` as a finite float > 0; a ValueError naming it otherwise (also for non-numbers)."""
    return as_positive_scalar(as_real_scalar(value, name), name)


def check_gains(q, l1, l2, l3, delay) -> tuple[float, float, float, float, float]:
    """Validated ``(q, l1, l2, l3, delay)`` as floats: q and the delay > 0, the others finite."""
    return (
        positive(q, "q (observer gain Q)"),
        as_real_scalar(l1, "l1"),
        as_real_scalar(l2, "l2"),
        as_real_scalar(l3, "l3"),
        positive(delay, "delay T (learning delay, s)"),
    )
