"""The loop builders a file may name (a campaign's ``[loop] factory = "paper_loop"``).

Text read from a file only ever selects a builder from this registry: a name that is not
registered is refused, with the registered names listed, and nothing a file says is
imported or called otherwise.  A builder of your own is passed as a callable from Python
(``Campaign(factory=my_builder, ...)``), or registered first::

    from ftcblocks.registry import register_builder

    register_builder("my_loop", my_builder)

The library's own builders are registered below as ``"module:function"`` targets, so that
reading this module imports nothing heavy: a builder's module is imported when the builder
is first used.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable

__all__ = [
    "register_builder",
    "builders",
    "get_builder",
    "canonical_builder_name",
    "builder_aliases",
]

#: Registered name → builder (a callable, or a ``"ftcblocks.module:function"`` target).
_BUILDERS: dict[str, Callable | str] = {}
#: Other accepted spellings → registered name.
_ALIASES: dict[str, str] = {}


def register_builder(
    name: str, builder: Callable | str, *, aliases: Iterable[str] = (), replace: bool = False
) -> None:
    """Register a loop builder under ``name``, so that files may name it.

    Parameters
    ----------
    name : str
        The name files use (e.g. ``'paper_loop'``).
    builder : callable or str
        A function returning an interconnected diagram when called with keyword
        arguments, or its ``'ftcblocks.module:function'`` target (imported on first use).
    aliases : iterable of str, optional
        Other spellings accepted for the same builder (older names).
    replace : bool, optional
        Allow replacing a builder already registered under ``name``.

    Raises
    ------
    ValueError
        A name (or alias) already taken, or a builder that is neither a callable nor a
        ``'ftcblocks.module:function'`` target.
    """
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"a builder's name must be a non-empty string; got {name!r}")
    if isinstance(builder, str):
        module, sep, attr = builder.partition(":")
        if not sep or not attr or not (module == "ftcblocks" or module.startswith("ftcblocks.")):
            raise ValueError(
                f"builder target {builder!r} must be 'ftcblocks.module:function' "
                "(register a builder of your own as a callable)"
            )
    elif not callable(builder):
        raise ValueError(f"builder {name!r} must be callable; got {type(builder).__name__}")
    taken = (name in _BUILDERS or name in _ALIASES) and not replace
    if taken:
        raise ValueError(f"a builder is already registered as {name!r}; pass replace=True")
    for alias in aliases:
        if alias in _BUILDERS or _ALIASES.get(alias, name) != name:
            raise ValueError(f"alias {alias!r} already names another builder")
    _BUILDERS[name] = builder
    for alias in aliases:
        _ALIASES[alias] = name


def builders() -> dict[str, Callable | str]:
    """The registered builders: name → callable or ``'module:function'`` target."""
    return dict(_BUILDERS)


def builder_aliases(name: str) -> list[str]:
    """The other spellings accepted for the builder registered as ``name``.

    Parameters
    ----------
    name : str
        A registered name.
    """
    return sorted(a for a, n in _ALIASES.items() if n == name)


def canonical_builder_name(name: str) -> str:
    """The registered name of ``name`` (itself, or the name an alias stands for).

    Parameters
    ----------
    name : str
        A registered name or alias.

    Raises
    ------
    ValueError
        When ``name`` is neither, listing the registered names.
    """
    if isinstance(name, str) and name in _BUILDERS:
        return name
    if isinstance(name, str) and name in _ALIASES:
        return _ALIASES[name]
    raise ValueError(
        f"unknown loop builder {name!r}; a file may name only a registered builder: "
        f"{', '.join(sorted(_BUILDERS))} (register your own with "
        "ftcblocks.registry.register_builder, or pass it as a callable from Python)"
    )


def get_builder(name: str) -> Callable:
    """The builder registered as ``name`` (or one of its aliases).

    Parameters
    ----------
    name : str
        A registered name or alias.

    Raises
    ------
    ValueError
        When ``name`` is not registered, listing the registered names.
    """
    key = canonical_builder_name(name)
    builder = _BUILDERS[key]
    if isinstance(builder, str):
        module, _, attr = builder.partition(":")
        builder = getattr(importlib.import_module(module), attr)
    return builder


# The library's builders (one line each).
register_builder(
    "paper_loop",
    "ftcblocks.paper:paper_loop",
    aliases=("ftcblocks.paper:paper_loop", "ftcblocks.loop:paper_loop"),
)
register_builder(
    "fdi_study_loop",
    "ftcblocks.fault_cases:fdi_study_loop",
    aliases=("ftcblocks.fault_cases:fdi_study_loop",),
)
