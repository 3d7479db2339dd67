"""Cost of one slider change of the design explorer (warm), side by side with its parts.

    python benchmarks/bench_interactive.py [--repeats 20]

Prints medians of: the whole update (re-simulation of 10 s on the compiled engine, line
data, limits, text; margins off), the simulation alone, and the PNG redraw a widget adds.
The target is an update under 100 ms warm on the developers' machine.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np


def _median(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--t-final", type=float, default=10.0)
    args = parser.parse_args(argv)

    from ftcblocks import simulate_batch
    from ftcblocks.interactive import DesignExplorer

    ex = DesignExplorer(t_final=args.t_final, throttle=0.0, margins=False)
    values = iter(np.tile(np.linspace(5.0, 30.0, 7), 1000))
    ex.set("controller.lambda2", next(values))  # warm

    update = _median(lambda: ex.set("controller.lambda2", next(values)), args.repeats)
    sim = _median(
        lambda: simulate_batch(ex.loop, ex.t_final, n_runs=1, params=ex.params(),
                               signals=ex._signals, output_step=ex.output_step,
                               progress=False),  # fmt: skip
        args.repeats,
    )
    ex.widget()
    png = _median(ex._render, max(3, args.repeats // 4))
    print(f"horizon {args.t_final:g} s, {args.repeats} repeats, medians:")
    print(f"  update (one slider change, no picture): {1e3 * update:8.1f} ms  (target < 100 ms)")
    print(f"  of which the simulation:                {1e3 * sim:8.1f} ms  ({sim / update:.0%})")
    print(f"  PNG redraw for the widget:              {1e3 * png:8.1f} ms")
    print(f"  update + redraw:                        {1e3 * (update + png):8.1f} ms")


if __name__ == "__main__":
    main()
