"""Tests of the ``ftcblocks`` console command."""

import json

import pandas as pd
import pytest

from ftcblocks.cli import main


def test_simulate_writes_trajectory_and_metrics(tmp_path):
    code = main(["simulate", "--t-final", "0.05", "--out", str(tmp_path)])
    assert code == 0
    frame = pd.read_csv(tmp_path / "trajectory.csv")
    expected = ["time"] + [f"{b}[{i}]" for b in ("chi1", "chi2", "e", "bound") for i in range(3)]
    assert list(frame.columns[: len(expected)]) == expected
    assert {"u[3]", "ua[3]", "dhat[2]", "d_l[2]"} <= set(frame.columns)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    for key in ("rmse", "convergence_time", "bound_held"):
        assert len(metrics[key]["definition"]) > 10
    assert metrics["bound_held"]["value"] is True
    assert len(metrics["rmse"]["value"]) == 3


def test_simulate_as_printed_reports_the_loss(tmp_path, capsys):
    code = main(
        ["simulate", "--scenario", "as-printed", "--t-final", "3.2", "--out", str(tmp_path)]
    )
    assert code == 1
    assert "left the prescribed bound at t = 2.9" in capsys.readouterr().out
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    stopped = metrics["run"]["stopped"]
    assert stopped["reason"] == "BoundViolationError" and 2.8 < stopped["time"] < 3.0
    assert metrics["bound_held"]["value"] is False


def test_bad_step_is_reported(tmp_path, capsys):
    assert main(["simulate", "--h", "0.003", "--t-final", "0.03", "--out", str(tmp_path)]) == 2
    assert "whole multiple" in capsys.readouterr().out


def test_unknown_option_exits():
    with pytest.raises(SystemExit):
        main(["simulate", "--observer", "kalman"])
