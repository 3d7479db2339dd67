"""Tests of ftcblocks.tuning: search space, objective, racing study, resume, validation."""

import math

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

from ftcblocks.tuning import (
    Objective,
    Racing,
    bound_step,
    lower_bound,
    run_tuning,
    space_from_dict,
    table_statistics,
    tuning_from_dict,
)
from ftcblocks.tuning.report import pareto_front

# A small campaign: the paper loop, two dispersed fault entries, 1 s horizon.
CAMPAIGN = {
    "campaign": {"name": "small", "runs": 8, "seed": 11, "t_final": 1.0, "chunk_size": 8},
    "loop": {"factory": "paper_loop", "scenario": "paper", "h": 1e-3},
    "variants": [{"name": "ILO-PPB", "observer": "ilo", "controller": "ppb"}],
    "dispersions": {
        "fault.effectiveness[0]": {"dist": "uniform", "low": 0.3, "high": 0.7},
        "fault.bias[1]": {"dist": "normal", "mean": 3.0, "std": 0.5},
    },
}


def _doc(**sections):
    doc = {
        "campaign": CAMPAIGN,
        "space": {"controller.lambda2": {"low": 1.0, "high": 100.0, "log": True}},
        "racing": {"first": 4, "factor": 2, "runs": 8},
    }
    doc.update(sections)
    return doc


@pytest.mark.parametrize("confidence", [0.9, 0.95, 0.99])
@pytest.mark.parametrize("method", ["wilson", "clopper-pearson"])
def test_lower_bound_is_a_one_sided_bound(confidence, method):
    # Coverage of the one-sided bound, computed exactly from the binomial distribution:
    # P(bound(K) <= p) >= confidence for every p (Clopper-Pearson is exact; Wilson's
    # coverage dips a little below nominal for some p, so it is checked on average).
    from scipy import stats

    n = 40
    kw = dict(confidence=confidence, method=method)
    bounds = np.array([lower_bound(k, n, **kw) for k in range(n + 1)])
    assert np.all(np.diff(bounds) > 0) and bounds[0] == 0.0
    ps = np.linspace(0.05, 0.95, 91)
    cover = np.array([stats.binom.pmf(np.arange(n + 1), n, p)[bounds <= p].sum() for p in ps])
    if method == "clopper-pearson":
        assert np.all(cover >= confidence - 1e-12)
    else:
        assert cover.mean() >= confidence - 0.02


def test_clopper_pearson_matches_the_beta_quantile_closed_form():
    # k = n: the exact bound is (1 - confidence)^(1/n).
    assert_allclose(lower_bound(50, 50, method="clopper-pearson"), 0.05 ** (1 / 50), rtol=1e-12)


def test_tie_break_never_reorders_held_counts():
    obj = Objective(thrust_scale=1.0)
    n = 30
    rows = []
    for held in range(n + 1):
        for thrust in (0.0, 1e-3, 1.0, 1e9, math.inf):
            stats = {"n_controllable": n, "lower_bound": lower_bound(held, n), "thrust": thrust}
            rows.append((held, thrust, obj.value(stats)))
    rows = pd.DataFrame(rows, columns=["held", "thrust", "value"])
    lo = rows.groupby("held")["value"].min()
    hi = rows.groupby("held")["value"].max()
    assert np.all(lo.to_numpy()[1:] > hi.to_numpy()[:-1])
    # Within one held count, less thrust scores higher.
    one = rows[rows["held"] == 20].sort_values("thrust")["value"].to_numpy()
    assert np.all(np.diff(one) < 0)
    assert bound_step(n) > 0


def _table(outcomes, controllable, thrust, status=None):
    n = len(outcomes)
    return pd.DataFrame(
        {
            "status": status or ["ok"] * n,
            "outcome": outcomes,
            "controllable": controllable,
            "max_abs_u": thrust,
            "control_energy": np.asarray(thrust, float) ** 2,
        }
    )


