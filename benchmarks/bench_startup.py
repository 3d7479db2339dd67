"""Start-up benchmark: warm and cold ``ftcblocks simulate`` and ``reproduce`` vs ``import control``.

The package is timed as ``pip install`` leaves it: the benchmark builds its wheel twice,
with the build-time compilation of the standard diagrams (:mod:`ftcblocks.engines.prebuild`)
and without it (``FTCBLOCKS_PREBUILD=0``), timing both builds, and runs each command from
a fresh unpacking of a wheel (``PYTHONPATH``; the working directory is a temporary folder,
so the source tree is never imported).  Every figure is a whole process (start-up
included), timed from outside, in turn within each repeat so that a machine whose speed
drifts still gives meaningful ratios:

- ``python -c "import control"``: the floor any python-control user pays;
- ``ftcblocks simulate`` warm: an unpacked wheel whose caches a warm-up run (not counted)
  filled;
- ``ftcblocks simulate`` cold: a fresh unpacking of the wheel and empty caches, as right
  after ``pip install`` on a fresh machine; once with the prebuilt wheel ("cold"), once
  with the plain one ("cold, not prebuilt": every kernel and diagram compiled on the spot);
- ``ftcblocks reproduce`` warm and cold, likewise.

The caches are emptied here, not assumed: every process gets its own
``FTCBLOCKS_CACHE_DIR`` and ``XDG_CACHE_HOME`` under a temporary folder, and
``NUMBA_CACHE_DIR`` unset, so numba reads and writes next to the unpacked sources, as it
does in an installed package; a cold run's unpacking is fresh.  matplotlib's font cache is
kept (``MPLCONFIGDIR``, one folder for every run): it is matplotlib's, built once per
machine.

Targets (medians of the ratios taken repeat by repeat): warm simulate <= 2x ``import
control``; cold simulate <= 2x warm simulate; cold reproduce <= 1.5x warm reproduce.  Each
is printed for wall time and for CPU time (user + sys of the process and its children), the
figure that the other jobs of a shared machine do not inflate.  The build times say what
the prebuilt wheel costs at install instead.

Usage::

    python benchmarks/bench_startup.py                    # 3 repeats
    python benchmarks/bench_startup.py --repeats 5
    python benchmarks/bench_startup.py --no-reproduce     # simulate only
    python benchmarks/bench_startup.py --reproduce-args=--quick

A full cold ``reproduce`` takes about a minute on a slow machine: the repeats multiply it.
The machine may be shared: read the medians and the ratios, and rerun when in doubt.
"""

from __future__ import annotations

import argparse
import itertools
import os
import resource
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

#: (figure, numerator, denominator, target ratio).
TARGETS = (
    ("warm simulate / import control", "simulate warm", "import control", 2.0),
    ("cold simulate / warm simulate", "simulate cold", "simulate warm", 2.0),
    ("cold reproduce / warm reproduce", "reproduce cold", "reproduce warm", 1.5),
    ("(not prebuilt) cold / warm simulate", "simulate cold, not prebuilt", "simulate warm", 2.0),
    ("(not prebuilt) cold / warm reproduce", "reproduce cold, not prebuilt", "reproduce warm", 1.5),
)

REPO = Path(__file__).resolve().parents[1]


def _caches(folder: Path, site: Path | None = None) -> dict[str, str]:
    """Empty cache folders under ``folder``; the package from ``site`` (an unpacked wheel)."""
    folder.mkdir(parents=True, exist_ok=True)
    env = {
        "FTCBLOCKS_CACHE_DIR": str(folder / "compiled"),
        "XDG_CACHE_HOME": str(folder / "xdg"),
    }
    if site is not None:
        env["PYTHONPATH"] = str(site)
    return env


def _build_wheel(out: Path, *, prebuild: bool) -> tuple[Path, float, float]:
    """(wheel, wall s, CPU s) of ``pip wheel`` on this repository."""
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "PYTHONPATH")}
    env["FTCBLOCKS_PREBUILD"] = "1" if prebuild else "0"
    argv = [sys.executable, "-m", "pip", "wheel", str(REPO), "--no-deps", "-q", "-w", str(out)]
    cpu, start = _cpu(), time.perf_counter()
    proc = subprocess.run(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    elapsed = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"{shlex.join(argv)} failed: {proc.stderr[-2000:]}")
    (wheel,) = out.glob("ftcblocks-*.whl")
    return wheel, elapsed, _cpu() - cpu


