"""Tests of the top-level namespace (ftcblocks/__init__.py)."""

import subprocess
import sys
from pathlib import Path

import pytest

import ftcblocks
from ftcblocks._toml import tomllib

ROOT = Path(__file__).resolve().parents[1]


def _run(code: str) -> str:
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=False
    )
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.strip()


@pytest.mark.parametrize("name", ftcblocks.__all__)
def test_every_public_name_resolves(name):
    value = getattr(ftcblocks, name)
    assert value is not None
    if name == "__version__":
        return
    module = sys.modules[ftcblocks._NAMES[name]]
    if name in ftcblocks._CALLABLE_MODULES:
        assert value is module and callable(value)
    else:
        # The table names the module that defines it (a moved name must update the table).
        assert getattr(module, name) is value


@pytest.mark.parametrize(
    "name",
    [
        "paper_loop",
        "closed_loop",
        "simulate",
        "attitude_plant",
        "learning_observer",
        "ppb_controller",
        "loop_transfers",
        "disk_margin",
        "multiloop_disk_margin",
    ],
)
def test_the_main_names_are_public(name):
    assert name in ftcblocks.__all__ and callable(getattr(ftcblocks, name))


def test_import_is_lazy():
    # Nothing heavy is loaded until a name is used.
    out = _run(
        "import sys, ftcblocks; print(sorted(m for m in ('control', 'scipy', 'matplotlib',"
        " 'pandas', 'numba') if m in sys.modules))"
    )
    assert out == "[]"


@pytest.mark.parametrize(
    "imports",
    [
        "import ftcblocks\nfrom ftcblocks.simulate import trajectory_frame\n",
        "import ftcblocks\nimport ftcblocks.simulate as sim\n",
        "import ftcblocks\nfrom ftcblocks import simulate as sim\n",
        "import ftcblocks\nftcblocks.simulate\n",
    ],
)
def test_simulate_is_the_module_and_calls_the_function(imports):
    # However it is reached first, ftcblocks.simulate is the module (its names work) and
    # calling it runs the function.
    out = _run(
        imports + "import inspect\n"
        "from ftcblocks.simulate import time_grid\n"
        "m = ftcblocks.simulate\n"
        "assert m.time_grid is time_grid\n"
        "assert inspect.signature(m) == inspect.signature(m.simulate)\n"
        "m.simulate = lambda *a, **k: ('called', a, k)\n"
        "print(m(1, engine='x'))"
    )
    assert out == "('called', (1,), {'engine': 'x'})"


def test_version_matches_pyproject():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert ftcblocks.__version__ == meta["version"]


def test_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'paper_lop'"):
        ftcblocks.paper_lop  # noqa: B018


def test_dir_lists_the_lazy_names():
    assert {"paper_loop", "simulate", "__version__"} <= set(dir(ftcblocks))
