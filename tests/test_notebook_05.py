"""Execute notebooks/05_campaigns.ipynb end to end (no skipping)."""

from __future__ import annotations

import re
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "05_campaigns.ipynb"


def test_notebook_05_runs_clean():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    start = time.perf_counter()
    # Raises CellExecutionError on the first failing cell.
    NotebookClient(
        nb,
        timeout=120,
        kernel_name="python3",
        resources={"metadata": {"path": str(NOTEBOOK.parent)}},
    ).execute()
    elapsed = time.perf_counter() - start
    assert elapsed < 60, f"notebook took {elapsed:.1f} s (budget 60 s)"
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.get("execution_count") for c in code)
    errors = [o for c in code for o in c.outputs if o.output_type == "error"]
    assert not errors
    text = "".join(
        o.get("text", "") + str(o.get("data", {}).get("text/plain", ""))
        for c in code
        for o in c.outputs
    )
    # The spec's two readings of the paper's faults: the PPB loops lose the bound in every
    # as-printed run and keep it in every loss-factor run.
    printed = re.search(r"as printed .*?= (\{.*?\})", text).group(1)
    factors = re.search(r"loss factors .*?= (\{.*?\})", text).group(1)
    for scheme in ("ILO-PPB", "TLO-PPB"):
        assert f"'{scheme}': 0.0" in printed
        assert f"'{scheme}': 1.0" in factors
