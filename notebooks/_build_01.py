"""Generate notebooks/01_closed_loop.ipynb (run: python notebooks/_build_01.py)."""

from pathlib import Path

import nbformat as nbf

cells = [
    nbf.v4.new_markdown_cell(
        "# 01 — The paper's closed loop from blocks\n\n"
        "Build the loop of Chen et al. (2025) from ftcblocks blocks, simulate it in the faithful "
        "sampled-data model (exact observer delay, true `sgn`, h = 1 ms), check the tracking "
        "errors against their prescribed bounds, then swap the improved learning observer (ILO) "
        "for the traditional one (TLO) and compare."
    ),
    nbf.v4.new_code_cell(
        "import matplotlib.pyplot as plt\n"
        "import numpy as np\n"
        "import pandas as pd\n\n"
        "from ftcblocks.loop import paper_loop\n"
        "from ftcblocks.metrics import signal_block, tracking_metrics\n"
        "from ftcblocks.simulate import simulate, trajectory_frame\n\n"
        "ENGINE = 'fast'  # the flattened simulator; 'control' gives the same answers, slower"
    ),
    nbf.v4.new_markdown_cell(
        "## One call builds the loop\n`paper_loop` interconnects plant, actuator fault, "
        "observer, controller, reference, disturbance and a monitor by signal name with "
        "`control.interconnect`. Each block is an ordinary python-control system."
    ),
    nbf.v4.new_code_cell(
        "loop = paper_loop('paper', observer='ilo', controller='ppb', timebase='sampled', h=1e-3)\n"
        "print(loop.ftc.scenario.description)\n"
        "print({role: sys.name for role, sys in loop.ftc.blocks.items()})\n"
        "print(loop.nstates, 'states;', loop.noutputs, 'outputs, e.g.', loop.output_labels[:6])"
    ),
    nbf.v4.new_code_cell(
        "ilo = trajectory_frame(simulate(loop, 20.0, engine=ENGINE))\n"
        "ilo[['time', 'e[0]', 'e[1]', 'e[2]', 'bound[0]']].iloc[::4000]"
    ),
    nbf.v4.new_markdown_cell("## Tracking errors inside their prescribed bounds"),
    nbf.v4.new_code_cell(
        "fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)\n"
        "for i, (ax, name) in enumerate(zip(axes, ['roll', 'pitch', 'yaw'])):\n"
        "    ax.plot(ilo['time'], ilo[f'e[{i}]'], 'r', label='$e_1$ (PPB, ILO)')\n"
        "    ax.plot(ilo['time'], ilo[f'bound_hi[{i}]'], 'k--', lw=1, label='bound')\n"
        "    ax.plot(ilo['time'], ilo[f'bound_lo[{i}]'], 'k--', lw=1)\n"
        "    ax.set_ylabel(f'{name} error [rad]')\n"
        "axes[0].legend(); axes[-1].set_xlabel('time [s]'); fig.tight_layout()"
    ),
    nbf.v4.new_code_cell(
        "m = tracking_metrics(ilo, window=(10.0, 20.0))\n"
        "assert m['bound_held']['value'], 'the PPB loop must stay inside its bound'\n"
        "print('RMSE over [10, 20] s [rad]:', np.round(m['rmse']['value'], 5))\n"
        "print('smallest margin to the bound [rad]:', np.round(m['min_margin']['value'], 4))"
    ),
    nbf.v4.new_markdown_cell(
        "## Swap the observer: TLO (l₃ = 0)\nOne argument changes the architecture. The "
        "lumped disturbance d_l = JΔu + J(Λ−I)u + d is output by the fault block, so each "
        "observer can be judged against the truth. The thick bands are the sgn term's chatter: "
        "the commanded thrust switches at the sample rate, d_l = JΔu + J(Λ − I)u + d switches "
        "with it, and no observer follows a signal at the Nyquist frequency; the slow part of "
        "the error is the observer's bias, about 8 % of d_l for the ILO and 18 % for the TLO."
    ),
    nbf.v4.new_code_cell(
        "tlo = trajectory_frame(simulate(paper_loop(observer='tlo'), 20.0, engine=ENGINE))\n"
        "fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)\n"
        "for i, ax in enumerate(axes):\n"
        "    ax.plot(ilo['time'], ilo[f'd_l[{i}]'] - ilo[f'dhat[{i}]'], 'r--', label='ILO')\n"
        "    ax.plot(tlo['time'], tlo[f'd_l[{i}]'] - tlo[f'dhat[{i}]'], 'b-.', label='TLO')\n"
        "    ax.set_ylabel(f'$\\\\tilde d_{{{i + 1}}}$ [rad/s²]'); ax.set_ylim(-2, 2)\n"
        "axes[0].legend(); axes[-1].set_xlabel('time [s]'); fig.tight_layout()"
    ),
    nbf.v4.new_code_cell(
        "def est_rms(frame, window=(5.0, 20.0)):\n"
        "    t = frame['time'].to_numpy(); k = (t >= window[0]) & (t <= window[1])\n"
        "    err = signal_block(frame, 'd_l') - signal_block(frame, 'dhat')\n"
        "    return np.sqrt(np.mean(err[:, k] ** 2, axis=1))\n\n"
        "table = pd.DataFrame({'ILO': est_rms(ilo), 'TLO': est_rms(tlo)},\n"
        "                     index=['roll', 'pitch', 'yaw'])\n"
        "table.index.name = 'RMS of d_l - dhat over [5, 20] s'\n"
        "assert (table['ILO'] < table['TLO']).all()\n"
        "table"
    ),
    nbf.v4.new_markdown_cell(
        "## The literal fault numbers\nRead as printed (Λ = diag(0.5, 0, 0, 0.3)), thrusters 2 "
        "and 3 deliver nothing and rank(JΛ) = 2: the loop cannot hold the bound. The run stops "
        "and says when, where and by how much, instead of returning NaNs."
    ),
    nbf.v4.new_code_cell(
        "resp = simulate(paper_loop('as-printed'), 5.0, engine=ENGINE, on_violation='truncate')\n"
        "print(resp.violation)"
    ),
]
nb = nbf.v4.new_notebook(
    cells=cells,
    metadata={"kernelspec": {"name": "python3", "display_name": "Python 3", "language": "python"}},
)
nbf.write(nb, Path(__file__).with_name("01_closed_loop.ipynb"))
