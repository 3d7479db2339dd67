"""The TOML parser: :mod:`tomllib` (Python >= 3.11) or its backport ``tomli`` (3.10).

The one place that chooses; every reader of TOML files imports ``tomllib`` from here.
``tomli`` is a dependency on Python < 3.11 only (pyproject.toml).
"""

try:
    import tomllib  # noqa: F401
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # noqa: F401

__all__: list[str] = []  # private: the package imports tomllib and read_toml from here


def read_toml(path, what: str) -> dict:
    """The parsed document of a TOML file; a missing or invalid file is a ValueError.

    Parameters
    ----------
    path : str or Path
        The file.
    what : str
        What the file is, for the message (``'campaign file'``, ``'tuning file'``).
    """
    from pathlib import Path

    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ValueError(f"{what} {str(path)!r} does not exist") from None
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{what} {str(path)!r} is not valid TOML: {err}") from None
