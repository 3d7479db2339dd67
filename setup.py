"""Build hook: compile the standard diagrams into the package being built.

The project's metadata is in pyproject.toml; this file only adds the build step of
``ftcblocks/engines/prebuild.py`` (read its docstring): after the sources are copied, the
freshly built package compiles its kernels and the diagrams of the paper's study, so an
install starts warm.  ``FTCBLOCKS_PREBUILD=0`` skips it; a failure only prints a warning
(the package then compiles on first use, as it would without this step).
"""

import importlib.util
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
#: The dependencies compiling a loop imports (installed into the isolated build environment).
_COMPILE_NEEDS = ("numba", "numpy", "scipy", "control", "pandas", "tqdm")


def _prebuild_module():
    # By path: the package's dependencies are not importable while pip asks for them.
    spec = importlib.util.spec_from_file_location(
        "_ftcblocks_prebuild", ROOT / "ftcblocks" / "engines" / "prebuild.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _compile_requirements() -> list:
    if not _prebuild_module().prebuild_enabled():
        return []
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10: no prebuild (the install compiles on first use)
        return []
    with open(ROOT / "pyproject.toml", "rb") as f:
        deps = tomllib.load(f)["project"]["dependencies"]
    return [d for d in deps if re.match(r"[A-Za-z0-9_.-]+", d).group() in _COMPILE_NEEDS]


def _clear_compiled(package: Path) -> None:
    # An earlier build's machine code (build/ is reused) would ship with this one: stale
    # for another source, and shipped even when this build compiles nothing.
    shutil.rmtree(package / "_prebuilt", ignore_errors=True)
    for pattern in ("*.nbi", "*.nbc"):
        for path in package.rglob(f"__pycache__/{pattern}"):
            path.unlink()


class BuildPyWithPrebuilt(build_py):
    """``build_py``, then the standard diagrams compiled in the built package."""

    def run(self):
        super().run()
        lib = Path(self.build_lib).resolve()
        _clear_compiled(lib / "ftcblocks")
        if getattr(self, "editable_mode", False) or not _compile_requirements():
            return
        env = {k: v for k, v in os.environ.items()
               if k not in ("NUMBA_CACHE_DIR", "FTCBLOCKS_CACHE_DIR")}
        env["PYTHONPATH"] = os.pathsep.join([str(lib), env.get("PYTHONPATH", "")]).rstrip(
            os.pathsep
        )
        env["MPLBACKEND"] = "Agg"
        out = lib / "ftcblocks" / "_prebuilt"
        cmd = [sys.executable, "-m", "ftcblocks.engines.prebuild", "--out", str(out)]
        proc = subprocess.run(cmd, env=env, cwd=lib, capture_output=True, text=True)
        if proc.returncode == 0:
            print(proc.stdout.strip())
        else:
            print(
                "warning: ftcblocks could not compile its diagrams at build time; they will "
                f"be compiled on first use ({proc.stderr.strip()[-500:]})",
                file=sys.stderr,
            )


setup(cmdclass={"build_py": BuildPyWithPrebuilt}, setup_requires=_compile_requirements())
