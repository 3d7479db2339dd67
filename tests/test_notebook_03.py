"""Execute notebooks/03_linear_margins.ipynb with nbclient (must run clean)."""

from __future__ import annotations

import re

from _notebooks import execute_notebook


def test_notebook_03_runs_clean():
    text = execute_notebook("03_linear_margins.ipynb")
    # The trimmed paper loop the notebook analyses is stable (its printed rightmost pole).
    pole = float(re.search(r"max Re\(closed-loop pole\) = (\S+)", text).group(1))
    assert pole < 0
