"""The ``ftcblocks campaign`` sub-command (ftcblocks.studies.campaign_cmd)."""

from __future__ import annotations

import json

import pandas as pd

from ftcblocks.cli import main

CAMPAIGN_TOML = """
[campaign]
runs = 4
seed = 3
t_final = 0.3
chunk_size = 2

[[variants]]
name = "ILO-PPB"

[[variants]]
name = "TLO-PPB"
observer = "tlo"

[dispersions]
"fault.onset" = { dist = "uniform", low = 0.0, high = 0.3 }

[grid]
"fault.effectiveness[1]" = [0.0, 1.0]
"fault.effectiveness[3]" = [0.3, 0.7]

[retention]
mode = "signals"
decimate = 5
worst_k = 1
"""


def test_campaign_command_writes_table_summary_and_figures(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(CAMPAIGN_TOML)
    out = tmp_path / "out"
    assert main(["campaign", str(cfg), "--out", str(out), "--seed", "4"]) == 0
    table = pd.read_parquet(out / "runs")
    assert len(table) == 8 and set(table["variant"]) == {"ILO-PPB", "TLO-PPB"}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["campaign"]["seed"] == 4
    probs = {r["variant"]: r for r in summary["bound_probability"]}
    assert probs["ILO-PPB"]["n"] == 4
    for name in ("failure_map", "envelopes", "worst_cases", "probability_axis0"):
        assert (out / f"{name}.png").stat().st_size > 0
    report = (out / "report.md").read_text()
    assert "## Probability that the bound holds" in report and "![failure_map.png]" in report
    assert "bound held in" in capsys.readouterr().out


def test_campaign_command_reports_a_bad_key(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(CAMPAIGN_TOML.replace('dist = "uniform"', 'dist = "uniformm"'))
    assert main(["campaign", str(cfg), "--out", str(tmp_path / "o")]) == 2
    msg = capsys.readouterr().out
    assert "unknown distribution 'uniformm'" in msg and "'log_uniform'" in msg
