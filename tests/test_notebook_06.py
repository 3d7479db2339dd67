"""Execute notebooks/06_variants.ipynb end to end (no skipping)."""

from __future__ import annotations

import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "06_variants.ipynb"


def test_notebook_06_runs_clean():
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
    # The printed delay check names the boundary found and both linear margins.
    assert "smallest destabilizing delay" in text and "sampled" in text
