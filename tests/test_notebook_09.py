"""Notebook 09 (fault diagnosis) runs end to end and detects and isolates its fault."""

from _notebooks import execute_notebook


def test_notebook_09_runs():
    text = execute_notebook("09_diagnosis.ipynb", timeout=900)
    assert "passive: alarm at" in text and "isolated [2]" in text
