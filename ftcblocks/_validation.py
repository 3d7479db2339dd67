"""The old private name of :mod:`ftcblocks.validation` (the library's modules import it)."""

from .validation import (  # noqa: F401
    TIMEBASES,
    EntryCheck,
    as_integer,
    as_positive_scalar,
    as_real_scalar,
    as_vector,
    diagonal_gain,
    static_timebase,
    step_count,
    timebase_dt,
)
