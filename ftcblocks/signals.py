"""Signal naming shared by every block (python-control's ``name[i]`` convention)."""

from __future__ import annotations

__all__ = ["signal_names"]


def signal_names(base: str, n: int) -> list[str]:
    """Return ``[f'{base}[0]', ..., f'{base}[n-1]']``.

    Parameters
    ----------
    base : str
        Base name of the vector signal (``'chi1'``, ``'u'``, ...).
    n : int
        Its length.
    """
    return [f"{base}[{i}]" for i in range(n)]
