"""Benchmark of ``ftcblocks margins`` against a warm ``ftcblocks reproduce``, side by side.

Both commands are run as whole processes (start-up included), in turn: one warm-up of each
(not counted: it fills the compiled and numba caches), then ``--repeats`` pairs
margins, reproduce, margins, reproduce, ...  The ratio is taken pair by pair, so a machine
whose speed drifts during the run still gives a meaningful ratio.  Prints each command's
wall-time and CPU-time (user + sys) median (min, max), each pair's ratios and the median
ratios; the target is a ratio of at most 1.

Usage::

    PYTHONPATH=. python benchmarks/bench_cli.py                 # 3 pairs
    PYTHONPATH=. python benchmarks/bench_cli.py --repeats 5

The machine may be shared: read the medians and the ratio, and rerun when in doubt.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time


def _cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _run(args: list[str], out: str) -> tuple[float, float]:
    """(wall, CPU) seconds; CPU (user + sys) is what a shared machine's load does not inflate."""
    cpu, start = _cpu(), time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "ftcblocks", *args, "--out", out],
        check=True,
        stdout=subprocess.DEVNULL,
        env=os.environ.copy(),
    )
    return time.perf_counter() - start, _cpu() - cpu


def _line(name: str, values: list[float]) -> str:
    return (
        f"{name:<22} median {statistics.median(values):7.1f} s"
        f"   (min {min(values):.1f}, max {max(values):.1f}, n = {len(values)})"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="counted pairs (default 3)")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")
    margins, reproduce = ["margins"], ["reproduce"]
    with tempfile.TemporaryDirectory() as tmp:
        m_out, r_out = os.path.join(tmp, "margins"), os.path.join(tmp, "reproduce")
        print("warm-up (not counted) ...", flush=True)
        _run(margins, m_out)
        _run(reproduce, r_out)
        tm, tr = [], []
        for k in range(args.repeats):
            tm.append(_run(margins, m_out))
            tr.append(_run(reproduce, r_out))
            (mw, mc), (rw, rc) = tm[-1], tr[-1]
            print(f"pair {k + 1}: margins {mw:.1f} s ({mc:.1f} s CPU), reproduce {rw:.1f} s "
                  f"({rc:.1f} s CPU), ratio {mw / rw:.2f} ({mc / rc:.2f} CPU)",
                  flush=True)  # fmt: skip
    for j, kind in enumerate(("wall", "CPU (user + sys)")):
        print(f"\n{kind}:")
        print(_line("ftcblocks margins", [v[j] for v in tm]))
        print(_line("ftcblocks reproduce", [v[j] for v in tr]))
        ratios = [a[j] / b[j] for a, b in zip(tm, tr, strict=True)]
        print(f"ratio margins / reproduce: median {statistics.median(ratios):.2f} (target <= 1)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
