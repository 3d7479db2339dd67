"""Block-parameter overrides written as text (``ftcblocks simulate --set KEY=VALUE``).

A value is a Python literal (a number or a nested list of numbers), read with
:func:`ast.literal_eval` — never evaluated as code — and shaped like the parameter it
replaces (a scalar is broadcast over a vector parameter).  Keys are the loop's python-control
parameter names (``'fault.effectiveness'``, ``'observer.l1'``, ...); an unknown key is
rejected by name, with the close matches or the list of known keys.
"""

from __future__ import annotations

import ast
import difflib
from collections.abc import Iterable, Mapping

import numpy as np

from .kernels import kernel_of

__all__ = [
    "parse_value",
    "parse_overrides",
    "loop_parameters",
    "parameter_keys",
    "check_parameter_keys",
    "close_matches",
    "did_you_mean",
]


def _subsystems(loop):
    """Every block of a diagram, nested diagrams opened (depth first)."""
    for sys in getattr(loop, "syslist", ()):
        yield sys
        if getattr(sys, "syslist", None):
            yield from _subsystems(sys)


def parameter_keys(loop) -> set[str]:
    """Every parameter key a loop reads: the keys :func:`check_parameter_keys` accepts.

    The loop's python-control ``params``, every block's own ``params`` (nested diagrams
    included), and the keys the blocks' kernels read only when given (``model.J``, which
    falls back to ``plant.J``).

    Parameters
    ----------
    loop : InterconnectedSystem
        An assembled loop.

    Returns
    -------
    set of str
        The keys.
    """
    keys = set(getattr(loop, "params", {}) or {})
    for sys in _subsystems(loop):
        keys |= set(getattr(sys, "params", {}) or {})
        kern = kernel_of(sys)
        if kern is not None:
            keys |= set(kern.layout.keys)
    return keys


def check_parameter_keys(
    keys: Iterable[str], known, *, source: str = "params", extra: Iterable[str] = ()
) -> None:
    """Refuse, before any run, a parameter key the loop does not read.

    The one check of user-given parameter keys: :func:`~ftcblocks.simulate` and
    :func:`~ftcblocks.simulate.simulate_batch` (``params``, ``params_batch``) on every
    engine, ``ftcblocks simulate --set``, campaign files (``[params]``, ``[dispersions]``,
    ``[grid]``) call it; so should any new entry point that takes keys (a tuner, a sweep).

    Parameters
    ----------
    keys : iterable of str
        The keys given (e.g. a ``params`` dict).
    known : InterconnectedSystem or iterable of str
        The loop (its :func:`parameter_keys` are allowed), or the allowed keys themselves.
    source : str, optional
        Where the keys came from, to start the message with (``'params'``, ``'--set'``,
        ``'[dispersions]'``, ...).
    extra : iterable of str, optional
        Further allowed keys (e.g. a campaign's ``'x0'``).

    Raises
    ------
    ValueError
        For the first unknown key: its name and its close matches (:mod:`difflib`), or
        the list of known keys when nothing is close.
    """
    if hasattr(known, "syslist") or hasattr(known, "nstates"):
        allowed = parameter_keys(known)
    else:
        allowed = set(known)
    allowed |= set(extra)
    for key in keys:
        if not isinstance(key, str):
            raise ValueError(
                f"{source}: parameter keys are strings such as 'fault.bias'; got {key!r}"
            )
        if key not in allowed:
            raise ValueError(f"{source}: {_unknown_key_message(key, allowed)}")


def loop_parameters(loop) -> dict:
    """Every parameter key a loop reads, with its current value (the keys ``--set`` accepts).

    The loop's python-control ``params``, plus the keys its blocks' kernels read only when
    given (``model.J``, which falls back to ``plant.J``), with their fallback's value.

    Parameters
    ----------
    loop : InterconnectedSystem
        An assembled loop.

    Returns
    -------
    dict
        Key → value.
    """
    out = dict(loop.params)
    for sys in loop.syslist:
        kern = kernel_of(sys)
        if kern is None:
            continue
        for p in kern.layout.params:
            if p.is_parameter and p.key not in out:
                fallback = out.get(p.fallback) if p.fallback else None
                out[p.key] = np.zeros(p.shape) if fallback is None else fallback
    return out


