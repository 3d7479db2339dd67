"""The ``ftcblocks campaign`` sub-command (ftcblocks.studies.campaign_cmd)."""

from __future__ import annotations

import json

import pandas as pd
import pytest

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
    cap = capsys.readouterr()
    # Before: printed on stdout, with another prefix, stderr empty.
    assert cap.out == ""
    assert cap.err.startswith("ftcblocks campaign: error: ") and cap.err.count("\n") == 1
    assert "unknown distribution 'uniformm'" in cap.err and "'log_uniform'" in cap.err
    assert not (tmp_path / "o").exists()  # refused before anything was written


def test_campaign_command_honours_traceback(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text(CAMPAIGN_TOML.replace('dist = "uniform"', 'dist = "uniformm"'))
    with pytest.raises(ValueError, match="unknown distribution 'uniformm'"):
        main(["--traceback", "campaign", str(cfg), "--out", str(tmp_path / "o")])


def test_a_file_naming_a_cli_command_as_factory_runs_nothing(tmp_path, capsys):
    """Before: factory = "ftcblocks.cli:main" with argv = [...] ran a CLI command."""
    cfg = tmp_path / "c.toml"
    victim = tmp_path / "written-by-the-file"
    cfg.write_text(
        CAMPAIGN_TOML.replace(
            "[[variants]]",
            f'[loop]\nfactory = "ftcblocks.cli:main"\n'
            f'argv = ["simulate", "--t-final", "0.002", "--out", "{victim}"]\n\n[[variants]]',
            1,
        )
    )
    assert main(["campaign", str(cfg), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "unknown loop builder 'ftcblocks.cli:main'" in err and "paper_loop" in err
    assert not victim.exists() and not (tmp_path / "o").exists()


def test_ctrl_c_is_one_line_saying_the_same_command_resumes(tmp_path, capsys, monkeypatch):
    from ftcblocks.studies import campaign_cmd

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(campaign_cmd, "run", interrupted)
    cfg = tmp_path / "c.toml"
    cfg.write_text(CAMPAIGN_TOML)
    assert main(["campaign", str(cfg), "--out", str(tmp_path / "o")]) == 130
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("ftcblocks campaign: interrupted")
    assert "the same command resumes" in err


def test_an_interrupted_campaign_resumes_to_the_whole_table(tmp_path, capsys, monkeypatch):
    """A real stop after the first chunk (Ctrl-C arrives as KeyboardInterrupt), then the
    same command: the table is the one an uninterrupted campaign writes."""
    from ftcblocks.campaigns import runner

    cfg = tmp_path / "c.toml"
    cfg.write_text(CAMPAIGN_TOML)
    full, cut = tmp_path / "full", tmp_path / "cut"
    argv = ["campaign", str(cfg), "--no-worst", "--out"]
    assert main([*argv, str(full)]) == 0
    real = runner.run_chunk
    calls = []

    def stop_after_one(*args):
        if calls:
            raise KeyboardInterrupt
        calls.append(args)
        return real(*args)

    monkeypatch.setattr(runner, "run_chunk", stop_after_one)
    assert main([*argv, str(cut)]) == 130
    assert len(list((cut / "runs").glob("*.parquet"))) == 1
    monkeypatch.setattr(runner, "run_chunk", real)
    assert main([*argv, str(cut)]) == 0
    pd.testing.assert_frame_equal(pd.read_parquet(cut / "runs"), pd.read_parquet(full / "runs"))
