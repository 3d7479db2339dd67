"""Write ``02_reproduce_paper.ipynb`` (run: ``python notebooks/_build_02.py``)."""

from __future__ import annotations

from pathlib import Path

import nbformat as nbf

CELLS = [
    (
        "md",
        """# Reproducing the paper's Section 5 study

Chen, Cao, Yang, Cao, *Prescribed-Performance-Bound-Based Adaptive Fault-Tolerant Control for
Rigid Spacecraft Attitude Systems*, Actuators 2025, 14(9), 455.

This notebook walks through the comparison that `ftcblocks reproduce` writes to
`results/paper/`: the paper's scenario in the sampled-data model (exact observer delays,
true sgn), with the improved (ILO) and traditional (TLO) learning observers, with and without
the prescribed performance bound (PPB). To stay quick it uses an 8 s horizon; the full study
(20 s, every variant) is `ftcblocks reproduce`.""",
    ),
    (
        "code",
        """import time
from pathlib import Path
import tempfile

import matplotlib.pyplot as plt
from IPython.display import Markdown, display

from ftcblocks.studies import paper_figures, reproduce
from ftcblocks.studies.paper_metrics import STUDY_DEFINITIONS
from ftcblocks.studies.paper_report import markdown_table
from ftcblocks.studies.paper_runs import Case, default_engine

T_FINAL = 8.0
out = Path(tempfile.mkdtemp(prefix="ftc_reproduce_"))
print("engine:", default_engine())""",
    ),
    (
        "md",
        """## Run the study (reduced)

`run()` simulates the four loops of the paper and, here, one variant: the faults exactly as
printed (thrusters 2 and 3 dead). It returns the tables as DataFrames, the figures it wrote and
every run's trajectory.""",
    ),
    (
        "code",
        """start = time.perf_counter()
res = reproduce.run(out, t_final=T_FINAL, variants=("as-printed",), progress=False)
print(f"study: {time.perf_counter() - start:.1f} s; files in {out}")""",
    ),
    (
        "md",
        """## Definitions, fixed before looking at any number

Every number below carries one of these definitions. The paper states none of its criteria,
so the ratios to its numbers are as much about the definitions as about the schemes.""",
    ),
    (
        "code",
        """defs = (f"- **{k}**: {v}" for k, v in STUDY_DEFINITIONS.items())
display(Markdown("\\n".join(defs)))""",
    ),
    (
        "md",
        """## Observers: ILO vs TLO (paper Figs. 1–6)

Black solid: the true lumped disturbance d_l; red dashed: ILO; blue dash-dot: TLO. The TLO
settles further below d_l: its steady bias is 17.6 % against the ILO's 8.0 %
(1/(1 + q(1 − l₁)/(l₂ + l₃))).""",
    ),
    (
        "code",
        """ilo = res["runs"][Case("paper", "ilo", "ppb")].frame
tlo = res["runs"][Case("paper", "tlo", "ppb")].frame
paper_figures.observer_estimate_figure(ilo, tlo, 0)
paper_figures.observer_error_figure(ilo, tlo, 0)
plt.show()""",
    ),
    (
        "code",
        """display(Markdown(markdown_table(res["tables"]["observer_convergence"])))
display(Markdown(markdown_table(res["tables"]["observer_accuracy"])))""",
    ),
    (
        "md",
        """## Tracking: PPB vs without PPB (paper Figs. 7–9, Table 1)

The lower panel zooms in: at the scale of the initial bound (2.9 rad) the steady errors are
invisible. With an 8 s horizon, the window [T/2, T] is [4, 8] s, so these RMSEs are not
the full study's.""",
    ),
    (
        "code",
        """without = res["runs"][Case("paper", "ilo", "backstepping")].frame
paper_figures.tracking_error_figure(ilo, without, 0)
plt.show()
display(Markdown(markdown_table(res["tables"]["rmse"])))
display(Markdown(markdown_table(res["tables"]["tracking_convergence"])))""",
    ),
    (
        "md",
        """## The faults as printed lose the bound

Read literally, Λ = diag(0.5, 0, 0, 0.3) leaves J Λ with rank 2: the loop cannot produce
the torque the law asks for, and the PPB run leaves its bound. The run is kept up to the
last good sample, and the reason says when and on which axis.""",
    ),
    (
        "code",
        """r = res["runs"][Case("as-printed", "ilo", "ppb")]
print(r.violation)
paper_figures.bound_loss_figure(r.frame, t_loss=r.violation.time, axis_lost=r.violation.axis)
plt.show()""",
    ),
    (
        "md",
        """## Do the paper's claims survive?

One row per interpretation, one column per claim (*partly* lists the axes where it holds).
The full study adds the alternative bias, the physical orbit rate, σ = +1 and h halved.""",
    ),
    ("code", """display(Markdown(markdown_table(res["tables"]["claims"])))"""),
]


def build(path: Path) -> None:
    """Write the notebook to ``path``.

    Parameters
    ----------
    path : Path
        Destination ``.ipynb``.
    """
    nb = nbf.v4.new_notebook()
    nb.metadata["kernelspec"] = {
        "name": "python3",
        "display_name": "Python 3",
        "language": "python",
    }
    nb.cells = [
        nbf.v4.new_markdown_cell(src) if kind == "md" else nbf.v4.new_code_cell(src)
        for kind, src in CELLS
    ]
    nbf.write(nb, path)


if __name__ == "__main__":
    build(Path(__file__).with_name("02_reproduce_paper.ipynb"))
