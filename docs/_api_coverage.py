"""Which public names of ftcblocks the API reference does not document.

Public: every name in the ``__all__`` of every ftcblocks module.  A name is documented when
the docs describe it under that module, or the same object under another module (a package
re-exporting ``ftcblocks.linear.trim.trim_loop`` as ``ftcblocks.linear.trim_loop`` is covered
by the documentation of ``ftcblocks.linear.trim.trim_loop``).

Used twice with one rule: by ``conf.py`` at the end of the build (the documented names are
the Python domain's objects, so a missing name is a warning and ``sphinx-build -W`` fails),
and by ``tests/test_docs.py`` (the documented names are read from the ``.rst`` directives).
"""

from __future__ import annotations

import importlib
import pkgutil
import re
from collections.abc import Iterable
from pathlib import Path

#: ``__all__`` entries that are not objects to document.
IGNORED = frozenset({"__version__"})


def public_names(package: str = "ftcblocks") -> dict[str, list[str]]:
    """Module name → its ``__all__``, for the package and every module below it."""
    pkg = importlib.import_module(package)
    modules = [package] + [
        info.name for info in pkgutil.walk_packages(pkg.__path__, prefix=f"{package}.")
    ]
    out = {}
    for name in modules:
        names = getattr(importlib.import_module(name), "__all__", None)
        if names:
            out[name] = [n for n in names if n not in IGNORED]
    return out


def _resolve(full: str):
    module, _, name = full.rpartition(".")
    if module.startswith("ftcblocks"):
        try:
            return getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError, ValueError):
            pass
    if full.startswith("ftcblocks"):
        try:
            return importlib.import_module(full)  # a module
        except ImportError:
            pass
    return None


def missing_names(documented: Iterable[str], package: str = "ftcblocks") -> list[str]:
    """Public names (``module.name``) documented neither there nor as the same object elsewhere.

    Parameters
    ----------
    documented : iterable of str
        Fully qualified names the docs describe (``'ftcblocks.paper.paper_loop'``).
    package : str, optional
        Package to check.
    """
    documented = set(documented)
    by_id: dict[int, object] = {}
    by_name: set[tuple[str, int]] = set()
    for full in documented:
        obj = _resolve(full)
        if obj is not None:
            by_id[id(obj)] = obj
            by_name.add((full.rpartition(".")[2], id(obj)))
    missing = []
    for module, names in public_names(package).items():
        mod = importlib.import_module(module)
        for name in names:
            full = f"{module}.{name}"
            if full in documented:
                continue
            obj = getattr(mod, name, None)
            # Small ints and interned strings share identity by accident: a number or a
            # string re-exported counts only under the same name.
            plain = isinstance(obj, (int, float, str))
            if obj is not None and ((name, id(obj)) in by_name if plain else id(obj) in by_id):
                continue
            missing.append(full)
    return missing


_DIRECTIVE = re.compile(
    r"^\.\. (automodule|autofunction|autoclass|autodata|autoexception|py:data|py:function|"
    r"py:class)::\s*(\S+)\s*$"
)
_OPTION = re.compile(r"^\s+:([\w-]+):\s*(.*)$")


def documented_in_rst(paths: Iterable[Path]) -> set[str]:
    """Fully qualified names that the autodoc directives of ``paths`` document.

    ``.. automodule:: M`` with a bare ``:members:`` documents ``M.__all__`` (autodoc's rule);
    with ``:members: a, b`` the names listed.  ``.. currentmodule::`` is honoured for the
    object directives.
    """
    out: set[str] = set()
    for path in paths:
        lines = Path(path).read_text(encoding="utf-8").splitlines()
        current = None
        for i, line in enumerate(lines):
            if line.startswith(".. currentmodule::") or line.startswith(".. module::"):
                current = line.split("::", 1)[1].strip()
                continue
            match = _DIRECTIVE.match(line)
            if not match:
                continue
            kind, target = match.groups()
            if kind != "automodule":
                if "." not in target and current:
                    target = f"{current}.{target}"
                out.add(target)
                continue
            current = target
            out.add(target)  # the module itself
            options: dict[str, str] = {}
            last = None
            for opt in lines[i + 1 :]:
                m = _OPTION.match(opt)
                if m:
                    last = m.group(1)
                    options[last] = m.group(2)
                elif last and opt.startswith("   ") and opt.strip():
                    options[last] += " " + opt.strip()  # a wrapped option value
                else:
                    break
            if "members" not in options:
                continue
            mod = importlib.import_module(target)
            listed = _names(options["members"]) or list(getattr(mod, "__all__", []))
            excluded = set(_names(options.get("exclude-members", "")))
            out.update(
                f"{target}.{n}"
                for n in listed
                if n not in excluded and _autodoc_shows(mod, n, "undoc-members" in options)
            )
    return out


def _autodoc_shows(mod, name: str, undoc: bool) -> bool:
    """Whether ``automodule :members:`` shows ``mod.name`` (autodoc's rule, simplified).

    An object with a docstring of its own is shown; plain data (a tuple, a dict) only with a
    ``#:`` comment, even with ``:undoc-members:``.
    """
    from sphinx.pycode import ModuleAnalyzer

    obj = getattr(mod, name, None)
    doc = getattr(obj, "__doc__", None)
    if doc and doc != getattr(type(obj), "__doc__", None):
        return True
    if undoc and callable(obj):
        return True
    return ("", name) in ModuleAnalyzer.for_module(mod.__name__).find_attr_docs()


def _names(option: str) -> list[str]:
    return [n.strip() for n in option.split(",") if n.strip()]
