"""Reduced reproduction study: report structure and the claims that must hold.

Horizon 3 s (long enough for the as-printed run to lose its bound at ≈ 2.9 s) and one
variant; nothing here is compared with a paper number.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from ftcblocks.studies import paper_tables
from ftcblocks.studies.paper_metrics import STUDY_DEFINITIONS, theory_bias
from ftcblocks.studies.paper_runs import Case
from ftcblocks.studies.reproduce import TABLES, run

T_FINAL = 3.0


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    return out, run(out, t_final=T_FINAL, variants=("as-printed",), progress=False)


def test_files_written(study):
    out, res = study
    for name in TABLES:
        assert (out / f"{name}.csv").is_file()
    for fname in res["figures"].values():
        assert (out / fname).stat().st_size > 1000
    assert len([n for n in res["figures"] if n.startswith("fig0")]) == 9
    assert "fig10_thrust" in res["figures"]
    assert "fig11_as_printed_bound_loss" in res["figures"]


def test_table_columns(study):
    out, _ = study
    expected = {
        "rmse": [
            "controller",
            "axis",
            "paper_rad",
            "ours_whole_rad",
            "ratio_whole",
            "ours_window_rad",
            "ratio_window",
        ],
        "tracking_convergence": ["controller", "axis", "paper", "ours", "ratio"],
        "observer_convergence": ["observer", "axis", "paper", "ours", "ratio", "ours_rho010"],
        "observer_accuracy": [
            "observer",
            "axis",
            "theory_bias_pct",
            "ours_bias_pct",
            "ratio",
            "error_rmse",
        ],
        "claims": ["variant", *paper_tables.CLAIMS],
    }
    for name, cols in expected.items():
        assert list(pd.read_csv(out / f"{name}.csv").columns) == cols


def test_report_states_definitions(study):
    _, res = study
    text = res["report"].read_text()
    for key in (
        "rmse_window",
        "tracking_convergence",
        "observer_convergence",
        "observer_bias",
        "min_margin",
    ):
        assert STUDY_DEFINITIONS[key] in text
    assert "Study runtime" in text
    assert "94.1" in text and "interpretation 12" in text


def test_ppb_stays_inside_bound(study):
    _, res = study
    for obs in ("ilo", "tlo"):
        tr = res["summaries"][Case("paper", obs, "ppb")]["tracking"]
        assert tr["bound_held"]
        assert np.all(tr["min_margin"] > 0)


def test_ilo_error_below_tlo(study):
    _, res = study
    ilo = res["summaries"][Case("paper", "ilo", "ppb")]["observer"]["rmse"]
    tlo = res["summaries"][Case("paper", "tlo", "ppb")]["observer"]["rmse"]
    assert np.all(ilo < tlo)


def test_theory_bias():
    ilo = theory_bias(16, 0.88, 9, 13)
    tlo = theory_bias(16, 0.88, 9, 0)
    assert ilo == pytest.approx(0.0803, abs=5e-4)
    assert tlo == pytest.approx(0.1758, abs=5e-4)


def test_as_printed_loses_bound_and_says_when(study):
    out, res = study
    r = res["runs"][Case("as-printed", "ilo", "ppb")]
    assert r.violation is not None
    assert 0 < r.violation.time < T_FINAL
    claims = pd.read_csv(out / "claims.csv").set_index("variant")
    verdict = claims.loc["as-printed", "bound_holds"]
    assert verdict.startswith("no:") and f"{r.violation.time:.3f}" in verdict
    assert claims.loc["paper", "bound_holds"].startswith("yes")


def test_bad_variant_is_refused(tmp_path):
    with pytest.raises(ValueError, match="unknown variant"):
        run(tmp_path, variants=("nonsense",))
    with pytest.raises(ValueError, match="sequence of names"):
        run(tmp_path, variants="as-printed")


@pytest.mark.slow
def test_every_variant_runs(tmp_path):
    """The full study's plumbing on a short horizon: every variant, batched as in the main
    job (a batch of ω₀/σ per run once broke only here)."""
    res = run(tmp_path, t_final=0.3, variants=True, progress=False)
    claims = res["tables"]["claims"]
    assert set(claims["variant"]) == {
        "paper",
        "as-printed",
        "alt-bias",
        "leo-omega0",
        "sigma+1",
        "h-half",
    }
    assert (tmp_path / "report.md").read_text().count("## ") >= 5
