"""Linear analysis of assembled ftcblocks loops (Simulink Control Design's workflow).

- :mod:`~ftcblocks.linear.trim`: operating points of the plant and of any assembled loop
  (steady state, or frozen at a time), with an error when the search does not converge
  (the paper's steady loop is built in :mod:`ftcblocks.studies.paper_linear`);
- :mod:`~ftcblocks.linear.openings`: loop openings at a named signal, returning the loop
  transfer L, S = (I + L)⁻¹ and T = I − S as named ``control.StateSpace`` systems;
- :mod:`~ftcblocks.linear.margins`: loop-at-a-time classical and disk margins, the
  multiloop disk margin, snapshots along a trajectory;
- :mod:`~ftcblocks.linear.delays`: the loop's frequency response with the observer's exact
  delay e^{−jωTᵢ} (an LFT per frequency), compared with the Padé models;
- :mod:`~ftcblocks.linear.sampled`: the sampled-data loop as simulated (discrete time,
  the delay exactly z⁻ᴺ, the ZOH): its update map's Jacobian and perturbation checks; its
  openings and margins come from the same functions, on z = e^{jωh};
- :mod:`~ftcblocks.linear.plots`: singular values, margin and snapshot figures.

The linear tools need a smooth loop: the robust term ``sgn(z₂)`` has no derivative at the
origin, so they use (and refuse anything but) the boundary layer ``tanh(z₂/ε)``, in either
timebase; every
result records ``robust`` and ``epsilon``.
"""

from .delays import (
    DelayResponse,
    exact_delay_response,
    open_delay_observer,
    pade_response,
)
from .margins import (
    classical_margins,
    delay_margins,
    disk_margin,
    frequency_grid,
    margin_table,
    multiloop_disk_margin,
    sampled_frequency_grid,
    snapshot_margins,
)
from .openings import LoopTransfers, loop_signals, loop_transfers, open_loop
from .sampled import closed_loop_map, predict_perturbation, simulate_perturbation
from .trim import OperatingPoint, TrimError, trim_loop, trim_plant

__all__ = [
    "TrimError",
    "OperatingPoint",
    "trim_loop",
    "trim_plant",
    "loop_signals",
    "open_loop",
    "loop_transfers",
    "LoopTransfers",
    "frequency_grid",
    "classical_margins",
    "disk_margin",
    "multiloop_disk_margin",
    "margin_table",
    "snapshot_margins",
    "delay_margins",
    "sampled_frequency_grid",
    "closed_loop_map",
    "predict_perturbation",
    "simulate_perturbation",
    "open_delay_observer",
    "exact_delay_response",
    "pade_response",
    "DelayResponse",
]
