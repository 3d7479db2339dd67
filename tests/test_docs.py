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
    page.write_text(".. automodule:: ftcblocks.blocks.controllers\n   :members: ROBUST_TERMS\n")
    assert "ftcblocks.blocks.controllers.ROBUST_TERMS" not in COVERAGE.documented_in_rst([page])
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


# --- The model page: its numbers and its equations are the code's --------------------------

MODEL_PAGE = DOCS / "model.rst"


def test_model_page_examples_run():
    """Every ``>>>`` example of docs/model.rst prints what the library computes."""
    import doctest

    result = doctest.testfile(
        str(MODEL_PAGE),
        module_relative=False,
        optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE,
        verbose=False,
        report=True,
    )
    assert result.attempted >= 10, f"the page lost its examples ({result.attempted} run)"
    assert result.failed == 0, f"{result.failed} example(s) of docs/model.rst disagree with code"


def _math_block(label: str) -> str:
    """The body of the ``.. math::`` directive with ``:label: label`` on the model page."""
    text = MODEL_PAGE.read_text()
    m = re.search(
        rf"^( *)\.\. math::\n\1   :label: {re.escape(label)}\n\n((?:\1   .*\n|\s*\n)+)", text, re.M
    )
    assert m, f"no math block labelled {label!r} on the model page"
    return m.group(2)


# The drift is typeset in a small subset of LaTeX: products of the factors below, sums and
# brackets.  Each factor becomes its Python value, so the typeset f can be evaluated.
_ANGLE = {"phi": "ph", "theta": "th", "psi": "ps"}
_FACTOR = re.compile(
    r"\\omega_0\^2|\\omega_0|\\dot\\(?:phi|theta|psi)|[sc]_\\(?:phi|theta|psi)(?:\^2)?"
    r"|\\sin 2\\(?:phi|theta|psi)|k_[123]|\\sigma|\\tfrac(?:12|32)"
)
_SKIP = re.compile(r"\s+|\\,|&|\\\\|\\qquad|\\quad")


def _factor(tok: str) -> str:
    if tok.startswith("\\omega_0"):
        return "w*w" if tok.endswith("^2") else "w"
    if tok.startswith("\\dot"):
        return "d" + _ANGLE[tok[5:]]
    if tok.startswith("\\sin 2"):
        return f"math.sin(2*{_ANGLE[tok[7:]]})"
    if tok[0] in "sc" and tok[1] == "_":
        fn = "math.sin" if tok[0] == "s" else "math.cos"
        name, _, power = tok[3:].partition("^")
        return f"{fn}({_ANGLE[name]})" + (f"**{power}" if power else "")
    if tok.startswith("k_"):
        return "k" + tok[2]
    if tok == "\\sigma":
        return "sigma"
    return {"\\tfrac12": "0.5", "\\tfrac32": "1.5"}[tok]


def _latex_to_python(body: str) -> tuple[str, str]:
    body = body.replace("\\begin{aligned}", "").replace("\\end{aligned}", "").replace("{}", "")
    lhs, _, rhs = body.partition("=")
    out, pos, prev_operand = [], 0, False
    while pos < len(rhs):
        if m := _SKIP.match(rhs, pos):
            pos = m.end()
            continue
        if m := _FACTOR.match(rhs, pos):
            out.append(("*" if prev_operand else "") + _factor(m.group()))
            prev_operand, pos = True, m.end()
            continue
        for tex, py, operand in (("\\bigl[", "(", False), ("\\bigr]", ")", True),
                                 ("+", "+", False), ("-", "-", False)):  # fmt: skip
            if rhs.startswith(tex, pos):
                out.append(("*" if prev_operand and py == "(" else "") + py)
                prev_operand, pos = operand, pos + len(tex)
                break
        else:
            raise AssertionError(f"unexpected LaTeX in the drift at {rhs[pos:pos + 30]!r}")
    return lhs.strip(), "".join(out)


def _typeset_drift_error(blocks: dict[int, str]) -> float:
    """Largest difference between the typeset f and attitude_f over random states."""
    import math

    import numpy as np

    from ftcblocks.blocks.plant import attitude_f

    exprs = []
    for i in (1, 2, 3):
        lhs, expr = _latex_to_python(blocks[i])
        assert lhs == f"f_{i}", lhs
        exprs.append(compile(expr, f"f{i}", "eval"))  # our own page's formula, not user text
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(50):
        chi = rng.uniform(-3, 3, 6)
        k, w, sigma = rng.uniform(-1, 1, 3), rng.uniform(0, 1), rng.choice([-1.0, 1.0])
        env = dict(zip(["ph", "th", "ps", "dph", "dth", "dps"], chi, strict=True))
        env.update(k1=k[0], k2=k[1], k3=k[2], w=w, sigma=sigma, math=math)
        typeset = np.array([eval(e, {"__builtins__": {}}, env) for e in exprs])  # noqa: S307
        worst = max(worst, float(np.max(np.abs(typeset - attitude_f(chi[:3], chi[3:], k, w,
                                                                       sigma)))))  # fmt: skip
    return worst


