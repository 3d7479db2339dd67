"""Run a notebook of notebooks/ end to end, as every notebook test does (one runner)."""

from __future__ import annotations

from pathlib import Path

import nbformat
from nbclient import NotebookClient

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"


def execute_notebook(name: str, *, timeout: int = 300, cwd: Path | None = None) -> str:
    """Execute ``notebooks/<name>`` and return the text of its outputs.

    Fails on the first cell that raises (nbclient's CellExecutionError), on an error output
    and on a code cell left unexecuted.

    Parameters
    ----------
    name : str
        File name of the notebook.
    timeout : int, optional
        Per-cell timeout [s] (a hang guard, not a speed check).
    cwd : Path, optional
        Working directory of the kernel (the notebooks folder if omitted).
    """
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    path = str(cwd or NOTEBOOKS)
    NotebookClient(
        nb, timeout=timeout, kernel_name="python3", resources={"metadata": {"path": path}}
    ).execute()
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.get("execution_count") for c in code)
    errors = [o for c in code for o in c.outputs if o.output_type == "error"]
    assert not errors
    return "".join(
        o.get("text", "") + str(o.get("data", {}).get("text/plain", ""))
        for c in code
        for o in c.outputs
    )
