"""Running campaigns (ftcblocks.campaigns.runner): values reach the blocks, the table is
the same whatever the executor and chunking, a killed campaign resumes, failures are kept."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

from ftcblocks.campaigns import (
    Campaign,
    Dispersions,
    Normal,
    Retention,
    Uniform,
    Variant,
    parse_key,
    read_runs,
    read_trajectories,
    rerun,
    run_campaign,
)
from ftcblocks.campaigns.runner import run_chunk
from ftcblocks.campaigns.summary import run_metrics
from ftcblocks.engines.api import simulate_batch
from ftcblocks.paper import paper_loop

H = 1e-3


def _disp(seed=1, **extra):
    random = {
        "fault.effectiveness": (parse_key("fault.effectiveness"), Uniform(0.2, 0.95)),
        "fault.bias": (parse_key("fault.bias"), Normal([2.0, 3.0, 0.0, 0.0], 0.4)),
        **extra,
    }
    return Dispersions({k: v for k, v in random.items()}, seed=seed)


def _campaign(**kw):
    base = dict(
        variants=(
            Variant("ppb", {"controller": "ppb"}),
            Variant("bs", {"controller": "backstepping"}),
        ),
        dispersions=_disp(),
        runs=4,
        t_final=0.3,
        chunk_size=2,
        output_step=0.01,
    )
    base.update(kw)
    return Campaign(**base)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref")
    camp = _campaign()
    return camp, run_campaign(camp, out, progress=False), out


def test_dispersed_values_reach_the_fault_block(tmp_path):
    # Read what the fault block delivered: ua = lam * u + du per thruster (onset 0, no
    # ramp, no limit), so a least-squares line of ua on u over the run gives the
    # effectiveness and bias actually simulated.
    camp = _campaign(
        variants=(Variant("ppb"),),
        retention=Retention(mode="signals", signals=("u", "ua")),
        runs=5,
    )
    table = run_campaign(camp, tmp_path, progress=False)
    traj = read_trajectories(tmp_path)
    assert set(traj["run"]) == set(range(5))
    for run, sub in traj.groupby("run"):
        row = table[table["run"] == run].iloc[0]
        for i in range(4):
            u, ua = sub[f"u[{i}]"].to_numpy(), sub[f"ua[{i}]"].to_numpy()
            lam, bias = np.linalg.lstsq(np.c_[u, np.ones_like(u)], ua, rcond=None)[0]
            assert_allclose(lam, row[f"fault.effectiveness[{i}]"], rtol=1e-9)
            assert_allclose(bias, row[f"fault.bias[{i}]"], rtol=1e-9, atol=1e-9)
    # And the draws differ between runs (a campaign that ignored them would not).
    assert table["fault.effectiveness[0]"].nunique() == 5


def test_random_onset_reaches_the_fault_block(tmp_path):
    camp = _campaign(
        variants=(Variant("ppb"),),
        dispersions=Dispersions(
            {"fault.onset": (parse_key("fault.onset"), Uniform(0.02, 0.25))}, seed=9
        ),
        params={"fault.ramp": np.zeros(4)},
        output_step=H,
        runs=3,
        retention=Retention(mode="signals", signals=("u", "ua")),
    )
    table = run_campaign(camp, tmp_path, progress=False)
    traj = read_trajectories(tmp_path)
    lam, bias = np.array([0.5, 1, 1, 0.7]), np.array([2.0, 3.0, 0.0, 0.0])
    for run, sub in traj.groupby("run"):
        row = table[table["run"] == run].iloc[0]
        t = sub["time"].to_numpy()
        for i in range(4):
            faulty = np.abs(sub[f"ua[{i}]"] - sub[f"u[{i}]"]).to_numpy() > 1e-12
            if lam[i] == 1 and bias[i] == 0:
                assert not faulty.any()  # a healthy thruster stays healthy
                continue
            # The first faulty sample is the first at or after the drawn onset.
            onset = row[f"fault.onset[{i}]"]
            assert t[np.argmax(faulty)] == t[t >= onset - 1e-12][0]
            assert not faulty[t < onset - 1e-12].any()


DRAWN = [f"fault.{k}[{i}]" for k in ("effectiveness", "bias") for i in range(4)]


def _same(table, ref, *, exact):
    # The draws and what happened are always identical.  With the same chunks the numbers
    # are bit-identical whatever the executor; with other chunks the batched arithmetic
    # (numpy's matmul over a batch of another width, e.g. one column) may round the last
    # bit differently, so metrics agree to 1e-12 relative.
    pd.testing.assert_frame_equal(
        table[DRAWN + ["variant", "run", "status"]],
        ref[DRAWN + ["variant", "run", "status"]],
        check_exact=True,
    )
    if exact:
        pd.testing.assert_frame_equal(table, ref, check_exact=True)
    else:
        pd.testing.assert_frame_equal(table, ref, check_exact=False, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize(
    "chunk, scheduler, kw",
    [
        (1, "inproc", {}),
        (3, "inproc", {}),
        (2, "processes", {}),
        (2, "dask", {"dask_processes": False}),
    ],
)
def test_same_table_for_any_chunk_size_and_executor(reference, tmp_path, chunk, scheduler, kw):
    camp, ref, _ = reference
    assert len(ref) == 8 and list(ref["variant"].unique()) == ["ppb", "bs"]
    table = run_campaign(
        camp.with_(chunk_size=chunk),
        tmp_path,
        scheduler=scheduler,
        workers=2,
        progress=False,
        **kw,
    )
    _same(table, ref, exact=chunk == camp.chunk_size)


def test_interpreter_gives_the_compiled_engines_table(reference, tmp_path):
    camp, ref, _ = reference
    assert camp.engine == "compiled"  # the default
    table = run_campaign(camp.with_(engine="interpreted"), tmp_path, progress=False)
    _same(table, ref, exact=False)


def test_engine_fast_is_a_deprecated_name_of_compiled():
    with pytest.warns(DeprecationWarning, match="engine='fast' is deprecated"):
        camp = _campaign(engine="fast")
    assert camp.engine == "compiled"


def test_unknown_engine_is_named():
    with pytest.raises(ValueError, match=r"engine 'warp' is not known; allowed: \['compiled'"):
        _campaign(engine="warp")


def test_killed_campaign_resumes_to_the_same_table(reference, tmp_path):
    camp, ref, _ = reference
    seen = []

    def kill_after_two(res):
        seen.append(res.runs)
        if len(seen) == 2:
            raise KeyboardInterrupt  # as a user's Ctrl-C between chunks

    with pytest.raises(KeyboardInterrupt):
        run_campaign(camp, tmp_path, progress=False, on_chunk=kill_after_two)
    assert len(list((tmp_path / "runs").glob("*.parquet"))) == 2
    again = []
    table = run_campaign(camp, tmp_path, progress=False, on_chunk=lambda r: again.append(r))
    pd.testing.assert_frame_equal(table, ref, check_exact=True)
    rerun_runs = sorted((r.variant, x) for r in again for x in r.runs)
    assert len(rerun_runs) == 8 - 4 and len(set(rerun_runs)) == len(rerun_runs)


def test_deleted_chunk_is_run_again_and_nothing_else(reference, tmp_path):
    camp, ref, out = reference
    shutil.copytree(out, tmp_path / "c")
    files = sorted((tmp_path / "c" / "runs").glob("*.parquet"))
    files[1].unlink()
    (tmp_path / "c" / "runs" / ".half-written.parquet.tmp").write_bytes(b"PAR1 garbage")
    again = []
    table = run_campaign(camp, tmp_path / "c", progress=False, on_chunk=again.append)
    assert sum(len(r.runs) for r in again) == 2
    pd.testing.assert_frame_equal(table, ref, check_exact=True)


def test_growing_runs_extends_and_another_seed_is_refused(reference, tmp_path):
    camp, ref, out = reference
    shutil.copytree(out, tmp_path / "c")
    more = run_campaign(camp.with_(runs=6), tmp_path / "c", progress=False)
    assert len(more) == 12
    pd.testing.assert_frame_equal(
        more[more["run"] < 4].reset_index(drop=True), ref, check_exact=True
    )
    with pytest.raises(ValueError, match="different campaign"):
        run_campaign(camp.with_seed(2), tmp_path / "c", progress=False)


def test_a_run_that_raises_is_recorded_and_the_others_go_on(tmp_path):
    # Effectiveness above 1 is refused by the fault block (ValueError): the batch raises,
    # is retried run by run, and only the runs with a bad draw are recorded as failed.
    camp = _campaign(
        variants=(Variant("ppb"),),
        dispersions=Dispersions(
            {"fault.effectiveness[0]": (parse_key("fault.effectiveness[0]"), Uniform(0.5, 1.4))},
            seed=3,
        ),
        runs=8,
        chunk_size=4,
    )
    table = run_campaign(camp, tmp_path, progress=False)
    bad = table["fault.effectiveness[0]"] > 1.0
    assert 0 < bad.sum() < 8  # the seed gives both kinds
    assert (table.loc[bad, "status"] == "error").all()
    # (the compiled engine names the run of the batch it was retried in: run 0)
    message = r"ValueError: params_batch run 0: fault.effectiveness must lie in \[0, 1\]"
    assert table.loc[bad, "message"].str.contains(message).all()
    assert table.loc[bad, "min_margin"].isna().all()
    assert (table.loc[~bad, "status"] == "ok").all()
    assert table.loc[~bad, "min_margin"].notna().all()


def test_bound_loss_is_recorded_with_time_and_axis(tmp_path):
    # The as-printed effectiveness without bias: the PPB loop leaves the bound at ~0.8 s;
    # the row says when and where, as the engine reported it.
    lam = np.array([0.5, 0.0, 0.0, 0.3])
    camp = _campaign(
        variants=(Variant("ppb"),),
        dispersions=Dispersions(
            {"fault.bias[3]": (parse_key("fault.bias[3]"), Uniform(0.0, 0.01))}, seed=0
        ),
        params={"fault.effectiveness": lam, "fault.bias": np.zeros(4)},
        runs=1,
        t_final=0.9,
        retention=Retention(mode="failures", signals=("e",)),
    )
    row = run_campaign(camp, tmp_path, progress=False).iloc[0]
    kept = read_trajectories(tmp_path)  # a failed run's signals are retained
    assert list(kept["run"].unique()) == [0] and "e[1]" in kept
    direct = simulate_batch(
        paper_loop(),
        0.9,
        params={"fault.effectiveness": lam, "fault.bias": np.r_[0, 0, 0, row["fault.bias[3]"]]},
        n_runs=1,
        output_step=0.01,
        signals=["e"],
        progress=False,
    ).errors[0]
    assert row["status"] == "bound_violation" and not row["bound_held"]
    assert row["loss_time"] == direct.time and row["loss_axis"] == direct.axis
    assert 0.6 < row["loss_time"] < 0.9
    assert str(direct) == row["message"]
    # The loss is the (negative) smallest margin.
    assert row["min_margin"] < 0 and row["min_margin"] == -abs(direct.excess)


def test_rerun_reproduces_the_row(reference):
    camp, ref, _ = reference
    res = rerun(camp, "bs", [3, 1], output_step=camp.output_step)
    for b, run in enumerate([3, 1]):
        row = run_metrics(
            res.time,
            res.output_labels,
            res.outputs[:, :, b],
            res.errors[b],
            opts=camp.metrics,
            t_final=camp.t_final,
        )
        ref_row = ref[(ref["variant"] == "bs") & (ref["run"] == run)].iloc[0]
        for k, v in row.items():
            assert ref_row[k] == v or (pd.isna(v) and pd.isna(ref_row[k])), k


def test_worst_retention_keeps_the_k_smallest_margins(tmp_path):
    camp = _campaign(retention=Retention(mode="worst", worst_k=2, signals=("e",)), t_final=0.3)
    table = run_campaign(camp, tmp_path, progress=False)
    worst = read_trajectories(tmp_path, worst=True)
    for name, sub in table.groupby("variant"):
        expect = sub.nsmallest(2, "min_margin")["run"].tolist()
        assert sorted(worst[worst["variant"] == name]["run"].unique()) == sorted(expect)
    # Full resolution: every step of the loop.
    assert_allclose(np.diff(worst["time"].unique()[:3]), H, rtol=1e-9)


@pytest.mark.parametrize("batched", [True, False])
def test_thruster_matrix_dispersion_reaches_the_plant(tmp_path, monkeypatch, batched):
    # J entries are dispersed like any key: batched by an engine that can, else run by run;
    # either way each run is the single simulation with its own J.
    from ftcblocks.campaigns import runner

    monkeypatch.setitem(runner.ENGINE_BATCHES_MATRICES, "compiled", batched)
    camp = _campaign(
        variants=(Variant("ppb"),),
        dispersions=Dispersions(
            {"plant.J[0, 0]": (parse_key("plant.J[0, 0]"), Normal(1.0, 0.05))}, seed=4
        ),
        runs=2,
        t_final=0.2,
    )
    table = run_campaign(camp, tmp_path, progress=False)
    assert (table["status"] == "ok").all()
    loop = paper_loop()
    for _, row in table.iterrows():
        J = np.array(loop.params["plant.J"], float)
        J[0, 0] = row["plant.J[0, 0]"]
        res = simulate_batch(
            loop, 0.2, params={"plant.J": J}, n_runs=1, output_step=0.01, progress=False
        )
        m = run_metrics(
            res.time,
            res.output_labels,
            res.outputs[:, :, 0],
            None,
            opts=camp.metrics,
            t_final=0.2,
        )
        assert_allclose(m["control_energy"], row["control_energy"], rtol=1e-12)
    assert table["control_energy"].nunique() == 2


def test_initial_state_dispersion_reaches_the_plant(tmp_path):
    # x0[i] is state i of the loop: the plant's attitude at t = 0 is the drawn one.
    loop = paper_loop()
    phi = loop.state_labels.index("plant_phi")
    camp = _campaign(
        variants=(Variant("ppb"),),
        dispersions=Dispersions(
            {f"x0[{phi}]": (parse_key(f"x0[{phi}]"), Uniform(0.3, 0.7))}, seed=2
        ),
        runs=3,
        t_final=0.05,
        retention=Retention(mode="signals", signals=("chi1",)),
    )
    table = run_campaign(camp, tmp_path, progress=False)
    traj = read_trajectories(tmp_path)
    first = traj[traj["time"] == 0].set_index("run")["chi1[0]"]
    assert_allclose(first.to_numpy(), table[f"x0[{phi}]"].to_numpy(), rtol=1e-15)
    assert table[f"x0[{phi}]"].nunique() == 3


def test_bad_scheduler_and_workers(tmp_path):
    camp = _campaign(runs=1)
    with pytest.raises(ValueError, match="scheduler 'threads' is not known"):
        run_campaign(camp, tmp_path, scheduler="threads")
    with pytest.raises(ValueError, match="workers must be"):
        run_campaign(camp, tmp_path, scheduler="processes", workers=0)


def test_chunk_of_a_loop_that_cannot_be_built_is_recorded():
    def broken(**kw):
        raise RuntimeError("no loop today")

    res = run_chunk(_campaign(factory=broken), 0, [0, 1])
    assert list(res.table["status"]) == ["error", "error"]
    assert res.table["message"].str.contains("RuntimeError: no loop today").all()


def test_manifest_written(reference):
    camp, _, out = reference
    manifest = json.loads((out / "campaign.json").read_text())
    assert manifest["fingerprint"] == camp.fingerprint()
    assert [v["name"] for v in manifest["campaign"]["variants"]] == ["ppb", "bs"]
    assert read_runs(out).shape[0] == 8


@pytest.mark.parametrize(
    "change, match",
    [
        (
            dict(dispersions=_disp(**{"fault.bais": (parse_key("fault.bais"), Uniform(0, 1))})),
            r"dispersed key 'fault.bais': unknown parameter 'fault.bais'; did you mean fault.bias",
        ),
        (
            dict(params={"fault.onsett": 0.0}),
            r"\[params\] 'fault.onsett': unknown parameter 'fault.onsett'; "
            r"did you mean fault.onset",
        ),
        (
            dict(variants=(Variant("ok"), Variant("typo", {"obsrver": "tlo"}))),
            r"variant 'typo': unknown key\(s\) \['obsrver'\].*did you mean observer",
        ),
    ],
)
def test_a_refused_campaign_writes_nothing(tmp_path, change, match):
    """Before, a bad key still wrote campaign.json and runs/, and blocked the folder."""
    out = tmp_path / "c"
    with pytest.raises(ValueError, match=match):
        run_campaign(_campaign(runs=1, **change), out, progress=False)
    assert not out.exists()


def test_an_unreachable_scheduler_writes_nothing(tmp_path):
    import dask

    out = tmp_path / "c"
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        with pytest.raises(OSError, match=r"scheduler 'tcp://127.0.0.1:9' cannot be reached"):
            run_campaign(_campaign(runs=1), out, scheduler="tcp://127.0.0.1:9", progress=False)
    assert not out.exists()


@pytest.mark.slow
def test_a_folder_holding_no_run_is_reused(reference, tmp_path):
    """A folder left by a refused start (manifest, empty runs/) is not 'another campaign'."""
    camp, ref, out = reference
    folder = tmp_path / "c"
    (folder / "runs").mkdir(parents=True)
    shutil.copy(out / "campaign.json", folder / "campaign.json")
    other = camp.with_seed(2)
    table = run_campaign(other.with_(variants=other.variants[:1], runs=1), folder, progress=False)
    assert len(table) == 1
    manifest = json.loads((folder / "campaign.json").read_text())
    assert manifest["campaign"]["seed"] == 2  # the manifest now describes the runs it holds


def test_the_report_counts_the_runs_in_its_table(reference):
    """Before: after --runs 4 then --runs 2 on one folder it said "2 runs per variant"."""
    from ftcblocks.campaigns.report import markdown_report, summarize

    camp, ref, out = reference
    smaller = camp.with_(runs=2)
    report = markdown_report(ref, smaller, [])
    assert "4 runs per variant in the table" in report and "2 runs per variant" not in report
    assert "inverted empirical CDF" in report
    assert summarize(ref, smaller)["runs_per_variant"] == {"ppb": 4, "bs": 4}
    uneven = ref[~((ref["variant"] == "bs") & (ref["run"] == 3))]
    assert "runs per variant: ppb 4, bs 3 in the table" in markdown_report(uneven, camp, [])