def _unpack(wheel: Path, site: Path) -> Path:
    with zipfile.ZipFile(wheel) as z:
        z.extractall(site)
    return site


def _cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _run(argv: list[str], caches: dict[str, str]) -> tuple[float, float]:
    """(wall, CPU) seconds of one process; CPU (user + sys) is what a shared machine's load
    does not inflate."""
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "PYTHONPATH")}
    caches = dict(caches)
    cwd = caches.pop("cwd", None)
    env.update(caches, MPLBACKEND="Agg")
    cpu, start = _cpu(), time.perf_counter()
    proc = subprocess.run(
        argv, env=env, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    elapsed = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"{shlex.join(argv)} failed ({proc.returncode}): {proc.stderr[-2000:]}")
    return elapsed, _cpu() - cpu


def _line(name: str, values: list[float]) -> str:
    return (
        f"{name:<28} median {statistics.median(values):7.1f} s"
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
        wheels, builds = {}, {}
        for prebuild in (True, False):
            label = "prebuilt" if prebuild else "not prebuilt"
            print(f"building the {label} wheel ...", flush=True)
            wheel, wall, cpu = _build_wheel(root / f"wheel-{label}", prebuild=prebuild)
            wheels[prebuild], builds[label] = wheel, (wall, cpu)
            print(f"  pip wheel ({label}): {wall:.1f} s ({cpu:.1f} s CPU)", flush=True)
        commands = {
            "import control": [py, "-c", "import control"],
            "simulate": [py, "-m", "ftcblocks", "simulate", "--out", str(out / "simulate"),
                         *shlex.split(args.simulate_args)],
        }  # fmt: skip
        if not args.no_reproduce:
            commands["reproduce"] = [py, "-m", "ftcblocks", "reproduce",
                                     "--out", str(out / "reproduce"),
                                     *shlex.split(args.reproduce_args)]  # fmt: skip
        # matplotlib's font cache (built on a first import, under XDG_CACHE_HOME otherwise)
        # is not ftcblocks' to empty: one folder for every run, filled by the warm-up.
        os.environ["MPLCONFIGDIR"] = str(root / "matplotlib")
        work = root / "cwd"
        work.mkdir()

        fresh = itertools.count()

        def env_for(name: str, prebuilt: bool | None) -> dict[str, str]:
            # prebuilt None: the warm install; otherwise a fresh unpacking of that wheel
            if prebuilt is None:
                return {**warm, "cwd": str(work)}
            folder = root / f"cold-{name}-{next(fresh)}"
            site = _unpack(wheels[prebuilt], folder / "site")
            return {**_caches(folder, site), "cwd": str(work)}

        warm = _caches(root / "warm", _unpack(wheels[True], root / "warm" / "site"))
        print("warm-up (not counted): filling the warm caches ...", flush=True)
        for argv_ in commands.values():
            _run(argv_, env_for("warm", None))
        times: dict[str, list[tuple[float, float]]] = {}
        for k in range(args.repeats):
            row = {"import control": _run(commands["import control"], env_for("", None))}
            for name in ("simulate", "reproduce"):
                if name not in commands:
                    continue
                row[f"{name} warm"] = _run(commands[name], env_for(name, None))
                row[f"{name} cold"] = _run(commands[name], env_for(name, True))
                row[f"{name} cold, not prebuilt"] = _run(commands[name], env_for(name, False))
            for key, value in row.items():
                times.setdefault(key, []).append(value)
            cells = [f"{n} {w:.1f} s ({c:.1f} s CPU)" for n, (w, c) in row.items()]
            print(f"repeat {k + 1}: " + ", ".join(cells), flush=True)
    print("\nbuild (what the prebuilt wheel costs at install):")
    for label, (wall, cpu) in builds.items():
        print(f"  pip wheel, {label:<13} {wall:7.1f} s wall, {cpu:7.1f} s CPU")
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
            print(f"{label:<38} median {median:5.2f}  (target <= {target:g}: {verdict})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
