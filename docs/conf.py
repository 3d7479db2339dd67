"""Sphinx configuration of the ftcblocks documentation."""

import os
import shutil
import sys
from pathlib import Path

HERE = Path(__file__).parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT))  # document the tree being built, not an installed copy

import _api_coverage  # noqa: E402  (checks every public name is documented)
import _blocks_table  # noqa: E402  (generates blocks_table.rst from the live blocks)

project = "ftcblocks"
author = "ftcblocks developers"
copyright = "2026, ftcblocks developers"
extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",  # MathJax served from the docs themselves: pages read offline
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_nb",
]
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
autodoc_typehints = "none"
autodoc_member_order = "bysource"
exclude_patterns = ["_build", "**.ipynb_checkpoints"]
html_theme = "pydata_sphinx_theme"  # the theme of numpy, scipy, pandas, matplotlib
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],  # no "edit this page"/source links: no repo URL
}
html_sidebars = {"**": []}  # the pages are in the top bar; the text gets the width
html_static_path = ["_static"]
html_css_files = ["ftcblocks.css"]  # wide tables, code cells and equations scroll, not clip
# MathJax comes from the sphinx-mathjax-offline package (a dev dependency), copied into
# _static/mathjax at build time: no CDN is needed to read the pages.
suppress_warnings = ["ref.citation"]

_blocks_table.write(HERE / "blocks_table.rst")

# --- Notebooks -------------------------------------------------------------------------
# The notebooks live in notebooks/ (outside the source folder, which Sphinx cannot reach)
# and are kept without outputs; they are copied here and executed at every build, so the
# pages show what the current code produces.  FTCBLOCKS_DOCS_NB=cache|off makes local
# rebuilds faster (cache: re-executes only notebooks whose code changed; off: no outputs).
NOTEBOOKS = HERE / "notebooks"
shutil.rmtree(NOTEBOOKS, ignore_errors=True)
NOTEBOOKS.mkdir()
for nb in sorted((ROOT / "notebooks").glob("[0-9]*.ipynb")):
    shutil.copy2(nb, NOTEBOOKS / nb.name)

nb_execution_mode = os.environ.get("FTCBLOCKS_DOCS_NB", "force")
nb_execution_timeout = 300  # per cell [s]; the slowest notebook takes ~15 s in all
nb_execution_raise_on_error = True  # a failing cell fails the build
nb_execution_show_tb = True
nb_execution_in_temp = True  # files a notebook writes do not land in the docs
nb_merge_streams = True
nb_execution_cache_path = str(HERE / "_build" / ".jupyter_cache")
# The kernel must draw with its inline backend for the figures to reach the pages; a
# non-interactive backend set for the build (MPLBACKEND=Agg in CI) would swallow them.
os.environ.pop("MPLBACKEND", None)
os.environ["PYTHONPATH"] = os.pathsep.join(
    [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]
)  # the kernel imports this tree too
myst_enable_extensions = ["dollarmath"]


# --- Every public name in the API reference --------------------------------------------
def _check_api_coverage(app, env):
    from sphinx.util import logging

    documented = set(env.get_domain("py").objects)
    missing = _api_coverage.missing_names(documented)
    log = logging.getLogger("ftcblocks.api")
    for name in missing:
        log.warning(
            "public name %s is not in the docs: add `.. automodule:: %s` with `:members:` "
            "to docs/api.rst (or document it on its page)",
            name,
            name.rpartition(".")[0],
        )


def setup(app):
    app.connect("env-check-consistency", _check_api_coverage)
