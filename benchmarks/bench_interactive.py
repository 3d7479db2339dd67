"""Cost of one slider change of the design explorer (warm), side by side with its parts.

    python benchmarks/bench_interactive.py [--repeats 20]

Prints medians of: the re-simulation and line update of one slider change (10 s on the
compiled engine, margins off), the picture the widget shows after it, blitted over the
saved background (the usual case) and drawn in full (when an axes changes its limits), and
how many of the benchmark's slider moves needed a full draw.  The target is what the user
waits for, update + picture, under 100 ms warm.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

CPU = {}


def _median(fn, repeats: int) -> float:
    """Median wall time of ``fn``; its median CPU time is kept in ``CPU`` (robust to a
    shared machine's load, where wall times stretch with the number of busy processes)."""
    times, cpu = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        fn()
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    wall = statistics.median(times)
    CPU[wall] = statistics.median(cpu)
    return wall


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--t-final", type=float, default=10.0)
    args = parser.parse_args(argv)

    from ftcblocks.interactive import DesignExplorer

    ex = DesignExplorer(t_final=args.t_final, throttle=0.0, margins=False)
    # Moves of Λ₂ around the paper's value, as a user sweeping one slider would make.
    values = iter(np.tile(np.linspace(8.0, 14.0, 7), 1000))
    ex.set("controller.lambda2", next(values))  # warm
    update = _median(lambda: ex.set("controller.lambda2", next(values)), args.repeats)

    ex.widget()  # from here every slider change also redraws the widget's picture
    ex._image = None  # time the picture apart from the update below
    ex.picture(full=True)
    full_before = ex.full_redraws

    def move_then_picture():
        ex.set("controller.lambda2", next(values))
        return ex.picture()

    both = _median(move_then_picture, args.repeats)
    full_moves = ex.full_redraws - full_before
    blit = _median(ex.picture, args.repeats)
    full = _median(lambda: ex.picture(full=True), max(3, args.repeats // 4))

    def row(name, wall, note=""):
        print(f"  {name:<40}{1e3 * wall:8.1f} ms wall {1e3 * CPU[wall]:8.1f} ms CPU  {note}")

    print(f"horizon {args.t_final:g} s, {args.repeats} repeats, medians:")
    row("update (re-simulation + line data)", update)
    row("picture, blitted over the background", blit)
    row("picture, full draw (limits changed)", full, f"({full / blit:.1f}x the blit)")
    row("one slider move as the user sees it", both, "(target < 100 ms)")
    print(f"  moves that needed a full draw: {full_moves} of {args.repeats}")


if __name__ == "__main__":
    main()
