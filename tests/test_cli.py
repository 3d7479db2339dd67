"""Tests of the ``ftcblocks`` console command."""

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

import ftcblocks
from ftcblocks.cli import _COMMANDS, main
from ftcblocks.overrides import parse_overrides
from ftcblocks.paper import paper_loop

ROOT = Path(__file__).resolve().parents[1]


def _simulate(out, *extra):
    return main(["simulate", "--t-final", "0.05", "--out", str(out), *extra])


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
    err = capsys.readouterr().err
    assert "whole multiple" in err and len(err.strip().splitlines()) == 1


def test_unknown_option_exits():
    with pytest.raises(SystemExit):
        main(["simulate", "--observer", "kalman"])


def _frame(out):
    return pd.read_csv(out / "trajectory.csv")


@pytest.mark.parametrize("engine", ["compiled", "control"])
def test_set_overrides_a_block_parameter(tmp_path, engine):
    # Independent route to the same loop: the fault's dataclass default versus a --set
    # override of the block parameter; and both differ from the paper's fault.
    healthy = "fault.effectiveness=[1, 1, 1, 1]"
    eng = ["--engine", engine]
    assert _simulate(tmp_path / "set", *eng, "--set", healthy, "--set", "fault.bias=0") == 0
    toml = tmp_path / "healthy.toml"
    toml.write_text("[fault]\neffectiveness = [1.0, 1.0, 1.0, 1.0]\nbias = 0.0\n")
    assert _simulate(tmp_path / "file", *eng, "--scenario", str(toml)) == 0
    assert _simulate(tmp_path / "paper", *eng) == 0
    a, b, paper = (_frame(tmp_path / d) for d in ("set", "file", "paper"))
    assert_allclose(a["ua[0]"], a["u[0]"], rtol=1e-12, atol=1e-12)  # no fault
    assert_allclose(a.to_numpy(), b.to_numpy(), rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(a["ua[0]"] - paper["ua[0]"])) > 1e-3
    metrics = json.loads((tmp_path / "set" / "metrics.json").read_text())
    assert metrics["run"]["params"] == {
        "fault.effectiveness": [1.0, 1.0, 1.0, 1.0],
        "fault.bias": [0.0, 0.0, 0.0, 0.0],
    }


@pytest.mark.parametrize(
    "item, match",
    [
        ("observer.l11=0.5", "unknown parameter 'observer.l11'; did you mean observer.l1"),
        ("nothing.here=1", "known keys: controller."),
        ("fault.effectiveness=[1, 1]", r"shape \(4,\); got shape \(2,\)"),
        ("controller.nu=[1, 2]", "controller.nu is a scalar"),
        ("fault.bias=__import__('os').system('false')", "not a number or a list of numbers"),
        ("fault.bias='abc'", "expected a number"),
        ("fault.bias", "expects KEY=VALUE"),
        # Parameters a scenario class owns get its checks, as in a scenario file.
        ("observer.l1=1.2", r"--set observer.l1: l1 must satisfy abs\(l1\) < 1"),
        ("fault.effectiveness=2", r"effectiveness must lie in \[0, 1\]"),
        ("performance.phi_inf=5", "phi0 must be >= phi_inf"),
        ("model.sigma=0", "sigma must be -1"),
        ("controller.nu=-1", "nu must be a finite number > 0"),
    ],
)
def test_bad_set_is_one_line_exit_2(tmp_path, capsys, item, match):
    assert _simulate(tmp_path, "--set", item) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert re.search(match, err), err


def test_set_a_fallback_key_makes_a_model_mismatch(tmp_path):
    # model.* is read by the observer and the controller only when given (else plant.*).
    assert _simulate(tmp_path / "mismatch", "--set", "model.omega0=0") == 0
    assert _simulate(tmp_path / "paper") == 0
    mismatch, paper = _frame(tmp_path / "mismatch"), _frame(tmp_path / "paper")
    assert np.max(np.abs(mismatch["u[0]"] - paper["u[0]"])) > 1e-6
    assert_allclose(mismatch["chi1[0]"].iloc[0], paper["chi1[0]"].iloc[0], rtol=0)


def test_set_bound_reaches_controller_and_monitor(tmp_path):
    assert _simulate(tmp_path, "--set", "performance.phi0=[2.5, 2.6, 2.7]") == 0
    first = _frame(tmp_path).iloc[0]
    assert_allclose([first[f"bound[{i}]"] for i in range(3)], [2.5, 2.6, 2.7], rtol=1e-12)
    assert_allclose([first[f"bound_hi[{i}]"] for i in range(3)], [2.5, 2.6, 2.7], rtol=1e-12)


