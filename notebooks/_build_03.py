"""Generate notebooks/03_linear_margins.ipynb (run: python notebooks/_build_03.py)."""

from __future__ import annotations

from pathlib import Path

import nbformat as nbf

CELLS = [
    (
        "md",
        """# 03 — Linear analysis: trim, loop openings, margins

The paper's loop is time-varying (φ(t), y_d(t), d(t)). We make it steady (reference and
disturbance frozen at t = 0, faults as in the scenario, φ = φ∞), trim it, open it at the
thrusters (commanded thrust `u` cut at the fault; the observer still reads `u`) and read
loop-at-a-time and multiloop margins. The robust term is the boundary layer tanh(z₂/ε):
sgn cannot be linearized. Sign convention: L = −∂(returned)/∂(injected), S = (I+L)⁻¹,
T = I − S.""",
    ),
    (
        "code",
        """import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from ftcblocks.linear import (exact_delay_response, frequency_grid, loop_transfers,
                              margin_table, snapshot_margins, trim_loop)
from ftcblocks.linear.plots import plot_margins, plot_singular_values, plot_snapshots
from ftcblocks.studies.paper_linear import steady_loop

pd.set_option("display.precision", 4)
omega = frequency_grid(n=1200)""",
    ),
    ("md", "## Trim the steady ILO/PPB loop"),
    (
        "code",
        """loop = steady_loop(observer="ilo", controller="ppb")
op = trim_loop(loop)
print("residual max|dx/dt| =", op.residual)
print("steady tracking error e [rad]:", op.signal("e"))
print("commanded thrust u:", op.signal("u"))""",
    ),
    ("md", "## Open at the thrusters: L, S, T"),
    (
        "code",
        """lt = loop_transfers(loop, "u", op, to="fault")
print(lt.L.output_labels, lt.L.nstates, "states")
print("max Re(closed-loop pole) =", np.max(lt.closed_loop_poles().real))
plot_singular_values(lt, omega=omega, title="ILO / PPB at u");""",
    ),
    ("md", "## ILO vs TLO, PPB vs no-PPB (exact delay)"),
    (
        "code",
        """tables = []
for obs in ("ilo", "tlo"):
    for ctrl in ("ppb", "backstepping"):
        lp = steady_loop(observer=obs, controller=ctrl)
        p = trim_loop(lp)
        tab = margin_table(exact_delay_response(lp, "u", p, to="fault", omega=omega),
                           omega=omega)
        tab.insert(0, "controller", ctrl)
        tab.insert(0, "observer", obs)
        tables.append(tab)
margins = pd.concat(tables, ignore_index=True)
margins[["observer", "controller", "channel", "phase_margin_deg", "gain_crossover_rad_s",
         "delay_margin_s", "disk_margin", "disk_phase_margin_deg", "robust", "epsilon"]]""",
    ),
    ("code", "plot_margins(margins);"),
    (
        "md",
        """## Margins along the transient (frozen-time snapshots)

The paper's (time-varying) loop is simulated with the continuous model and linearized at
the simulated state at a few times, each block evaluated at that time. This is a
frozen-time reading, not a stability proof for the time-varying loop.""",
    ),
    (
        "code",
        """from ftcblocks.loop import paper_loop
from ftcblocks.simulate import simulate

full = paper_loop("paper", timebase="continuous", robust="tanh")
resp = simulate(full, 3.0, output_step=0.01, rtol=1e-5, atol=1e-7)
snap = snapshot_margins(full, resp, [0.0, 0.5, 1.0, 2.0, 3.0], signal="u", to="fault",
                        omega=frequency_grid(n=600), multiloop=False)
snap[["time", "channel", "phase_margin_deg", "delay_margin_s", "disk_margin"]]""",
    ),
    ("code", "plot_snapshots(snap);"),
]


def build(path: Path) -> None:
    """Write the notebook to ``path``.

    Parameters
    ----------
    path : Path
        Output .ipynb file.
    """
    nb = nbf.v4.new_notebook()
    nb.cells = [
        nbf.v4.new_markdown_cell(src) if kind == "md" else nbf.v4.new_code_cell(src)
        for kind, src in CELLS
    ]
    nb.metadata["kernelspec"] = {
        "name": "python3",
        "display_name": "Python 3",
        "language": "python",
    }
    nbf.write(nb, path)


if __name__ == "__main__":
    build(Path(__file__).with_name("03_linear_margins.ipynb"))
