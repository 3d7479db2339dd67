"""The build-time compilation of the standard diagrams (ftcblocks.engines.prebuild)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ftcblocks.engines import cache, prebuild
from ftcblocks.engines.cache import load_source, source_key

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    ("value", "enabled"),
    [(None, True), ("1", True), ("on", True), ("YES", True), ("0", False), ("off", False),
     (" no ", False), ("false", False)],
)  # fmt: skip
def test_prebuild_switch(value, enabled):
    environ = {} if value is None else {prebuild.PREBUILD_ENV: value}
    assert prebuild.prebuild_enabled(environ) is enabled


def test_prebuild_switch_refuses_other_values():
    with pytest.raises(ValueError, match="FTCBLOCKS_PREBUILD='maybe'.*0/off/no/false"):
        prebuild.prebuild_enabled({prebuild.PREBUILD_ENV: "maybe"})


def test_prebuild_refuses_a_numba_cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "numba"))
    with pytest.raises(ValueError, match="NUMBA_CACHE_DIR is set.*unset it"):
        prebuild.prebuild(tmp_path / "out")


def _ship(folder: Path, source: str, text: str | None = None) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"ftcblocks_diagram_{source_key(source)}.py"
    path.write_text(source if text is None else text)
    return path


def test_a_shipped_diagram_is_imported_before_the_cache(tmp_path, monkeypatch):
    shipped_dir, user_dir = tmp_path / "shipped", tmp_path / "user"
    monkeypatch.setattr(cache, "prebuilt_dir", lambda: shipped_dir)
    monkeypatch.setenv(cache.CACHE_ENV, str(user_dir))
    source = "VALUE = 'shipped-first'\n"
    shipped = _ship(shipped_dir, source)
    module = load_source(source)
    assert module.VALUE == "shipped-first"
    assert Path(module.__file__) == shipped
    assert not list(user_dir.glob("ftcblocks_diagram_*.py"))  # nothing written for it


def test_a_shipped_file_with_other_text_is_not_used(tmp_path, monkeypatch):
    shipped_dir, user_dir = tmp_path / "shipped", tmp_path / "user"
    monkeypatch.setattr(cache, "prebuilt_dir", lambda: shipped_dir)
    monkeypatch.setenv(cache.CACHE_ENV, str(user_dir))
    source = "VALUE = 'the cache'\n"
    _ship(shipped_dir, source, text="VALUE = 'tampered'\n")
    module = load_source(source)
    assert module.VALUE == "the cache"
    assert Path(module.__file__).parent == user_dir


_COUNT_COMPILES = """
import sys
from numba.core import event
compiled = []
class Count(event.Listener):
    def on_start(self, ev):
        compiled.append(ev.data['dispatcher'])
    def on_end(self, ev):
        pass
event.register('numba:compile', Count())
from ftcblocks.paper import paper_loop
from ftcblocks.engines.api import simulate
resp = simulate(paper_loop(observer=sys.argv[1], controller=sys.argv[2]), 0.5)
import numpy as np
np.save(sys.argv[3], resp.outputs)
print(len(compiled))
"""


@pytest.mark.slow
def test_a_prebuilt_package_compiles_nothing_and_runs_the_same(tmp_path):
    # A copy of the package as the build leaves it: the prebuild run on it, as setup.py does.
    site = tmp_path / "site"
    shutil.copytree(REPO / "ftcblocks", site / "ftcblocks",
                    ignore=shutil.ignore_patterns("__pycache__", "_prebuilt"))  # fmt: skip
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_CACHE_DIR", "FTCBLOCKS_CACHE_DIR", "PYTHONPATH")}  # fmt: skip
    env.update(PYTHONPATH=str(site), MPLBACKEND="Agg")
    build = [sys.executable, "-m", "ftcblocks.engines.prebuild",
             "--out", str(site / "ftcblocks" / "_prebuilt")]  # fmt: skip
    subprocess.run(build, env=env, cwd=tmp_path, check=True, capture_output=True)
    assert len(list((site / "ftcblocks" / "_prebuilt").glob("ftcblocks_diagram_*.py"))) == 4
    # Run time: empty user caches, numba reading next to the sources (as installed).
    env[cache.CACHE_ENV] = str(tmp_path / "user")
    script = tmp_path / "count.py"
    script.write_text(_COUNT_COMPILES)
    prebuilt_out, fresh_out = tmp_path / "prebuilt.npy", tmp_path / "fresh.npy"
    run = [sys.executable, str(script), "tlo", "backstepping", str(prebuilt_out)]
    compiles = subprocess.run(run, env=env, cwd=tmp_path, check=True, capture_output=True,
                              text=True).stdout.split()[-1]  # fmt: skip
    assert compiles == "0"
    assert not list((tmp_path / "user").glob("ftcblocks_diagram_*.py"))
    # The same run compiled on the spot (the source tree, its own empty caches).
    fresh_env = {**env, "PYTHONPATH": str(REPO), "NUMBA_CACHE_DIR": str(tmp_path / "numba"),
                 cache.CACHE_ENV: str(tmp_path / "fresh")}  # fmt: skip
    run[-1] = str(fresh_out)
    compiles = subprocess.run(run, env=fresh_env, cwd=tmp_path, check=True,
                              capture_output=True, text=True).stdout.split()[-1]  # fmt: skip
    assert int(compiles) > 0
    np.testing.assert_array_equal(np.load(prebuilt_out), np.load(fresh_out))
