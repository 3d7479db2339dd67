"""Execute notebooks/04_observer_gains.ipynb end to end (no skipping)."""

from __future__ import annotations

from _notebooks import execute_notebook


def test_notebook_04_runs_clean():
    text = execute_notebook("04_observer_gains.ipynb")
    # The notebook's printed biases must be the formula's numbers.
    assert "bias ILO 8.0 %, TLO 17.6 %" in text
