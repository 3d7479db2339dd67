"""Sphinx configuration of the ftcblocks documentation."""

import sys
from pathlib import Path

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE))

import _blocks_table  # noqa: E402  (generates blocks_table.rst from the live blocks)

project = "ftcblocks"
author = "ftcblocks developers"
copyright = "2026, ftcblocks developers"
extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
]
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
autodoc_typehints = "none"
autodoc_member_order = "bysource"
exclude_patterns = ["_build"]
html_theme = "alabaster"
html_static_path = ["_static"]
suppress_warnings = ["ref.citation"]

_blocks_table.write(HERE / "blocks_table.rst")
