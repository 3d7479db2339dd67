"""Exceptions raised by ftcblocks simulations.

Bad *input* raises :class:`ValueError` with a message that says what is wrong and what
would be right.  A *run* that leaves the prescribed performance bound or diverges raises
one of the exceptions below, which carry when and where it happened, so that no caller
ever receives NaNs silently.
"""

from __future__ import annotations

__all__ = ["BoundViolationError", "SimulationDivergedError", "SimulationError"]


class SimulationError(RuntimeError):
    """Base class of the errors that stop a simulation.

    Parameters
    ----------
    message : str
        Human-readable description.
    time : float
        Simulation time [s] at which the condition was detected.
    axis : int
        Index of the offending signal component (axis 0, 1, 2 for roll, pitch, yaw; for a
        divergence the index into the state vector of the block that detected it).
    run : int or None
        Index of the run in a batch, or None for a single run.

    Notes
    -----
    The run index is data, not text: ``message`` never names a run, and ``str(err)``
    appends ``(run r)`` from :attr:`run`.  An engine that renumbers runs (a block saw a
    shrunken batch) only sets :attr:`run`.
    """

    def __init__(self, message: str, *, time: float, axis: int, run: int | None = None):
        super().__init__(message)
        self.message = str(message)
        self.time = float(time)
        self.axis = int(axis)
        self.run = None if run is None else int(run)

    def __str__(self) -> str:
        return self.message if self.run is None else f"{self.message} (run {self.run})"

    def __reduce__(self):
        # Keyword-only arguments: rebuild from the fields (pickling across processes).
        return (_rebuild, (type(self), self.message, self._fields()))

    def _fields(self) -> dict:
        return dict(time=self.time, axis=self.axis, run=self.run)


class BoundViolationError(SimulationError):
    """The tracking error reached the prescribed performance bound (γ = M⁻¹(e/φ) undefined).

    Parameters
    ----------
    message : str
        Human-readable description.
    time : float
        Time [s] of the first sample at which ``e`` was outside ``(-lower*phi, upper*phi)``.
    axis : int
        Axis (0 roll, 1 pitch, 2 yaw) that left the bound first.
    error : float
        Tracking error e₁ on that axis [rad].
    bound : float
        The bound edge that was crossed (signed) [rad].
    run : int or None
        Index of the run in a batch, or None.
    """

    def __init__(
        self,
        message: str,
        *,
        time: float,
        axis: int,
        error: float,
        bound: float,
        run: int | None = None,
    ):
        super().__init__(message, time=time, axis=axis, run=run)
        self.error = float(error)
        self.bound = float(bound)

    def _fields(self) -> dict:
        return dict(super()._fields(), error=self.error, bound=self.bound)

    @property
    def excess(self) -> float:
        """How far beyond the bound edge the error was [rad] (≥ 0)."""
        return abs(self.error) - abs(self.bound)


class SimulationDivergedError(SimulationError):
    """A state became non-finite or exceeded the divergence limit."""


def _rebuild(cls, message, fields):
    return cls(message, **fields)
