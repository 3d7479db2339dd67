"""Execute notebooks/06_variants.ipynb end to end (no skipping)."""

from __future__ import annotations

import pytest
from _notebooks import execute_notebook


@pytest.mark.slow  # the delay bisection makes it the longest notebook (minutes cold)
def test_notebook_06_runs_clean():
    text = execute_notebook("06_variants.ipynb")
    # The printed delay check names the boundary found and both linear margins.
    assert "smallest destabilizing delay" in text and "sampled" in text
