"""Generate notebooks/04_observer_gains.ipynb (run: python notebooks/_build_04.py).

The notebook is committed without outputs; tests/test_notebook_04.py executes it.
"""

from __future__ import annotations

from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

CELLS = [
    new_markdown_cell(
        """# 04 — Observer gains: exact stability and accuracy of the learning observers

The paper (Chen et al., *Actuators* 2025) picks Q = 16, l₁ = 0.88, l₂ = 9, l₃ = 13,
Tᵢ = 0.02 s for its improved learning observer (ILO) and compares it with the traditional
one (TLO, l₃ = 0) by simulation only.  Its stability proof rests on conditions (29)–(31).
Here we compute the exact picture per axis from the error dynamics

$$\\dot{\\tilde\\chi}_2 = d_l - \\hat d - q\\tilde\\chi_2,\\qquad
\\hat d(t) = l_1\\hat d(t-T) + l_2\\tilde\\chi_2(t) + l_3\\tilde\\chi_2(t-T),$$

whose characteristic function is
$\\Delta(s) = (s+q)(1-l_1e^{-sT}) + l_2 + l_3e^{-sT}$ (a *neutral* delay equation)."""
    ),
    new_code_cell(
        """import math

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from ftcblocks import observer_analysis as oa

KEYS = ("q", "l1", "l2", "l3", "delay")
ILO = tuple(oa.PAPER_ILO[k] for k in KEYS)
TLO = tuple(oa.PAPER_TLO[k] for k in KEYS)
res = {"ILO": oa.spectral_abscissa(*ILO), "TLO": oa.spectral_abscissa(*TLO)}
pd.DataFrame({
    name: {
        "spectral abscissa [1/s]": r.abscissa,
        "ln|l1|/T [1/s]": r.chain_abscissa,
        "attained by a root": r.attained,
        "low-frequency root": r.low_frequency_roots[r.low_frequency_roots.imag > 0][0],
        "roots right of abscissa + 0.1 (argument principle)": r.roots_right_of_abscissa,
    }
    for name, r in res.items()
})"""
    ),
    new_markdown_cell(
        """Both observers have the **same spectral abscissa**, ln(0.88)/0.02 ≈ −6.39 s⁻¹: it is
the limit of the infinite chain of roots of the neutral equation (roots at
Re s → ln|l₁|/T, Im s ≈ 2πk/T), approached from the left and never attained.  The
remaining (low-frequency) roots lie further left, and the TLO's is even better damped than
the ILO's.  So the exponential decay rate is set by l₁ and T alone — l₃ does not make the
observer converge faster."""
    ),
    new_code_cell(
        """fig, axes = plt.subplots(1, 2, figsize=(11, 4))
oa.plot_roots(res, ax=axes[0], im_max=2700)
oa.plot_roots(res, ax=axes[1], im_max=60)
axes[1].set_xlim(-20, 0)
axes[0].set_title("roots of Δ(s)")
axes[1].set_title("zoom: low-frequency roots");"""
    ),
    new_markdown_cell(
        """## Why the ILO beats the TLO: steady-state accuracy

The transfer from the lumped disturbance to the estimate is $K/(s+q+K)$ with
$K = (l_2 + l_3e^{-sT})/(1-l_1e^{-sT})$.  At DC, $K(0) = (l_2+l_3)/(1-l_1)$: l₃ adds to
the learning loop's DC gain (183 vs 75), so the bias $q(1-l_1)/(q(1-l_1)+l_2+l_3)$ falls
from 17.6 % to 8.0 %."""
    ),
    new_code_cell(
        """table = oa.estimation_error_table((0.0, 0.5, 1.0, 1.5))
print("bias ILO %.1f %%, TLO %.1f %%" % (100 * oa.estimation_bias(16, .88, 9, 13),
                                        100 * oa.estimation_bias(16, .88, 9, 0)))
table.pivot(index="omega", columns="observer", values="error_gain")"""
    ),
    new_code_cell(
        """w = np.logspace(-2, 3.5, 500)
frds = {n: oa.estimation_error_frd(*g, w, name=n) for n, g in {"ILO": ILO, "TLO": TLO}.items()}
oa.plot_estimation_error(frds)
plt.title("|d̃/d|(jω), exact delay");"""
    ),
    new_markdown_cell(
        """A time-domain check with the exact-delay simulator: d_l = 1 + 1.5 sin t.  After the
common transient (decay ≈ e^{−6.39 t}), the ILO error settles at about 8 % of the
disturbance, the TLO's at about 18 %.  A convergence criterion such as "|d̃| below a
fixed threshold" is met much later (or never) by the TLO because of this bias, not because
of a slower decay — which is how the paper's "faster convergence" should be read."""
    ),
    new_code_cell(
        """def dist(t):
    return 1.0 + 1.5 * math.sin(t)

sim = oa.simulate_error_dynamics(16.0, 0.88, 9.0, np.array([13.0, 0.0]), 0.02,
                                 t_final=10.0, N=20, e0=0.0, d=dist)
plt.figure(figsize=(7, 3.5))
for j, name in enumerate(("ILO", "TLO")):
    plt.plot(sim.t, sim.dtilde[:, j], label=name)
plt.xlabel("t [s]")
plt.ylabel("d̃ = d_l − d̂")
plt.legend()
plt.title("estimation error, d_l = 1 + 1.5 sin t");
late = sim.t > 5
print({n: float(np.abs(sim.dtilde[late, j]).max()) for j, n in enumerate(("ILO", "TLO"))})"""
    ),
    new_markdown_cell(
        """## Where the stability boundary lies

Two mechanisms bound the exact stable region: the neutral chain (|l₁| < 1 is necessary,
whatever the other gains) and a real root crossing s = 0, where
Δ(0) = q(1−l₁) + l₂ + l₃ = 0.  The charts show the spectral abscissa (colour), the exact
boundary (black) and the paper's point."""
    ),
    new_code_cell(
        """l1 = np.linspace(-1.2, 1.2, 15)
l3 = np.linspace(-30, 40, 15)
l2 = np.linspace(-20, 40, 15)
c13 = oa.stability_chart("l1", l1, "l3", l3, base=oa.PAPER_ILO, progress=False)
c12_ilo = oa.stability_chart("l1", l1, "l2", l2, base=oa.PAPER_ILO, progress=False)
c12_tlo = oa.stability_chart("l1", l1, "l2", l2, base=oa.PAPER_TLO, progress=False)
fig, axes = plt.subplots(1, 3, figsize=(17, 4.3))
oa.plot_stability_chart(c13, ax=axes[0], marks={"ILO": (0.88, 13), "TLO": (0.88, 0)})
oa.plot_stability_chart(c12_ilo, ax=axes[1], marks={"ILO": (0.88, 9)}, title="ILO (l3 = 13)")
oa.plot_stability_chart(c12_tlo, ax=axes[2], marks={"TLO": (0.88, 9)}, title="TLO (l3 = 0)")
# The s = 0 crossing line q(1 - l1) + l2 + l3 = 0 from the formula, drawn over the charts:
axes[0].plot(l1, -16 * (1 - l1) - 9, "w:", label="Δ(0) = 0")
axes[1].plot(l1, -16 * (1 - l1) - 13, "w:")
axes[2].plot(l1, -16 * (1 - l1), "w:")
for ax in axes:
    ax.set_ylim(ax.get_ylim())"""
    ),
    new_markdown_cell(
        """## How far the paper's conditions (29)–(31) are from the boundary

Reconstructed from the paper (see the docstring of `ftcblocks.observer_analysis`):
k₁ = λ_min(Q) − c₇/2 − a m₂ l₂² > 0, k₂ = 1 − a m₁ l₁² ≥ 0, k₃ = 1 − a m₃ l₃² ≥ 0 with
a = 1 + ζ + 1/(2c₇) > 1 and m₁, m₂, m₃ > 1.  Hence l₂² < λ_min(Q), |l₁| < 1 and |l₃| < 1
are necessary: at the paper's gains k₁ < 16 − 81 and k₃ < 1 − 169, whatever the constants.
A log-space search over c₁…c₇, ζ confirms it."""
    ),
    new_code_cell(
        """rows = []
for name, g in {"ILO": (16, .88, 9, 13), "TLO": (16, .88, 9, 0),
                "small gains": (16, .3, 1, .5)}.items():
    cr = oa.check_sufficient_conditions(*g)
    rows.append({"case": name, "feasible": cr.feasible, "best min(k1,k2,k3)": cr.margin,
                 "k1": cr.k[0], "k2": cr.k[1], "k3": cr.k[2],
                 "violated necessary conditions": "; ".join(cr.necessary_violations)})
pd.DataFrame(rows)"""
    ),
    new_code_cell(
        """zoom = oa.stability_chart("l2", np.linspace(-4, 4, 17), "l3", np.linspace(-1, 1, 17),
                          base=oa.PAPER_ILO, progress=False)
ax = oa.plot_stability_chart(zoom, title="l1 = 0.88: where (29)-(31) can hold (hatched)")
print("points where (29)-(31) hold:", int(zoom.conditions_feasible.sum()),
      "| of them exactly unstable:", int((zoom.conditions_feasible & ~zoom.stable).sum()),
      "| exactly stable points:", int(zoom.stable.sum()), "of", len(zoom))"""
    ),
    new_markdown_cell(
        """The conditions are consistent (wherever they hold, the observer is exactly stable) but
extremely conservative: they require |l₃| < 1 and l₂ < 4 at Q = 16, a sliver of the exact
stable region, far from the paper's own gains (l₂ = 9, l₃ = 13), which are nonetheless
exactly stable with margin 6.39 s⁻¹.

## Sampled-data implementation

With forward Euler at h = T/N and exact shift registers, the characteristic polynomial is
$z^{N+1} + (hq+hl_2-1)z^N - l_1z + l_1(1-hq) + hl_3$.  Its dominant root sits at the
Nyquist frequency (z < 0), and l₁ = 1 — marginal in continuous time — is unstable once
sampled."""
    ),
    new_code_cell(
        """rows = []
for N in (2, 4, 10, 20, 50, 200):
    for name, g in {"ILO": ILO, "TLO": TLO, "ILO l1=1": (16, 1.0, 9, 13, .02)}.items():
        sp = oa.sampled_spectrum(*g, N)
        rows.append({"case": name, "N": N, "h": sp.h, "spectral radius": sp.spectral_radius,
                     "ln(rho)/h": sp.equivalent_rate,
                     "dominant freq / Nyquist": sp.dominant_frequency / sp.nyquist_frequency})
pd.DataFrame(rows).pivot(index="N", columns="case", values="ln(rho)/h")"""
    ),
    new_markdown_cell(
        """## Padé model

The continuous design model replaces both delays by Padé approximants.  Its eigenvalues
converge to the exact roots, the low-frequency ones first; each chain member needs an
order of roughly |s|T."""
    ),
    new_code_cell(
        """tab = oa.pade_convergence(*ILO, orders=(1, 2, 4, 6, 8, 10, 12))
tab.assign(target=tab.target.round(3).astype(str)).pivot(
    index="order", columns="target", values="error")"""
    ),
]


def build(path: Path | None = None) -> Path:
    """Write the notebook (no outputs) and return its path."""
    path = path or Path(__file__).with_name("04_observer_gains.ipynb")
    nb = new_notebook(cells=CELLS)
    nb.metadata["kernelspec"] = {
        "name": "python3",
        "display_name": "Python 3",
        "language": "python",
    }
    nb.metadata["language_info"] = {"name": "python"}
    nbformat.validate(nb)
    nbformat.write(nb, path)
    return path


if __name__ == "__main__":
    print(build())
