"""Tests of the observer-gains study on ftcblocks.observer_analysis (studies.observer_gains).

Tolerances are stated at each assertion. Checks the files the study writes and the CLI
subcommand.
"""

from __future__ import annotations

import math

import pandas as pd
import pytest
from numpy.testing import assert_allclose


@pytest.mark.slow
def test_study_writes_files(tmp_path):
    from ftcblocks.studies import observer_gains

    res = observer_gains.run(
        tmp_path,
        grid_size=4,
        sampled_steps=(20,),
        pade_orders=(2, 6),
        decay_t_final=2.5,
        dc_t_final=6.0,
        progress=False,
    )
    names = {p.name for p in res["files"]}
    for expected in (
        "spectrum.csv",
        "roots.csv",
        "roots.png",
        "sampled_spectrum.csv",
        "estimation_error.csv",
        "estimation_error.png",
        "conditions.csv",
        "chart_l1_l3.png",
        "chart_q_T_ILO.csv",
        "chart_l2_l3_zoom.csv",
        "decay.csv",
        "dc_gain.csv",
        "pade_convergence.csv",
        "report.md",
    ):
        assert expected in names
        assert (tmp_path / expected).stat().st_size > 0
    spec = pd.read_csv(tmp_path / "spectrum.csv")
    assert_allclose(spec["abscissa"], math.log(0.88) / 0.02, rtol=1e-10)
    assert (spec["roots_right_of_abscissa_plus_margin"] == 0).all()
    est = pd.read_csv(tmp_path / "estimation_error.csv")
    assert_allclose(est.loc[est.omega == 0, "error_gain"], [1.92 / 23.92, 1.92 / 10.92], rtol=1e-10)
    dc = pd.read_csv(tmp_path / "dc_gain.csv")
    assert (dc["abs_diff"] < 1e-6).all()
    assert "Spectral abscissa" in (tmp_path / "report.md").read_text(encoding="utf-8")


def test_cli_registers_subcommand(tmp_path):
    from ftcblocks.cli import build_parser
    from ftcblocks.studies import observer_gains_cmd

    args = build_parser().parse_args(["observer-gains", "--out", str(tmp_path)])
    assert args.func is observer_gains_cmd.main
    assert args.out == str(tmp_path)
    default = build_parser().parse_args(["observer-gains"])
    assert default.out == "results/observer_gains/"