def test_table_statistics_counts_given_controllable():
    t = _table(
        ["held", "held", "bound_lost", "held", "tumbling", "held"],
        [True, True, True, False, False, True],
        [1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
        status=["ok", "ok", "bound_violation", "ok", "ok", "error"],
    )
    s = table_statistics(t, Objective(thrust_quantile=1.0))
    assert (s["n"], s["held"], s["n_controllable"], s["held_controllable"]) == (5, 3, 3, 2)
    assert_allclose(s["p_held_controllable"], 2 / 3, rtol=1e-15)
    assert s["thrust"] == 3.0  # largest peak thrust of the controllable, simulated runs
    assert_allclose(s["lower_bound"], lower_bound(2, 3), rtol=1e-15)


def test_table_statistics_refuses_a_table_without_outcomes():
    with pytest.raises(ValueError, match="outcome"):
        table_statistics(pd.DataFrame({"status": ["ok"]}), Objective())


def test_pareto_front():
    pts = np.array([[0.9, 10.0], [0.9, 5.0], [0.8, 1.0], [0.7, 2.0], [0.95, 50.0]])
    assert sorted(pareto_front(pts)) == [1, 2, 4]


@pytest.mark.parametrize(
    "table, match",
    [
        ({"controller.lambda2": {"low": 2.0, "high": 1.0}}, "low must be below high"),
        ({"controller.lambda2": {"low": 0.0, "high": 1.0, "log": True}}, "low > 0"),
        ({"controller.lambda2": {"low": 0.1, "high": 1.0, "lg": True}}, "unknown field"),
        ({"controller.lambda2": {"high": 1.0}}, "needs low"),
        ({"controller.lambda2": 3.0}, "must be a table"),
        ({}, "empty"),
    ],
)
def test_space_refuses_bad_dimensions(table, match):
    with pytest.raises(ValueError, match=match):
        space_from_dict(table)


def test_space_refuses_unknown_keys_with_close_matches():
    space = space_from_dict({"controller.lamda2": {"low": 1.0, "high": 2.0}})
    with pytest.raises(ValueError, match="did you mean controller.lambda2"):
        space.check({"controller.lambda2": np.zeros(3), "controller.lambda1": np.zeros(3)})
    space = space_from_dict({"controller.lambda2[5]": {"low": 1.0, "high": 2.0}})
    with pytest.raises(ValueError, match="index out of range"):
        space.check({"controller.lambda2": np.zeros(3)})
    space = space_from_dict(
        {"controller.lambda2": {"low": 1.0, "high": 2.0},
         "controller.lambda2[1]": {"low": 1.0, "high": 2.0}}
    )  # fmt: skip
    with pytest.raises(ValueError, match="same parameter entry"):
        space.check({"controller.lambda2": np.zeros(3)})


@pytest.mark.parametrize(
    "change, match",
    [
        ({"tuning": {"sampler": "grid"}}, "sampler must be one of"),
        ({"tuning": {"trails": 3}}, "unknown key"),
        ({"racing": {"first": 16, "factor": 2, "runs": 8}}, "must not exceed"),
        ({"validation": {"seed": 11}}, "is the tuning seed"),
        ({"objective": {"thrust": "rms"}}, "thrust must be one of"),
        ({"constraints": {"min_disk_margin": -1.0}}, "must be a number > 0"),
        ({"bogus": {}}, "unknown key"),
    ],
)
def test_config_refuses_bad_values(change, match):
    with pytest.raises(ValueError, match=match):
        tuning_from_dict(_doc(**change))


def test_racing_rungs():
    assert Racing(first=25, factor=2, runs=200).rungs == [25, 50, 100, 200]
    assert Racing(first=30, factor=3, runs=200).rungs == [30, 90, 200]
    assert Racing(first=200, factor=2, runs=200).rungs == [200]


class _Synthetic:
    """A noisy objective with a known optimum: P(held) peaks at lambda2 = 12.

    Common random numbers: run i holds when U_i < p(lambda2), the U_i fixed, so a
    candidate's held count is a deterministic, monotone function of p.
    """

    optimum = 12.0

    def __init__(self):
        self.u = np.random.default_rng(5).random(400)

    def p(self, lam):
        return 0.9 * np.exp(-np.log(lam / self.optimum) ** 2 / 0.5)

    def __call__(self, values, runs):
        held = int(np.sum(self.u[:runs] < self.p(values["controller.lambda2"])))
        return {
            "n": runs, "held": held, "p_held": held / runs, "n_controllable": runs,
            "held_controllable": held, "p_held_controllable": held / runs,
            "lower_bound": lower_bound(held, runs), "lower_bound_held": lower_bound(held, runs),
            "thrust": 1.0, "peak_thrust_max": 1.0,
        }  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("sampler", ["tpe", "cmaes"])
def test_tuner_recovers_a_known_optimum_of_a_noisy_objective(tmp_path, sampler):
    config = tuning_from_dict(
        _doc(
            tuning={"name": "synthetic", "sampler": sampler, "trials": 30, "sampler_seed": 3},
            racing={"first": 100, "factor": 2, "runs": 400},
        )
    )
    res = run_tuning(config, tmp_path / "study", evaluator=_Synthetic(), progress=False)
    best = res["best"]
    assert best is not None
    # The plateau of equal held counts around the optimum is a few per cent wide.
    assert abs(math.log(best["controller.lambda2"] / _Synthetic.optimum)) < 0.15
    trials = res["trials"]
    assert (trials["state"] == "PRUNED").any()  # racing cut some candidates short
    assert {"study.db", "trials.parquet", "report.md", "convergence.png"} <= {
        f.name for f in (tmp_path / "study").iterdir()
    }


class _ScalarLoop:
    """A simple loop whose optimum is analytic, simulated with python-control.

    Plant x' = u + w with a constant disturbance w drawn per run (common random numbers:
    the draws are fixed), x(0) = X0, proportional control u = -k x, prescribed bound
    |x(t)| < rho(t) = (RHO0 - RHO_INF) exp(-A t) + RHO_INF on [0, T].  In closed form
    x(t) = X0 exp(-k t) + (w / k)(1 - exp(-k t)), which for w >= 0 decreases with k at
    every t: run i holds exactly for k above a threshold k_i, and the peak thrust
    max |u| = k X0 grows with k.  The lexicographic optimum (every run held, then the least
    thrust) is therefore k* = max_i k_i, found here by bisection on the closed form.
    """

    X0, RHO0, RHO_INF, A, T = 0.5, 1.0, 0.05, 2.0, 4.0
    key = "controller.lambda1"  # a key of the campaign's loop, so the space is checked

    def __init__(self, runs=16):
        self.w = np.random.default_rng(7).uniform(0.0, 0.1, runs)
        self.t = np.linspace(0.0, self.T, 401)
        self.rho = (self.RHO0 - self.RHO_INF) * np.exp(-self.A * self.t) + self.RHO_INF

    def closed_form(self, k, w):
        return self.X0 * np.exp(-k * self.t) + (w / k) * (1.0 - np.exp(-k * self.t))

    def threshold(self, w):
        lo, hi = 0.1, 100.0  # held at hi, lost at lo (checked)
        assert np.all(self.closed_form(hi, w) < self.rho)
        assert not np.all(self.closed_form(lo, w) < self.rho)
        for _ in range(60):
            mid = np.sqrt(lo * hi)
            lo, hi = (lo, mid) if np.all(self.closed_form(mid, w) < self.rho) else (mid, hi)
        return hi

    def optimum(self):
        return max(self.threshold(w) for w in self.w)

    def simulate(self, k, runs):
        import control as ct

        w = self.w[:runs]
        loop = ct.nlsys(lambda t, x, u, p: -k * x + w, None, states=runs, inputs=0)
        res = ct.input_output_response(
            loop, self.t, 0, np.full(runs, self.X0), solve_ivp_method="RK45",
            solve_ivp_kwargs=dict(rtol=1e-9, atol=1e-11),
        )  # fmt: skip
        return res.states

    def __call__(self, values, runs):
        from ftcblocks.tuning.objective import Objective

        k = values[self.key]
        x = self.simulate(k, runs)
        held = np.all(np.abs(x) < self.rho, axis=1)
        table = pd.DataFrame({
            "run": np.arange(runs), "status": "ok", "controllable": True,
            "outcome": np.where(held, "held", "bound_lost"),
            "max_abs_u": np.max(np.abs(k * x), axis=1),
        })  # fmt: skip
        return table_statistics(table, Objective())


def test_scalar_loop_simulation_equals_its_closed_form():
    loop = _ScalarLoop()
    k = loop.optimum()
    assert_allclose(loop.simulate(k, 16), [loop.closed_form(k, w) for w in loop.w], atol=1e-8)


@pytest.mark.slow  # about 45 s: 40 trials of python-control simulations and SQLite writes
def test_tuner_recovers_the_analytic_optimum_of_a_simple_loop(tmp_path):
    loop = _ScalarLoop()
    k_star = loop.optimum()
    config = tuning_from_dict(
        _doc(
            tuning={"name": "scalar", "sampler": "tpe", "trials": 40, "sampler_seed": 2},
            space={loop.key: {"low": 0.5, "high": 20.0, "log": True}},
            racing={"first": 4, "factor": 2, "runs": 16},
        )
    )
    res = run_tuning(config, tmp_path / "scalar", evaluator=loop, progress=False)
    k_best = res["best"][loop.key]
    # Every run held (k above the threshold, up to the solver's accuracy), and the least
    # thrust among those: within 5 % above k* (the sampler is seeded; measured 1.0 % above).
    assert k_star * (1 - 1e-4) <= k_best <= k_star * 1.05, (k_best, k_star)
    stats = loop({loop.key: k_best}, 16)
    assert stats["held_controllable"] == 16


def _toml(doc) -> str:
    """A small TOML writer for the test documents (tables of scalars and lists)."""

    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return f'"{v}"'
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f'"{k}" = {val(x)}' for k, x in v.items()) + " }"
        return repr(v)

    lines = []

    def table(prefix, body):
        scalars = {k: v for k, v in body.items() if not isinstance(v, (dict, list))
                   or (isinstance(v, dict) and prefix in ("space", "campaign.dispersions"))
                   or (isinstance(v, list) and not (v and isinstance(v[0], dict)))}  # fmt: skip
        lines.append(f"[{prefix}]")
        lines.extend(f'"{k}" = {val(v)}' for k, v in scalars.items())
        for k, v in body.items():
            if k in scalars:
                continue
            if isinstance(v, list):
                for item in v:
                    lines.append(f"[[{prefix}.{k}]]")
                    lines.extend(f'"{a}" = {val(b)}' for a, b in item.items())
            else:
                table(f"{prefix}.{k}", v)

    for name, body in doc.items():
        table(name, body)
    return "\n".join(lines) + "\n"