def parse_value(text: str, *, key: str = "value") -> float | np.ndarray:
    """A number or a float array from its literal text.

    Parameters
    ----------
    text : str
        E.g. ``'0.9'``, ``'[0.5, 1, 1, 0.7]'``, ``'[[1, 0], [0, 1]]'``.
    key : str, optional
        Name used in error messages.

    Returns
    -------
    float or ndarray
        A float for a number, a float array for a list.
    """
    try:
        value = ast.literal_eval(text.strip())
    except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
        raise ValueError(
            f"{key}: {text!r} is not a number or a list of numbers (e.g. 0.9 or [0.5, 1, 1])"
        ) from None
    if isinstance(value, bool) or isinstance(value, (str, bytes, dict, set, complex)):
        raise ValueError(f"{key}: expected a number or a list of numbers; got {value!r}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"{key}: expected a number or a (nested) list of numbers; got {value!r}"
        ) from None
    return float(arr) if arr.ndim == 0 else arr


def close_matches(key: str, known: Iterable[str]) -> list[str]:
    """The known keys close to ``key`` (:func:`difflib.get_close_matches`, best first).

    Parameters
    ----------
    key : str
        A key that is not known.
    known : iterable of str
        The keys that are.
    """
    return difflib.get_close_matches(key, sorted(known), n=5, cutoff=0.6)


def did_you_mean(keys: Iterable[str], known: Iterable[str]) -> str:
    """``'; did you mean X?'`` for the unknown ``keys`` that have close matches, else ``''``.

    Parameters
    ----------
    keys : iterable of str
        Unknown keys.
    known : iterable of str
        The keys that are known.
    """
    keys, known = list(keys), sorted(known)
    hints = [(k, c) for k in keys if (c := close_matches(k, known))]
    if not hints:
        return ""
    if len(keys) == 1:
        return f"; did you mean {', '.join(hints[0][1])}?"
    return "; did you mean " + "; ".join(f"{', '.join(c)} for {k!r}" for k, c in hints) + "?"


def _unknown_key_message(key: str, known: Iterable[str]) -> str:
    known = sorted(known)
    close = close_matches(key, known)
    hint = f"did you mean {', '.join(close)}?" if close else f"known keys: {', '.join(known)}"
    return f"unknown parameter {key!r}; {hint}"


def parse_overrides(items: Iterable[str], known: Mapping[str, object]) -> dict:
    """``KEY=VALUE`` strings as a python-control ``params`` dict, checked against ``known``.

    Parameters
    ----------
    items : iterable of str
        Each ``'block.name=literal'``; a key given twice is refused (which value was
        meant cannot be told).
    known : mapping
        The loop's parameters and their current values (``loop.params``): they give the
        allowed keys and each value's shape.

    Returns
    -------
    dict
        Key → float or array shaped like the known value.
    """
    out = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"--set expects KEY=VALUE (e.g. observer.l1=0.9); got {item!r}")
        check_parameter_keys([key], known, source="--set")
        if key in out:
            raise ValueError(f"--set {key} is given twice; give each key once")
        value = parse_value(text, key=key)
        shape = np.shape(known[key])
        if shape == ():
            if np.ndim(value) != 0:
                raise ValueError(f"{key} is a scalar; got shape {np.shape(value)}")
        else:
            try:
                value = np.array(np.broadcast_to(value, shape), dtype=float)
            except ValueError:
                raise ValueError(
                    f"{key} has shape {shape}; got shape {np.shape(value)} "
                    "(give a scalar or a list of that shape)"
                ) from None
        out[key] = value
    return out
