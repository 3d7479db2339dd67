"""Shared test settings."""

import os
from collections import Counter

import matplotlib
import pytest

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def engine() -> str:
    """The default engine, the compiled one (tests that need the reference ask for "control")."""
    return "compiled"


#: The notebooks, longest first (measured with ``python -m pytest -n 2 --durations=0`` on
#: empty caches).
NOTEBOOKS_LONGEST_FIRST = tuple(f"test_notebook_{n:02d}.py" for n in (9, 7, 4, 8, 2, 5, 3, 1))
#: Where the notebooks go in the run: among the files with this many tests.
NOTEBOOK_RANK = 9.5


def pytest_collection_modifyitems(config, items):
    """Order the files for ``-n 2 --dist loadfile`` (each file runs whole on one worker, in
    this order; ``--no-loadscope-reorder`` keeps it).

    xdist's own order (most tests first) puts the one-test notebooks last, so the longest
    one (two minutes on a fresh machine) ran alone at the end and the run used 1.4 of its
    2 cores.  Longest files first is worse here: the files that compile the most start
    together and compile the same kernels side by side (numba's cache is only shared once
    written), which cost more CPU than the idle end.  So: most tests first, as xdist does,
    with the notebooks, longest first, after the files with ten or more tests, when most
    diagrams they build are in the cache, and before the small files, which even out the
    end.  The order changes no result: every test is independent of the others.
    """
    counts = Counter(item.path.name for item in items)

    def rank(item):
        name = item.path.name
        if name in NOTEBOOKS_LONGEST_FIRST:
            return (-NOTEBOOK_RANK, NOTEBOOKS_LONGEST_FIRST.index(name))
        return (-counts[name], 0)

    items.sort(key=rank)