def _write(tmp_path, **sections):
    path = tmp_path / "tune.toml"
    path.write_text(_toml(_doc(**sections)))
    return path


def _study_states(out):
    from ftcblocks.tuning import study_trials

    return study_trials(out)


def test_every_candidate_sees_the_same_draws_and_the_holdout_others(tmp_path):
    config = tuning_from_dict(_doc(tuning={"name": "crn", "trials": 3, "sampler_seed": 1}))
    res = run_tuning(config, tmp_path / "crn", progress=False)
    from ftcblocks.campaigns import read_runs

    draws = ["fault.effectiveness[0]", "fault.bias[1]"]
    tables = [read_runs(f) for f in sorted((tmp_path / "crn" / "evaluations").iterdir())]
    tables += [read_runs(tmp_path / "crn" / "validation" / "baseline")]
    assert len(tables) >= 3
    ref = tables[0].sort_values("run").set_index("run")[draws]
    for t in tables[1:-1]:
        t = t.sort_values("run").set_index("run")[draws]
        assert_allclose(t.to_numpy(), ref.loc[t.index].to_numpy(), rtol=0, atol=0)
    held_out = tables[-1].sort_values("run").set_index("run")[draws]
    assert res["validation"]["holdout_seed"] != res["validation"]["tuning_seed"]
    assert not np.any(held_out.to_numpy() == ref.loc[held_out.index].to_numpy())
    val = res["validation"]
    for name in ("baseline", "best"):
        e = val[name]
        assert e["runs"] == 8 and 0 <= e["p_held_interval95"][0] <= e["p_held"]
        assert e["thrust"]["peak"]["q1"] >= e["thrust"]["peak"]["q0.5"]
    best = (tmp_path / "crn" / "best.toml").read_text()
    assert "[controller_gains]" in best and "lambda2" in best


