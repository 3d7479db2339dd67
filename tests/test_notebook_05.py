"""Execute notebooks/05_campaigns.ipynb end to end (no skipping)."""

from __future__ import annotations

import re

from _notebooks import execute_notebook


def test_notebook_05_runs_clean():
    text = execute_notebook("05_campaigns.ipynb")
    # The two readings of the paper's faults: the PPB loops lose the bound in every
    # as-printed run and keep it in every loss-factor run.
    printed = re.search(r"as printed .*?= (\{.*?\})", text).group(1)
    factors = re.search(r"loss factors .*?= (\{.*?\})", text).group(1)
    for scheme in ("ILO-PPB", "TLO-PPB"):
        assert f"'{scheme}': 0.0" in printed
        assert f"'{scheme}': 1.0" in factors
