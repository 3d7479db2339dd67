"""Start-up benchmark: warm and cold ``ftcblocks simulate`` and ``reproduce`` vs ``import control``.

Every figure is a whole process (start-up included), timed from outside, in turn within
each repeat so that a machine whose speed drifts still gives meaningful ratios:

- ``python -c "import control"``: the floor any python-control user pays;
- ``ftcblocks simulate`` warm: numba's cache and the compiled-diagram cache filled (by a
  warm-up run that is not counted);
- ``ftcblocks simulate`` cold: both caches empty, as on a fresh machine;
- ``ftcblocks reproduce`` warm and cold, likewise.

The caches are emptied here, not assumed: every process gets its own ``NUMBA_CACHE_DIR``,
``FTCBLOCKS_CACHE_DIR`` and ``XDG_CACHE_HOME`` under a temporary folder; a cold run gets
fresh, empty ones, a warm run the ones its warm-up filled.  (numba writes its cache next to
the sources unless ``NUMBA_CACHE_DIR`` is set, so setting it is what makes a run cold.)
matplotlib's font cache is kept (``MPLCONFIGDIR``, one folder for every run): it is
matplotlib's, built once per machine.

Targets (medians of the ratios taken repeat by repeat): warm simulate <= 2x ``import
control``; cold simulate <= 2x warm simulate; cold reproduce <= 1.5x warm reproduce.  Each
is printed for wall time and for CPU time (user + sys of the process and its children), the
figure that the other jobs of a shared machine do not inflate.

Usage::

    PYTHONPATH=. python benchmarks/bench_startup.py                    # 3 repeats
    PYTHONPATH=. python benchmarks/bench_startup.py --repeats 5
    PYTHONPATH=. python benchmarks/bench_startup.py --no-reproduce     # simulate only
    PYTHONPATH=. python benchmarks/bench_startup.py --reproduce-args=--quick

A full cold ``reproduce`` takes minutes on a slow machine: the repeats multiply it.  The
machine may be shared: read the medians and the ratios, and rerun when in doubt.
"""

from __future__ import annotations

import argparse
import os
import resource
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: (figure, numerator, denominator, target ratio).
TARGETS = (
    ("warm simulate / import control", "simulate warm", "import control", 2.0),
    ("cold simulate / warm simulate", "simulate cold", "simulate warm", 2.0),
    ("cold reproduce / warm reproduce", "reproduce cold", "reproduce warm", 1.5),
)


def _caches(folder: Path) -> dict[str, str]:
    folder.mkdir(parents=True, exist_ok=True)
    return {
        "NUMBA_CACHE_DIR": str(folder / "numba"),
        "FTCBLOCKS_CACHE_DIR": str(folder / "compiled"),
        "XDG_CACHE_HOME": str(folder / "xdg"),
    }


def _cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _run(argv: list[str], caches: dict[str, str]) -> tuple[float, float]:
    """(wall, CPU) seconds of one process; CPU (user + sys) is what a shared machine's load
    does not inflate."""
    env = {**os.environ, **caches, "MPLBACKEND": "Agg"}
    cpu, start = _cpu(), time.perf_counter()
    proc = subprocess.run(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    elapsed = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"{shlex.join(argv)} failed ({proc.returncode}): {proc.stderr[-2000:]}")
    return elapsed, _cpu() - cpu


def _line(name: str, values: list[float]) -> str:
    return (
        f"{name:<16} median {statistics.median(values):7.1f} s"
        f"   (min {min(values):.1f}, max {max(values):.1f}, n = {len(values)})"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="counted repeats (default 3)")
    parser.add_argument(
        "--no-reproduce", action="store_true", help="time import control and simulate only"
    )
    parser.add_argument("--simulate-args", default="", help="extra arguments of ftcblocks simulate")
    parser.add_argument(
        "--reproduce-args", default="", help="extra arguments of ftcblocks reproduce"
    )
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")
    py = sys.executable
    with tempfile.TemporaryDirectory(prefix="ftcblocks-startup-") as tmp:
        root = Path(tmp)
        out = root / "out"
        commands = {
            "import control": [py, "-c", "import control"],
            "simulate": [
                py,
                "-m",
                "ftcblocks",
                "simulate",
                "--out",
                str(out / "simulate"),
                *shlex.split(args.simulate_args),
            ],  # fmt: skip
        }
        if not args.no_reproduce:
            commands["reproduce"] = [py, "-m", "ftcblocks", "reproduce",
                                     "--out", str(out / "reproduce"),
                                     *shlex.split(args.reproduce_args)]  # fmt: skip
        # matplotlib's font cache (built on a first import, under XDG_CACHE_HOME otherwise)
        # is not ftcblocks' to empty: one folder for every run, filled by the warm-up.
        os.environ["MPLCONFIGDIR"] = str(root / "matplotlib")
        warm = _caches(root / "warm")
        print("warm-up (not counted): filling the warm caches ...", flush=True)
        for argv_ in commands.values():
            _run(argv_, warm)
        times: dict[str, list[tuple[float, float]]] = {}
        for k in range(args.repeats):
            row = {"import control": _run(commands["import control"], warm)}
            for name in ("simulate", "reproduce"):
                if name not in commands:
                    continue
                row[f"{name} warm"] = _run(commands[name], warm)
                row[f"{name} cold"] = _run(commands[name], _caches(root / f"cold-{name}-{k}"))
            for key, value in row.items():
                times.setdefault(key, []).append(value)
            cells = [f"{n} {w:.1f} s ({c:.1f} s CPU)" for n, (w, c) in row.items()]
            print(f"repeat {k + 1}: " + ", ".join(cells), flush=True)
    for j, kind in enumerate(("wall", "CPU (user + sys)")):
        print(f"\n{kind}:")
        for name, values in times.items():
            print(_line(name, [v[j] for v in values]))
        for label, num, den, target in TARGETS:
            if num not in times or den not in times:
                continue
            ratios = [a[j] / b[j] for a, b in zip(times[num], times[den], strict=True)]
            median = statistics.median(ratios)
            verdict = "met" if median <= target else "MISSED"
            print(f"{label:<32} median {median:5.2f}  (target <= {target:g}: {verdict})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
