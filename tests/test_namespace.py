"""Tests of the top-level namespace (ftcblocks/__init__.py)."""

import os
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


#: Run in a fresh process: every numba function and ufunc the imports defined, and what was
#: compiled for it (or, for an eagerly typed ufunc, that it exists at all).
_COMPILED_AT_IMPORT = """
import sys
import numpy as np
import ftcblocks, ftcblocks.blocks.performance, ftcblocks.blocks.observers
from numba.core.dispatcher import Dispatcher
from numba.np.ufunc.dufunc import DUFunc

found, compiled = 0, []
for name, module in list(sys.modules.items()):
    if not name.startswith("ftcblocks"):
        continue
    for attr, obj in vars(module).items():
        if isinstance(obj, Dispatcher):
            found += 1
            if obj.signatures:
                compiled.append(f"{name}.{attr}: {obj.signatures}")
        elif isinstance(obj, DUFunc):
            found += 1
            if obj.types:
                compiled.append(f"{name}.{attr}: {obj.types}")
        elif isinstance(obj, np.ufunc) and getattr(np, obj.__name__, None) is not obj:
            found += 1  # numba.vectorize with signatures: built (compiled) at definition
            compiled.append(f"{name}.{attr}: {obj.types}")
print(found, compiled)
"""


def test_import_compiles_nothing(tmp_path):
    # With an empty numba cache (a fresh machine), so that nothing is merely loaded either.
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    proc = subprocess.run(
        [sys.executable, "-c", _COMPILED_AT_IMPORT],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr
    found, _, compiled = proc.stdout.strip().partition(" ")
    assert int(found) > 10  # the kernels and ufuncs of those modules were seen
    assert compiled == "[]"


@pytest.mark.parametrize(
    "imports",
    [
        "import ftcblocks\n",
        "import ftcblocks\nfrom ftcblocks.simulate import trajectory_frame\n",
        "import ftcblocks\nimport ftcblocks.simulate\n",
        "import ftcblocks\nfrom ftcblocks import simulate as sim\n",
        "import ftcblocks.engines.api\nimport ftcblocks\n",
    ],
)
def test_simulate_is_a_plain_function(imports):
    # However the old module path is reached first, ftcblocks.simulate stays the function:
    # help() shows its docstring, and it pickles by reference.
    out = _run(
        "import warnings\nwarnings.simplefilter('ignore', DeprecationWarning)\n"
        + imports
        + "import inspect, pickle, types\n"
        "from ftcblocks.engines.api import simulate\n"
        "f = ftcblocks.simulate\n"
        "assert isinstance(f, types.FunctionType) and f is simulate\n"
        "assert f.__doc__.startswith('Simulate an assembled loop')\n"
        "assert pickle.loads(pickle.dumps(f)) is f\n"
        "assert 'engine' in inspect.signature(f).parameters\n"
        "print('ok')"
    )
    assert out == "ok"


OLD_PATHS = [
    ("ftcblocks.simulate", ("simulate", "trajectory_frame", "simulate_batch", "time_grid")),
    ("ftcblocks.fastsim", ("simulate_fast", "simulate_batch", "BatchResult", "get_flat")),
    ("ftcblocks.compiled", ("compile_diagram", "compilable", "CompiledFallbackWarning")),
    ("ftcblocks.compiled.cache", ("cache_dir", "load_source", "source_key")),
    ("ftcblocks.compiled.codegen", ("plan_diagram", "generate_source")),
    ("ftcblocks.compiled.engine", ("simulate_compiled", "simulate_batch")),
]


@pytest.fixture(scope="module")
def old_path_imports() -> dict:
    """Each old path imported in turn in one fresh interpreter (a package before its
    modules, as a user's code would reach them): its DeprecationWarnings and whether the
    names it forwards are callable.  One process for all: each costs seconds of imports."""
    code = ["import warnings"]
    for old, names in OLD_PATHS:
        code += [
            "with warnings.catch_warnings(record=True) as caught:",
            "    warnings.simplefilter('always')",
            f"    from {old} import {', '.join(names)}",
            f"print({old!r}, sum(issubclass(w.category, DeprecationWarning) and"
            f" str(w.message).startswith('{old} is deprecated') for w in caught),"
            f" all(callable(n) for n in ({', '.join(names)},)))",
        ]
    lines = _run("\n".join(code)).splitlines()
    return {line.split()[0].strip("'"): line.split()[1:] for line in lines}


@pytest.mark.parametrize(("old", "names"), OLD_PATHS)
def test_old_module_paths_warn_and_forward(old, names, old_path_imports):
    assert old_path_imports[old] == ["1", "True"]


def test_version_matches_pyproject():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert ftcblocks.__version__ == meta["version"]


def test_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'paper_lop'"):
        ftcblocks.paper_lop  # noqa: B018


def test_dir_lists_the_lazy_names():
    assert {"paper_loop", "simulate", "__version__"} <= set(dir(ftcblocks))
