"""The TOML parser: :mod:`tomllib` (Python >= 3.11) or its backport ``tomli`` (3.10).

The one place that chooses; every reader of TOML files imports ``tomllib`` from here.
``tomli`` is a dependency on Python < 3.11 only (pyproject.toml).
"""

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["tomllib"]
