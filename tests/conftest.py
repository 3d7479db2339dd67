"""Shared test settings."""

import os

import matplotlib
import pytest

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def engine() -> str:
    """The default engine, the compiled one (tests that need the reference ask for "control")."""
    return "compiled"