def test_best_files_carry_a_tuned_key_that_is_not_a_scenario_value(tmp_path):
    """The saturation-aware law's k_xi is a loop key but no scenario field: best.toml names
    it in a comment and still loads; best_params.toml carries it."""
    from ftcblocks._toml import tomllib
    from ftcblocks.paper import paper_loop
    from ftcblocks.scenario_files import load_scenario
    from ftcblocks.tuning.report import _write_best

    camp = {**CAMPAIGN, "variants": [{"name": "sat", "saturation": "auxiliary"}]}
    space = {k: {"low": 1.0, "high": 9.0} for k in ("controller.lambda2", "controller.k_xi")}
    config = tuning_from_dict(_doc(campaign=camp, space=space))
    values = {"controller.lambda2": 7.0, "controller.k_xi": 3.0}
    best, params = _write_best(config, tmp_path, values)
    text = best.read_text()
    assert "Tuned but not scenario values: controller.k_xi" in text
    assert_allclose(paper_loop(load_scenario(best)).params["controller.lambda2"], 7.0, rtol=0)
    table = tomllib.loads(params.read_text())["params"]
    assert_allclose(table["controller.k_xi"], 3.0, rtol=0)
    assert_allclose(table["controller.lambda2"], 7.0, rtol=0)


def test_margin_constraint_marks_candidates_infeasible(tmp_path):
    config = tuning_from_dict(
        _doc(tuning={"name": "margin", "trials": 2}, constraints={"min_disk_margin": 0.99,
             "n_freq": 40})  # fmt: skip
    )
    res = run_tuning(config, tmp_path / "m", progress=False)
    t = res["trials"]
    assert (t["value"] < -1).all() and (t["feasible"] == False).all()  # noqa: E712
    assert (t["disk_margin"] < 0.99).all()
    assert res["best"] is None
    assert not (tmp_path / "m" / "evaluations").exists()  # no run was spent on them
    assert "No feasible candidate" in (tmp_path / "m" / "report.md").read_text()


