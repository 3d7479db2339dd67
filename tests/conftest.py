"""Shared test settings."""

import importlib.util
import os

import matplotlib
import pytest

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def engine() -> str:
    """The fastest engine available: 'fast' once ftcblocks.fastsim exists."""
    return "fast" if importlib.util.find_spec("ftcblocks.fastsim") else "control"
