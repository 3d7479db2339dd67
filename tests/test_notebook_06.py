"""Execute notebooks/06_variants.ipynb end to end (no skipping)."""

from __future__ import annotations

from _notebooks import execute_notebook


def test_notebook_06_runs_clean():
    text = execute_notebook("06_variants.ipynb")
    # The printed delay check names the boundary found and both linear margins.
    assert "smallest destabilizing delay" in text and "sampled" in text