@pytest.mark.slow
def test_a_killed_study_resumes_without_losing_or_repeating(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    from ftcblocks.campaigns import read_runs

    cfg = _write(tmp_path, tuning={"name": "kill", "trials": 5, "sampler_seed": 2})
    out = tmp_path / "k"
    cmd = [sys.executable, "-m", "ftcblocks", "tune", str(cfg), "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    before = None
    deadline = time.monotonic() + 600
    while time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.5)
        if (out / "study.db").exists():
            try:
                t = _study_states(out)
            except Exception:  # the database is being created
                continue
            if len(t) and (t["state"] == "COMPLETE").sum() >= 1 and (t["state"] == "RUNNING").any():
                before = t
                break
    assert before is not None, "the study never had a finished and a running trial"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done_before = before[before["state"] == "COMPLETE"].set_index("number")["value"]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr
    after = _study_states(out)
    assert ((after["state"] == "COMPLETE") | (after["state"] == "PRUNED")).sum() == 5
    # Nothing finished was lost or changed.
    kept = after.set_index("number").loc[done_before.index, "value"]
    assert_allclose(kept.to_numpy(), done_before.to_numpy(), rtol=0, atol=0)
    # The interrupted trial was failed and its parameters queued again.
    assert (after["state"] == "FAIL").sum() >= 1
    assert "retry_of" in after and after["retry_of"].notna().any()
    # No run was simulated twice: every candidate folder holds each run once.
    for folder in (out / "evaluations").iterdir():
        t = read_runs(folder)
        assert not t.duplicated(["variant", "run"]).any()


def test_a_trial_left_running_is_failed_and_queued_again(tmp_path):
    # What a kill leaves: a trial RUNNING in the database with nobody working on it.
    from ftcblocks.tuning.study import _check_manifest, _study

    config = tuning_from_dict(_doc(tuning={"name": "stale", "trials": 3, "sampler_seed": 2}))
    out = tmp_path / "s"
    _check_manifest(out, config)
    study = _study(config, out)
    stale = study.ask()
    lam = stale.suggest_float("controller.lambda2", 1.0, 100.0, log=True)
    res = run_tuning(config, out, evaluator=_Synthetic(), progress=False)
    t = res["trials"]
    assert t.loc[t["number"] == stale.number, "state"].item() == "FAIL"
    retried = t[t["retry_of"] == stale.number]
    assert len(retried) == 1 and retried["state"].item() in ("COMPLETE", "PRUNED")
    assert retried["controller.lambda2"].item() == lam
    assert t["state"].isin(["COMPLETE", "PRUNED"]).sum() == 3


@pytest.mark.slow
def test_two_workers_share_one_study(tmp_path):
    config = tuning_from_dict(_doc(tuning={"name": "two", "trials": 6, "sampler_seed": 4}))
    res = run_tuning(config, tmp_path / "w", workers=2, progress=False, evaluator=_Synthetic())
    t = res["trials"]
    finished = t[t["state"].isin(["COMPLETE", "PRUNED"])]
    assert len(finished) >= 6
    assert finished["number"].is_unique
    # Both processes wrote trials into the one database.
    assert t["datetime_start"].notna().all()
    # More trials on a rerun add trials; none is repeated.
    res2 = run_tuning(config, tmp_path / "w", trials=8, progress=False, evaluator=_Synthetic())
    t2 = res2["trials"]
    assert (t2["state"].isin(["COMPLETE", "PRUNED"])).sum() >= 8
    assert set(finished["number"]) <= set(t2["number"])


def test_another_study_in_the_same_folder_is_refused(tmp_path):
    config = tuning_from_dict(_doc(tuning={"name": "one", "trials": 1}))
    run_tuning(config, tmp_path / "x", progress=False, validate=False)
    other = config.with_(objective=Objective(confidence=0.9))
    with pytest.raises(ValueError, match="different tuning study"):
        run_tuning(other, tmp_path / "x", progress=False, validate=False)


@pytest.mark.parametrize("name", ["paper.toml", "flight.toml"])
def test_shipped_tuning_files_load(name):
    from pathlib import Path

    from ftcblocks.tuning import load_tuning

    path = Path(__file__).resolve().parents[1] / "analysis" / "tuning" / name
    config = load_tuning(path)
    loop = config.design_campaign().build_loop(config.design_campaign().variants[0])
    config.space.check(loop.params)
    assert config.holdout_seed != config.seed
    assert config.racing.rungs == [50, 100, 200]
