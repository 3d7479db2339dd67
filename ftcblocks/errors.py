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
    """

    def __init__(self, message: str, *, time: float, axis: int, run: int | None = None):
        super().__init__(message)
        self.time = float(time)
        self.axis = int(axis)
        self.run = run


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

    @property
    def excess(self) -> float:
        """How far beyond the bound edge the error was [rad] (≥ 0)."""
        return abs(self.error) - abs(self.bound)


class SimulationDivergedError(SimulationError):
    """A state became non-finite or exceeded the divergence limit."""
