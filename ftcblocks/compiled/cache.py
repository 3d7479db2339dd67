"""The on-disk cache of compiled diagrams.

A diagram's generated source is written to a file in the cache directory whose name is a
hash of the source and of everything the compiled code depends on (the versions of
Python, numpy and numba, and the source text of the ftcblocks package, whose kernels the
generated code inlines); numba's own cache (``cache=True`` on every generated function)
then lives next to it.  A second process that builds the same diagram imports the file
and loads the machine code instead of compiling it.

The directory is ``$FTCBLOCKS_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/ftcblocks/compiled``
(``~/.cache/ftcblocks/compiled``).  Deleting it is always safe.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import tempfile
from functools import lru_cache
from pathlib import Path

import numba
import numpy as np

__all__ = ["CACHE_ENV", "cache_dir", "source_key", "load_source"]

#: Environment variable naming the cache directory.
CACHE_ENV = "FTCBLOCKS_CACHE_DIR"

_PACKAGE = Path(__file__).resolve().parents[1]
_loaded: dict[str, object] = {}


def cache_dir() -> Path:
    """The directory compiled diagrams are cached in (created on first use)."""
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "ftcblocks" / "compiled"


@lru_cache(maxsize=1)
def _package_fingerprint() -> str:
    # numba's cache only checks a function's own file: a kernel inlined from another
    # module would go stale unnoticed, so any change to the package's source is a new key.
    digest = hashlib.sha256()
    for path in sorted(_PACKAGE.rglob("*.py")):
        digest.update(str(path.relative_to(_PACKAGE)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def source_key(source: str) -> str:
    """The cache key of a generated source: a hash of it and of what it depends on.

    Parameters
    ----------
    source : str
        Generated module text.
    """
    digest = hashlib.sha256()
    for part in (
        source,
        sys.version,
        np.__version__,
        numba.__version__,
        _package_fingerprint(),
    ):
        digest.update(part.encode())
        digest.update(b"\0")
    return digest.hexdigest()[:24]


def load_source(source: str):
    """Import a generated module, writing it to the cache directory first if needed.

    Parameters
    ----------
    source : str
        Generated module text.

    Returns
    -------
    module
        The imported module (one per key and process).
    """
    key = source_key(source)
    if key in _loaded:
        return _loaded[key]
    directory = cache_dir()
    try:
        directory.mkdir(parents=True, exist_ok=True)
        writable = os.access(directory, os.W_OK)
    except OSError:
        writable = False
    if not writable:
        # No usable cache: compile in a private directory (nothing persists).
        directory = Path(tempfile.mkdtemp(prefix="ftcblocks-compiled-"))
    name = f"ftcblocks_diagram_{key}"
    path = directory / f"{name}.py"
    if not path.exists() or path.read_text() != source:
        tmp = directory / f".{name}.{os.getpid()}.tmp"
        tmp.write_text(source)
        os.replace(tmp, path)  # atomic: concurrent processes never read half a file
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    _loaded[key] = module
    return module