def test_robust_and_epsilon_reach_the_controller(tmp_path):
    assert _simulate(tmp_path / "tanh", "--robust", "tanh", "--epsilon", "0.2") == 0
    assert _simulate(tmp_path / "sgn") == 0
    run = json.loads((tmp_path / "tanh" / "metrics.json").read_text())["run"]
    assert (run["robust"], run["epsilon"]) == ("tanh", 0.2)
    tanh, sgn = _frame(tmp_path / "tanh"), _frame(tmp_path / "sgn")
    assert np.max(np.abs(tanh["u[0]"] - sgn["u[0]"])) > 1e-3


def test_bad_robust_is_refused():
    with pytest.raises(SystemExit):
        main(["simulate", "--robust", "sign"])


def test_scenario_file_bad_key_is_named(tmp_path, capsys):
    toml = tmp_path / "bad.toml"
    toml.write_text("[fault]\neffectivness = [1.0, 1.0, 1.0, 1.0]\n")
    assert _simulate(tmp_path / "out", "--scenario", str(toml)) == 2
    err = capsys.readouterr().err
    assert "unknown key(s) ['effectivness']" in err
    assert "allowed: bias, " in err and ", effectiveness, " in err
    assert err.rstrip().endswith("did you mean effectiveness?")


@pytest.mark.parametrize(
    "args",
    [["simulate"], ["margins"], ["reproduce"], ["observer-gains"]],
)
def test_unwritable_output_folder_is_one_line_exit_2(tmp_path, capsys, args):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    assert main([*args, "--out", str(blocker / "sub")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"ftcblocks {args[0]}: error: cannot write the output folder")
    assert len(err.strip().splitlines()) == 1


def test_traceback_flag_shows_the_error(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    with pytest.raises(OSError):
        main(["--traceback", "simulate", "--out", str(blocker / "sub")])


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"ftcblocks {ftcblocks.__version__}"


def test_python_dash_m(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "ftcblocks", "--version"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"ftcblocks {ftcblocks.__version__}"


def test_readme_set_example_is_valid():
    readme = (ROOT / "README.md").read_text()
    line = next(ln for ln in readme.splitlines() if ln.startswith("ftcblocks simulate --set"))
    words = shlex.split(line)
    items = [words[i + 1] for i, w in enumerate(words) if w == "--set"]
    assert len(items) == 2
    assert set(parse_overrides(items, paper_loop().params)) == {
        "fault.effectiveness",
        "observer.l1",
    }


@pytest.mark.parametrize(
    "argv, option, match",
    [
        (["simulate", "--t-final", "inf"], "--t-final", "must be a finite number > 0; got 'inf'"),
        (["simulate", "--t-final", "nan"], "--t-final", "got 'nan'"),
        (["simulate", "--t-final", "-1"], "--t-final", "got '-1'"),
        (["simulate", "--h", "0"], "--h", "must be a finite number > 0"),
        (["simulate", "--epsilon", "nan"], "--epsilon", "got 'nan'"),
        (["reproduce", "--t-final", "inf"], "--t-final", "must be a finite number > 0"),
        (["margins", "--h", "-0.001"], "--h", "must be a finite number >= 0"),
        (["margins", "--skew", "nan"], "--skew", "must be a finite number"),
        (["observer-gains", "--grid-size", "2"], "--grid-size", "whole number >= 3"),
        (["campaign", "c.toml", "--runs", "0"], "--runs", "whole number >= 1"),
        (["campaign", "c.toml", "--seed", "-1"], "--seed", "whole number >= 0"),
        (["campaign", "c.toml", "--workers", "1.5"], "--workers", "whole number >= 1"),
    ],
)
def test_every_option_value_is_checked_by_name(tmp_path, capsys, argv, option, match):
    """Before: inf gave exit 1 and a traceback, nan 'cannot convert float NaN to integer',
    -1 '(got -1000 steps)'."""
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--out", str(tmp_path / "o")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert err.startswith(f"ftcblocks {argv[0]}: error: argument {option}: ")
    assert match in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "command, module, target",
    [
        ("reproduce", "ftcblocks.studies.reproduce", "run"),
        ("margins", "ftcblocks.studies.margins", "run"),
        ("observer-gains", "ftcblocks.studies.observer_gains", "run"),
    ],
)
def test_studies_leave_their_errors_to_the_one_handler(
    tmp_path, capsys, monkeypatch, command, module, target
):
    """Before, reproduce and margins printed their own error on stdout (another prefix),
    observer-gains none; now cli.main reports every one: one line on stderr, exit 2."""
    import importlib

    def refuse(*args, **kwargs):
        raise ValueError("a value it refuses")

    monkeypatch.setattr(importlib.import_module(module), target, refuse)
    assert main([command, "--out", str(tmp_path / "o")]) == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    assert cap.err == f"ftcblocks {command}: error: a value it refuses\n"
    assert not (tmp_path / "o").exists()
    with pytest.raises(ValueError, match="a value it refuses"):
        main(["--traceback", command, "--out", str(tmp_path / "o")])


def test_a_refused_simulate_leaves_no_output_folder(tmp_path, capsys):
    out = tmp_path / "new" / "deeper"
    assert _simulate(out, "--set", "fault.bais=1") == 2
    assert "did you mean fault.bias" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()


def test_a_repeated_set_key_is_refused(tmp_path, capsys):
    assert _simulate(tmp_path / "o", "--set", "fault.bias=1", "--set", "fault.bias=2") == 2
    err = capsys.readouterr().err
    assert err == "ftcblocks simulate: error: --set fault.bias is given twice; give each key once\n"


def test_a_scenario_vector_of_the_wrong_length_is_blamed_on_itself(tmp_path, capsys):
    """Before: three effectiveness values were blamed on bias (which the file leaves out)."""
    toml = tmp_path / "three.toml"
    toml.write_text("[fault]\neffectiveness = [0.5, 1.0, 1.0]\n")
    assert _simulate(tmp_path / "out", "--scenario", str(toml)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "[fault]: effectiveness has shape (3,), the base scenario's has (4,)" in err


HEAVY = ("control", "numba", "pandas", "scipy", "matplotlib", "numpy", "ftcblocks.studies")
#: What no sub-command's ``--help`` or argument error may import (the modules that do the
#: work import these lazily; numpy and the command's own module are allowed).
HEAVY_WORK = ("control", "numba", "pandas", "scipy", "matplotlib", "llvmlite")


def _run_cli_in_a_fresh_process(argv: list[str], heavy: tuple[str, ...]):
    """Run ``ftcblocks ARGV`` in a new interpreter; (exit code, process, heavy modules loaded)."""
    code = (
        "import sys, runpy\n"
        f"sys.argv = ['ftcblocks', *{argv!r}]\n"
        "status = 0\n"
        "try:\n"
        "    runpy.run_module('ftcblocks', run_name='__main__')\n"
        "except SystemExit as exc:\n"
        "    status = exc.code\n"
        f"heavy = [m for m in {heavy!r} if m in sys.modules]\n"
        "print('EXIT', status, 'HEAVY', heavy, file=sys.stderr)\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=False
    )
    assert proc.returncode == 0, proc.stderr
    status, _, loaded = proc.stderr.splitlines()[-1].removeprefix("EXIT ").partition(" HEAVY ")
    return int(status), proc, loaded


@pytest.mark.parametrize("flag", ["--version", "--help"])
def test_version_and_help_import_nothing_heavy(flag):
    status, proc, loaded = _run_cli_in_a_fresh_process([flag], HEAVY)
    assert status == 0, proc.stderr
    assert loaded == "[]", proc.stderr
    assert "simulate" in proc.stdout or flag == "--version"


@pytest.mark.parametrize("command", sorted(_COMMANDS))
def test_sub_command_help_imports_nothing_heavy(command):
    """Before, simulate, reproduce and observer-gains loaded python-control, numba, pandas
    and SciPy (about 6 s of CPU) to print their help."""
    status, proc, loaded = _run_cli_in_a_fresh_process([command, "--help"], HEAVY_WORK)
    assert status == 0, proc.stderr
    assert loaded == "[]", proc.stderr
    assert f"ftcblocks {command}" in proc.stdout  # the sub-command's own usage


#: A bad option value of each sub-command (every one of ``cli._COMMANDS`` must have one).
BAD_ARGUMENT = {
    "simulate": ["--t-final", "nan"],
    "reproduce": ["--engine", "nope"],
    "margins": ["--skew", "inf"],
    "observer-gains": ["--grid-size", "2"],
    "campaign": ["c.toml", "--runs", "0"],
    "tune": ["c.toml", "--out", "o", "--seed", "-1"],
    "sensitivity": ["c.toml", "--out", "o", "--n", "0"],
}


@pytest.mark.parametrize("command", sorted(_COMMANDS))
def test_an_argument_error_imports_nothing_heavy(command):
    argv = [command, *BAD_ARGUMENT[command]]
    status, proc, loaded = _run_cli_in_a_fresh_process(argv, HEAVY_WORK)
    assert status == 2, proc.stderr
    option = next(w for w in BAD_ARGUMENT[command][::-1] if w.startswith("--"))
    assert f"ftcblocks {command}: error: argument {option}: " in proc.stderr
    assert loaded == "[]", proc.stderr


def test_the_preset_names_the_help_lists_are_the_scenarios_names():
    from ftcblocks.names import SCENARIO_NAMES
    from ftcblocks.scenarios import scenario_variants

    variants = scenario_variants()
    assert tuple(variants) == SCENARIO_NAMES
    assert [sc.name for sc in variants.values()] == list(SCENARIO_NAMES)


def test_help_lists_every_sub_command(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    for name in ("simulate", "reproduce", "margins", "observer-gains", "campaign"):
        assert name in out
