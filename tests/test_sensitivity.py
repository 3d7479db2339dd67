"""Tests of ftcblocks.sensitivity: Sobol indices (SALib) on a Saltelli design campaign."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks.campaigns import campaign_from_dict
from ftcblocks.sensitivity import (
    plot_sobol,
    run_sensitivity,
    saltelli_campaign,
    sobol_analysis,
    sobol_problem,
)

# Published analytic indices of the Ishigami function (a = 7, b = 0.1): Ishigami & Homma
# 1990; Saltelli et al., Global Sensitivity Analysis: The Primer (2008), section 4.7.
ISHIGAMI_S1 = np.array([0.3139, 0.4424, 0.0])
ISHIGAMI_ST = np.array([0.5576, 0.4424, 0.2437])


def _ishigami(x, a=7.0, b=0.1):
    return np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])


def test_ishigami_indices_match_the_published_values():
    from SALib.sample import sobol as sample

    problem = {"num_vars": 3, "names": ["x1", "x2", "x3"], "bounds": [[-np.pi, np.pi]] * 3}
    x = sample.sample(problem, 4096, calc_second_order=False, seed=1)
    res = sobol_analysis(problem, _ishigami(x), seed=2)
    # Each published value within the estimate's 95 % interval (plus 0.01 for the
    # rounding of the published values).
    assert np.all(np.abs(res["S1"] - ISHIGAMI_S1) <= res["S1_conf"] + 0.01)
    assert np.all(np.abs(res["ST"] - ISHIGAMI_ST) <= res["ST_conf"] + 0.01)


CAMPAIGN = {
    "campaign": {"name": "sens", "runs": 4, "seed": 3, "t_final": 1.0, "chunk_size": 64},
    "loop": {"factory": "paper_loop", "h": 1e-3},
    "variants": [{"name": "ILO-PPB", "observer": "ilo", "controller": "ppb"}],
    "dispersions": {
        "fault.effectiveness[0]": {"dist": "uniform", "low": 0.3, "high": 0.7},
        "fault.bias[1]": {"dist": "normal", "mean": 3.0, "std": 0.5},
        "controller.lambda2[0]": {"dist": "log_uniform", "low": 5.0, "high": 20.0},
    },
}


def test_design_campaign_runs_the_design_rows():
    camp = campaign_from_dict(CAMPAIGN)
    design, problem = saltelli_campaign(camp, 8, seed=4)
    assert problem["names"] == ["fault.effectiveness[0]", "fault.bias[1]", "controller.lambda2[0]"]
    assert design.runs == 8 * (3 + 2)
    loop = design.build_loop(design.variants[0])
    base = design.base_params(loop)
    rows = np.array([[design.dispersions.draw(i, base)[k] for k in problem["names"]]
                     for i in range(design.runs)])  # fmt: skip
    lam = rows[:, 2]
    assert np.all((lam >= 5.0) & (lam <= 20.0))  # log-uniform mapped back from log space
    assert np.all((rows[:, 0] >= 0.3) & (rows[:, 0] <= 0.7))
    assert_allclose(np.mean(rows[:, 1]), 3.0, atol=0.5)
    with pytest.raises(ValueError, match="outside the design"):
        design.dispersions.draw(design.runs, base)
    with pytest.raises(ValueError, match="exceeds the design"):
        design.with_(runs=design.runs + 1)


@pytest.mark.parametrize(
    "change, match",
    [
        ({"grid": {"fault.effectiveness[3]": [0.5, 1.0]}}, "random dispersions only"),
        ({"dispersions": {"fault.ramp": {"dist": "choice", "values": [0.0, 1.0]}}}, "no Sobol"),
        ({"dispersions": {}}, "disperses nothing"),
    ],
)
def test_problem_refuses_what_has_no_design(change, match):
    with pytest.raises(ValueError, match=match):
        sobol_problem(campaign_from_dict({**CAMPAIGN, **change}))


def test_power_of_two_base_size():
    with pytest.raises(ValueError, match="power of 2"):
        saltelli_campaign(campaign_from_dict(CAMPAIGN), 6)


def test_sensitivity_of_a_small_campaign(tmp_path):
    res = run_sensitivity(campaign_from_dict(CAMPAIGN), tmp_path / "s", n=4, seed=0,
                          progress=False)  # fmt: skip
    ind = res["indices"]
    assert set(ind["outcome"]) == {"min_margin", "max_abs_u", "loss_time"}
    assert len(ind) == 3 * 3
    varied = ind[ind["outcome"].isin(["min_margin", "max_abs_u"])]
    assert np.all(np.isfinite(varied[["S1", "ST"]].to_numpy()))
    # Every run keeps its bound over 1 s: the loss time is constant, its indices undefined.
    assert ind.loc[ind["outcome"] == "loss_time", "S1"].isna().all()
    for f in res["files"]:
        assert f.exists()
    # Resuming the same folder simulates nothing more and gives the same indices.
    again = run_sensitivity(campaign_from_dict(CAMPAIGN), tmp_path / "s", n=4, seed=0,
                            progress=False)  # fmt: skip
    assert_allclose(again["indices"][["S1", "ST"]], ind[["S1", "ST"]], rtol=0, atol=0)
    assert len(again["table"]) == len(res["table"])
    fig = plot_sobol(ind)
    assert len(fig.axes) == 3
