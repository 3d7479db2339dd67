"""Old module paths, kept for one release: importing one warns and forwards to the new home.

``ftcblocks.fastsim``, ``ftcblocks.compiled`` (and its ``engine``, ``codegen``, ``cache``)
and ``ftcblocks.simulate`` moved into :mod:`ftcblocks.engines`; the block modules
(``ftcblocks.plant``, ``ftcblocks.observers``, ...) into :mod:`ftcblocks.blocks`.  No file
stays at the old path (so that work on the moved files follows the move); a finder on
``sys.meta_path`` answers the old names instead, with a module that reads its names from the
new modules.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import types
import warnings

#: Old module → (new modules its names are read from, in order; names moved elsewhere).
MOVED: dict[str, tuple[tuple[str, ...], dict[str, str]]] = {
    "ftcblocks.fastsim": (
        ("ftcblocks.engines.core",),
        {
            # engine="fast" is the compiled engine now (the interpreter for Python blocks)
            "simulate_fast": "ftcblocks.engines.api:simulate",
            "simulate_batch": "ftcblocks.engines.api:simulate_batch",
        },
    ),
    "ftcblocks.compiled": (("ftcblocks.engines.compiled", "ftcblocks.engines.cache"), {}),
    "ftcblocks.compiled.engine": (("ftcblocks.engines.compiled",), {}),
    "ftcblocks.compiled.codegen": (("ftcblocks.engines.codegen",), {}),
    "ftcblocks.compiled.cache": (("ftcblocks.engines.cache",), {}),
    "ftcblocks.simulate": (("ftcblocks.engines.api",), {}),
}
# The blocks moved into ftcblocks.blocks.
MOVED.update({
    f"ftcblocks.{name}": ((f"ftcblocks.blocks.{name}",), {})
    for name in ("plant", "rigid_body", "affine_model", "faults", "actuators", "sensors",
                 "sources", "observers", "controllers", "performance", "monitor", "diagnosis")
})  # fmt: skip


class _MovedModule(types.ModuleType):
    """An old module path: every name is looked up in the new modules."""

    def __getattr__(self, name: str):
        if name.startswith("__"):
            raise AttributeError(name)
        targets, renamed = MOVED[self.__name__]
        if name in renamed:
            module, _, attr = renamed[name].partition(":")
            return getattr(importlib.import_module(module), attr)
        for module in targets:
            mod = importlib.import_module(module)
            if hasattr(mod, name):
                return getattr(mod, name)
        raise AttributeError(f"module {self.__name__!r} has no attribute {name!r}")

    def __dir__(self):
        targets, renamed = MOVED[self.__name__]
        names = set(renamed)
        for module in targets:
            names |= set(getattr(importlib.import_module(module), "__all__", ()))
        return sorted(names)


class _Loader(importlib.abc.Loader):
    def create_module(self, spec):
        return _MovedModule(spec.name)

    def exec_module(self, module):
        targets, _ = MOVED[module.__name__]
        warnings.warn(
            f"{module.__name__} is deprecated: its names moved to {', '.join(targets)} "
            "(the old path works for one release)",
            DeprecationWarning,
            stacklevel=_caller_level(),
        )
        # Names of the old package's submodules, so that ``ftcblocks.compiled.cache``
        # resolves as an attribute too.
        if any(other.startswith(module.__name__ + ".") for other in MOVED):
            module.__path__ = []


class _Finder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path=None, target=None):
        if fullname not in MOVED:
            return None
        return importlib.machinery.ModuleSpec(
            fullname, _Loader(), is_package=any(o.startswith(fullname + ".") for o in MOVED)
        )


def _caller_level() -> int:
    """``stacklevel`` of the first frame outside the import machinery and this module."""
    frame, level = sys._getframe(1), 1
    while frame is not None and (
        frame.f_code.co_filename.startswith("<frozen importlib")
        or frame.f_code.co_filename == __file__
    ):
        frame, level = frame.f_back, level + 1
    return level


def install() -> None:
    """Put the finder on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.insert(0, _Finder())