def test_the_typeset_drift_is_the_simulated_one():
    """f₁, f₂, f₃ as typeset on the model page equal attitude_f at random states."""
    blocks = {i: _math_block(f"drift-f{i}") for i in (1, 2, 3)}
    assert _typeset_drift_error(blocks) < 1e-12


@pytest.mark.parametrize(
    "axis, old, new",
    [
        (3, r"+ \sigma", r"- \sigma"),  # the sign the paper and the derivation dispute
        (1, r"c_\theta^2 \sin 2\phi", r"c_\theta \sin 2\phi"),  # a lost square
        (2, "c_\\psi s_\\phi\n", "c_\\psi c_\\phi\n"),  # sin for cos
    ],
)
def test_the_typeset_drift_check_sees_a_typo(axis, old, new):
    blocks = {i: _math_block(f"drift-f{i}") for i in (1, 2, 3)}
    assert old in blocks[axis]
    blocks[axis] = blocks[axis].replace(old, new, 1)
    assert _typeset_drift_error(blocks) > 1e-3


def test_the_typeset_thruster_matrix_is_the_default():
    import numpy as np

    from ftcblocks.blocks.plant import DEFAULT_THRUSTER_MATRIX

    body = _math_block("thruster-matrix")
    matrix = re.search(r"\\begin\{bmatrix\}(.*?)\\end\{bmatrix\}", body, re.S).group(1)
    rows = [[float(x) for x in row.split("&")] for row in matrix.split("\\\\")]
    np.testing.assert_array_equal(np.array(rows), DEFAULT_THRUSTER_MATRIX)
    diag = re.search(r"\\operatorname\{diag\}\((.*?)\)", body).group(1)
    typeset = [float(x) for x in diag.replace("\\;", "").split(",")]
    J = DEFAULT_THRUSTER_MATRIX
    np.testing.assert_allclose(typeset, np.diag(J @ J.T), rtol=0, atol=5e-5)  # 4 decimals


# --- Nothing cites a document the user does not have ----------------------------------------

ROOT = DOCS.parent
#: Citations of the developers' own notes (their specification and design files, their
#: issue tracker), which a user of the package does not have: cite the docs pages instead.
_CITATION = re.compile(
    r"spec\s*§|§\s*\d|\bspec/|model\.md|design\.md|design principle|\bthe spec\b|\bspec's"
    r"|\bthe specification\b|\bissues?\s*#?\d+",
    re.I,
)
_SCANNED = (".py", ".rst", ".md", ".ipynb", ".toml", ".txt", ".cfg")


def _shipped_text_files():
    for top in ("ftcblocks", "docs", "notebooks", "analysis", "tests", "benchmarks"):
        for path in sorted((ROOT / top).rglob("*")):
            rel = path.relative_to(ROOT)
            if (
                path.suffix not in _SCANNED
                or not path.is_file()
                or rel.parts[:2] in {("docs", "_build"), ("docs", "notebooks")}  # generated
                or any(part.startswith(".") or part == "__pycache__" for part in rel.parts)
                or path == Path(__file__).resolve()
            ):
                continue
            yield path
    yield from (ROOT / name for name in ("README.md", "pyproject.toml"))


def citations(text: str) -> list[str]:
    """The citations of unavailable documents in ``text``, as ``'line: text'``."""
    return [
        f"{n}: {line.strip()[:90]}"
        for n, line in enumerate(text.splitlines(), 1)
        if _CITATION.search(line)
    ]


def test_nothing_cites_documents_users_do_not_have():
    found = {}
    for path in _shipped_text_files():
        if hits := citations(path.read_text(encoding="utf-8", errors="replace")):
            found[str(path.relative_to(ROOT))] = hits
    assert not found, (
        "these lines cite the developers' notes or issue numbers, which users do not have; "
        "cite a docs page (e.g. :doc:`model`, 'see *The model*') or say it: "
        + "; ".join(f"{p}:{h}" for p, hits in found.items() for h in hits)
    )


@pytest.mark.parametrize(
    "line",
    ["f of spec §1", "(design.md §4)", "see spec/model.md", "design principle 8",
     "the NaN cases of issue 9", "issue #12's fault kinds", "the spec's readings"],
)  # fmt: skip
def test_the_citation_check_sees_each_form(line):
    assert citations(f"x\n{line}\n") == [f"2: {line}"]


@pytest.mark.parametrize(
    "line",
    ["from .spec import Campaign", "ftcblocks.campaigns.spec", "spec = importlib.util.x",
     "the observer's spectrum", "a specific issue with the solver", "See :doc:`model`."],
)  # fmt: skip
def test_the_citation_check_passes_ordinary_words(line):
    assert citations(line) == []


def test_readme_lists_every_subcommand():
    """The README's command table has a row for every sub-command of the CLI."""
    import argparse

    from ftcblocks.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    table = re.findall(r"^\| `ftcblocks ([\w-]+)", (ROOT / "README.md").read_text(), re.M)
    missing = sorted(set(sub.choices) - set(table))
    assert not missing, f"README.md's command table lacks: {missing}"


def test_readme_points_to_the_model_page():
    text = (ROOT / "README.md").read_text()
    assert "docs/model.rst" in text and (DOCS / "model.rst").is_file()
