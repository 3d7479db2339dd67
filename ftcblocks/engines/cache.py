"""The on-disk cache of compiled diagrams.

A diagram's generated source is written to a file in the cache directory whose name is a
hash of the source and of everything the compiled code depends on: the versions of
Python, numpy and numba, and the source text of every module the generated code imports
kernels from and, transitively, of the modules those reach through their globals (numba
inlines the kernels, and its own cache only checks a function's own file).  numba's cache
(``cache=True`` on every generated function) then lives next to it.  A second process
that builds the same diagram imports the file and loads the machine code instead of
compiling it.

The directory is ``$FTCBLOCKS_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/ftcblocks/compiled``
(``~/.cache/ftcblocks/compiled``).  Deleting it is always safe.  Before it, the diagrams
compiled when the package was built are looked up (:mod:`~ftcblocks.engines.prebuild`): a
file there with the same name holds the same source, by construction of the name.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import tempfile
from pathlib import Path

import numba
import numpy as np

__all__ = ["CACHE_ENV", "cache_dir", "prebuilt_dir", "source_key", "load_source"]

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


def prebuilt_dir() -> Path:
    """The directory of the diagrams compiled when the package was built
    (:mod:`~ftcblocks.engines.prebuild`)."""
    return _PACKAGE / "_prebuilt"


def _modules_reached(names) -> list:
    """The modules ``names`` reach through their globals (modules, functions, classes),
    within the top-level packages of ``names``; files only (no builtins)."""
    tops = {n.split(".")[0] for n in names}
    seen, frontier = {}, [sys.modules[n] for n in names if n in sys.modules]
    while frontier:
        mod = frontier.pop()
        if mod.__name__ in seen or not getattr(mod, "__file__", None):
            continue
        seen[mod.__name__] = mod
        for value in vars(mod).values():
            name = value.__name__ if isinstance(value, type(sys)) else None
            if name is None:
                name = getattr(value, "__module__", None)
            if isinstance(name, str) and name.split(".")[0] in tops and name not in seen:
                if name in sys.modules:
                    frontier.append(sys.modules[name])
    return sorted(seen.values(), key=lambda m: m.__name__)


def _fingerprint(modules) -> str:
    digest = hashlib.sha256()
    for mod in _modules_reached(modules):
        digest.update(mod.__name__.encode())
        digest.update(Path(mod.__file__).read_bytes())
    return digest.hexdigest()


def source_key(source: str, modules: tuple = ()) -> str:
    """The cache key of a generated source: a hash of it and of what it depends on.

    Parameters
    ----------
    source : str
        Generated module text.
    modules : tuple of str, optional
        Modules the source imports kernels from.
    """
    digest = hashlib.sha256()
    for part in (source, sys.version, np.__version__, numba.__version__, _fingerprint(modules)):
        digest.update(part.encode())
        digest.update(b"\0")
    return digest.hexdigest()[:24]


def load_source(source: str, modules: tuple = ()):
    """Import a generated module, writing it to the cache directory first if needed.

    Parameters
    ----------
    source : str
        Generated module text.
    modules : tuple of str, optional
        Modules the source imports kernels from (part of the cache key).

    Returns
    -------
    module
        The imported module (one per key and process).
    """
    key = source_key(source, tuple(modules))
    if key in _loaded:
        return _loaded[key]
    name = f"ftcblocks_diagram_{key}"
    shipped = prebuilt_dir() / f"{name}.py"
    if shipped.is_file() and shipped.read_text() == source:
        return _import(name, shipped, key)
    directory = cache_dir()
    try:
        directory.mkdir(parents=True, exist_ok=True)
        writable = os.access(directory, os.W_OK)
    except OSError:
        writable = False
    if not writable:
        # No usable cache: compile in a private directory (nothing persists).
        directory = Path(tempfile.mkdtemp(prefix="ftcblocks-compiled-"))
    path = directory / f"{name}.py"
    if not path.exists() or path.read_text() != source:
        tmp = directory / f".{name}.{os.getpid()}.tmp"
        tmp.write_text(source)
        os.replace(tmp, path)  # atomic: concurrent processes never read half a file
    return _import(name, path, key)


def _import(name: str, path: Path, key: str):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    _loaded[key] = module
    return module
