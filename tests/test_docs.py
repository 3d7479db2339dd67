"""Tests of the documentation sources: every public name is documented, every figure shown."""

import importlib.util
import re
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _coverage_module():
    spec = importlib.util.spec_from_file_location("_api_coverage", DOCS / "_api_coverage.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


COVERAGE = _coverage_module()


def test_every_public_name_is_in_the_api_docs():
    documented = COVERAGE.documented_in_rst(DOCS.glob("*.rst"))
    missing = COVERAGE.missing_names(documented)
    assert not missing, (
        "public names missing from the docs (add `.. automodule:: <module>` with `:members:` "
        f"to docs/api.rst, or document them on their page): {missing}"
    )


def test_every_documented_module_exists():
    documented = COVERAGE.documented_in_rst(DOCS.glob("*.rst"))
    gone = sorted(n for n in documented if COVERAGE._resolve(n) is None)
    assert not gone, f"the docs describe names that no longer exist: {gone}"


def test_the_check_sees_a_missing_name():
    documented = COVERAGE.documented_in_rst(DOCS.glob("*.rst"))
    documented.discard("ftcblocks.paper.paper_loop")
    # Also documented as the same object nowhere else: the check must report it.
    assert "ftcblocks.paper.paper_loop" in COVERAGE.missing_names(documented)


def test_undocumented_data_is_not_counted(tmp_path):
    # autodoc skips module data without a #: comment even when :members: lists it.
    page = tmp_path / "p.rst"
    page.write_text(".. automodule:: ftcblocks.controllers\n   :members: ROBUST_TERMS\n")
    assert "ftcblocks.controllers.ROBUST_TERMS" not in COVERAGE.documented_in_rst([page])
    page.write_text(".. automodule:: ftcblocks.paper\n   :members: PAPER_OUTPUTS\n")
    assert "ftcblocks.paper.PAPER_OUTPUTS" in COVERAGE.documented_in_rst([page])  # has #:


def test_rst_parser_reads_member_lists(tmp_path):
    page = tmp_path / "p.rst"
    page.write_text(
        ".. automodule:: ftcblocks.simulate\n"
        "   :members: simulate,\n"
        "             time_grid\n"
        "\n"
        ".. automodule:: ftcblocks.metrics\n"
        "   :members:\n"
        "   :exclude-members: rmse\n"
        "\n"
        ".. autodata:: ftcblocks.simulate.ENGINES\n"
    )
    got = COVERAGE.documented_in_rst([page])
    assert {"ftcblocks.simulate.simulate", "ftcblocks.simulate.time_grid"} <= got
    assert "ftcblocks.simulate.trajectory_frame" not in got
    assert "ftcblocks.metrics.convergence_time" in got and "ftcblocks.metrics.rmse" not in got
    assert "ftcblocks.simulate.ENGINES" in got


def _figures(page: str) -> set[str]:
    text = (DOCS / page).read_text()
    return set(re.findall(r"^\.\. (?:figure|image):: (\S+)", text, flags=re.M))


def test_gallery_shows_every_study_figure():
    shown = _figures("gallery.rst")
    stored = {p.relative_to(DOCS).as_posix() for p in (DOCS / "_static").rglob("*.png")}
    assert shown == stored


@pytest.mark.parametrize("page", ["gallery.rst", "reproduce.rst"])
def test_figures_have_files(page):
    for fig in _figures(page):
        assert (DOCS / fig).is_file(), fig


def test_gallery_figures_have_captions():
    text = (DOCS / "gallery.rst").read_text()
    for block in text.split(".. figure::")[1:]:
        body = [ln for ln in block.splitlines()[1:] if ln.strip()]
        caption = [ln for ln in body if not ln.strip().startswith(":")]
        assert caption and caption[0].startswith("   "), block[:60]
