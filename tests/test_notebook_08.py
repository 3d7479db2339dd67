"""Execute notebooks/08_interactive_design.ipynb end to end (no skipping)."""

from __future__ import annotations

from _notebooks import execute_notebook


def test_notebook_08_runs_clean():
    text = execute_notebook("08_interactive_design.ipynb")
    assert "multiloop disk margin" in text
    assert "held the bound to the end" in text
    assert "stopped:" in text and "bound" in text
