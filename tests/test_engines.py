"""Tests of the interpreter (ftcblocks.engines.interpreted) and ftcblocks.flatten against
python-control on the same diagrams, and of the engine front's names.

Tolerances: sampled-data diagrams are stepped by the same block functions in the same
order, so the interpreter and python-control agree to 1e-9 (in practice bit for bit); continuous
diagrams are integrated by the same SciPy solver with rtol = 1e-6, atol = 1e-8, so they
agree to that tolerance.  Horizons are short (0.2-3 s) to keep the file fast.
"""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks.engines.api import simulate, trajectory_frame
from ftcblocks.engines.core import get_flat
from ftcblocks.engines.interpreted import simulate_batch
from ftcblocks.errors import BoundViolationError
from ftcblocks.flatten import flatten
from ftcblocks.paper import paper_loop

RTOL, ATOL = 1e-6, 1e-8
SAMPLED_TOL = 1e-9
#: Paper's effectiveness (as loss factors), a milder and a harsher one, and the as-printed
#: values (two thrusters delivering nothing), as columns: a batch of B = 4.
EFFECTIVENESS = np.array(
    [[0.5, 0.8, 0.4, 0.5], [1.0, 0.9, 0.8, 0.0], [1.0, 1.0, 0.9, 0.0], [0.7, 0.9, 0.6, 0.3]]
)


def simulate_interpreted(loop, t_final, **kw):
    return simulate(loop, t_final, engine="interpreted", **kw)


@pytest.fixture(scope="module")
def sampled_loop():
    return paper_loop()


@pytest.fixture(scope="module")
def continuous_loop():
    return paper_loop(timebase="continuous")


def _control(loop, t_final, step=1e-3):
    T = np.arange(int(round(t_final / step)) + 1) * step
    kwargs = {}
    if loop.dt == 0:
        kwargs = dict(solve_ivp_method="RK45", solve_ivp_kwargs=dict(rtol=RTOL, atol=ATOL))
    return ct.input_output_response(loop, T, 0, loop.ftc.x0, **kwargs)


def test_sampled_matches_python_control(sampled_loop):
    ref = _control(sampled_loop, 0.3)
    run = simulate_interpreted(sampled_loop, 0.3, return_states=True)
    assert run.output_labels == ref.output_labels
    assert_allclose(run.time, ref.time, rtol=0, atol=1e-15)
    assert_allclose(run.states, ref.states, rtol=0, atol=SAMPLED_TOL)
    assert_allclose(run.outputs, ref.outputs, rtol=0, atol=SAMPLED_TOL)
    assert run.violation is None


def test_continuous_matches_python_control(continuous_loop):
    ref = _control(continuous_loop, 0.3)
    run = simulate_interpreted(continuous_loop, 0.3, rtol=RTOL, atol=ATOL, return_states=True)
    assert_allclose(run.states, ref.states, rtol=RTOL, atol=10 * ATOL)
    assert_allclose(run.outputs, ref.outputs, rtol=RTOL, atol=10 * ATOL)


def test_engine_fast_is_a_deprecated_name_of_compiled(sampled_loop):
    with pytest.warns(DeprecationWarning, match="engine='fast' is deprecated"):
        via = simulate(sampled_loop, 0.1, engine="fast")
    direct = simulate(sampled_loop, 0.1, engine="compiled")
    interpreted = simulate_interpreted(sampled_loop, 0.1)
    assert_allclose(via.outputs, direct.outputs, rtol=0, atol=0)
    assert_allclose(interpreted.outputs, direct.outputs, rtol=0, atol=0)


def test_evaluation_order_respects_feedthrough(sampled_loop):
    flat = get_flat(sampled_loop)
    order = flat.order_names
    # The observer's d̂ feeds the controller, whose u feeds the fault; the plant has none.
    assert order.index("observer") < order.index("controller") < order.index("fault")
    blocks = {b.name: b for b in flat.blocks}
    assert not blocks["plant"].has_feedthrough
    obs = blocks["observer"]
    u_cols = [i for i, lab in enumerate(obs.sys.input_labels) if lab.startswith("u[")]
    assert not obs.feedthrough[:, u_cols].any()  # u only enters the observer's update


@pytest.mark.parametrize("timebase", ["sampled", "continuous"])
def test_batch_equals_single_runs(timebase, sampled_loop, continuous_loop):
    loop = sampled_loop if timebase == "sampled" else continuous_loop
    lam = EFFECTIVENESS[:, :3]  # B == 3 == number of axes: catches (3,B) vs (3,) mixups
    x0 = np.repeat(loop.ftc.x0[:, None], 3, axis=1)
    x0[0, 1] += 0.05
    t_final = 0.2
    batch = simulate_batch(
        loop,
        t_final,
        params_batch={"fault.effectiveness": lam},
        x0_batch=x0,
        rtol=RTOL,
        atol=ATOL,
        progress=False,
    )
    assert batch.ok.all()
    # The interpreter solves each run of a batch on its own: equal to single runs.
    rtol, atol = 0, 0
    for b in range(3):
        single = simulate_interpreted(
            loop,
            t_final,
            x0=x0[:, b],
            params={"fault.effectiveness": lam[:, b]},
            rtol=RTOL,
            atol=ATOL,
        )
        assert_allclose(batch.outputs[:, :, b].T, single.outputs, rtol=rtol, atol=atol)


def test_batch_of_model_parameters_equals_single_runs(sampled_loop):
    """ω₀ and σ per run: the plant's keys reach every block that uses the model."""
    omega0 = np.array([0.10312, 1.0312e-3, 0.05])
    sigma = np.array([-1.0, 1.0, 1.0])
    per_run = {"plant.omega0": omega0, "plant.sigma": sigma}
    t_final = 0.1
    batch = simulate_batch(sampled_loop, t_final, params_batch=per_run, progress=False)
    assert batch.ok.all()
    for b in range(3):
        single = simulate_interpreted(
            sampled_loop, t_final, params={key: val[b] for key, val in per_run.items()}
        )
        assert_allclose(batch.outputs[:, :, b].T, single.outputs, rtol=1e-12, atol=1e-12)


def test_batch_with_bound_violations_reports_failed_runs(sampled_loop):
    t_final = 3.0
    res = simulate_batch(
        sampled_loop,
        t_final,
        params_batch={"fault.effectiveness": EFFECTIVENESS},
        decimate=10,
        signals=["e", "bound"],
    )
    status = res.status
    assert list(status.status) == ["ok", "ok", "ok", "bound_violation"]
    single = simulate_interpreted(paper_loop("as-printed"), t_final, on_violation="truncate")
    failed = res.errors[3]
    assert isinstance(failed, BoundViolationError) and failed.run == 3
    assert failed.time == pytest.approx(single.violation.time, abs=1e-12)
    assert failed.axis == single.violation.axis
    assert "run 3" in str(failed)
    after = res.time >= failed.time
    assert np.isnan(res.outputs[after][:, :, 3]).all()
    assert np.isfinite(res.outputs[~after][:, :, 3]).all()
    assert np.isfinite(res.outputs[:, :, :3]).all()
    assert res.time[-1] == pytest.approx(t_final)
    assert res.output_labels == [f"e[{i}]" for i in range(3)] + [f"bound[{i}]" for i in range(3)]
    frame = res.to_frame()
    assert len(frame) == 4 * res.time.size
    assert list(frame.columns[:2]) == ["run", "time"]
    assert_allclose(frame.loc[frame.run == 1, "e[2]"].to_numpy(), res.output("e[2]")[:, 1])


@pytest.mark.parametrize("on_violation", ["raise", "truncate"])
def test_single_run_violation_like_simulate(on_violation):
    # A fast-shrinking bound makes the as-printed loop leave it early (t ≈ 0.2 s).
    loop = paper_loop("as-printed")
    params = {"performance.delta": np.full(3, 4.0)}
    if on_violation == "raise":
        with pytest.raises(BoundViolationError) as run_err:
            simulate_interpreted(loop, 0.4, params=params)
        with pytest.raises(BoundViolationError) as ctl_err:
            simulate(loop, 0.4, params=params)
        assert run_err.value.time == ctl_err.value.time
        assert str(run_err.value) == str(ctl_err.value)
        assert run_err.value.run is None
        return
    run = simulate_interpreted(loop, 0.4, params=params, on_violation="truncate")
    ref = simulate(loop, 0.4, params=params, on_violation="truncate")
    assert_allclose(run.time, ref.time, rtol=0, atol=1e-15)
    assert_allclose(run.outputs, ref.outputs, rtol=0, atol=SAMPLED_TOL)
    assert run.violation.time == ref.violation.time
    assert run.violation.axis == ref.violation.axis


def _lti_diagram(dt):
    """r = sin t → summing junction (r − y) → PI as an ss block → first-order plant.

    The plant is a NonlinearIOSystem written for 1-D signals only (``float(u[0])``): a
    Python block, run by the interpreter one run at a time.
    """
    ref = ct.nlsys(
        None, lambda t, x, u, p: np.array([np.sin(t)]), inputs=0, outputs=["r"], name="ref", dt=dt
    )
    err = ct.summing_junction(["r", "-y"], "e", name="sum", dt=dt)
    pi = ct.ss([[0.0]], [[1.0]], [[2.0]], [[3.0]], inputs=["e"], outputs=["v"], name="pi", dt=dt)

    def upd(t, x, u, p):
        rate = -p["k"] * x[0] + float(u[0])
        return np.array([rate if dt == 0 else x[0] + dt * rate])

    plant = ct.nlsys(
        upd,
        lambda t, x, u, p: x,
        inputs=["v"],
        outputs=["y"],
        states=1,
        name="plant",
        params={"k": 1.0},
        dt=dt,
    )
    return ct.interconnect([ref, err, pi, plant], inputs=[], outputs=["y", "e", "v"], dt=dt)


@pytest.mark.parametrize("dt", [0, 0.01])
def test_ss_and_summing_junction_diagram(dt):
    sys = _lti_diagram(dt)
    T = np.arange(201) * 0.01
    kwargs = {} if dt else dict(solve_ivp_kwargs=dict(rtol=RTOL, atol=ATOL))
    x0 = [0.1, 0.0]
    ref = ct.input_output_response(sys, T, 0, x0, **kwargs)
    run = simulate_interpreted(
        sys, 2.0, x0=x0, output_step=0.01, rtol=RTOL, atol=ATOL, return_states=True
    )
    tol = SAMPLED_TOL if dt else 10 * ATOL
    assert_allclose(run.states, ref.states, rtol=0 if dt else RTOL, atol=tol)
    assert_allclose(run.outputs, ref.outputs, rtol=0 if dt else RTOL, atol=tol)
    flat = get_flat(sys)
    assert {b.name: b.feedthrough_source for b in flat.blocks}["pi"] == "D matrix"
    ks = np.array([1.0, 2.0, 0.5])
    batch = simulate_batch(
        sys, 2.0, x0_batch=x0, params_batch={"k": ks}, output_step=0.01, rtol=RTOL, atol=ATOL
    )
    for b, k in enumerate(ks):
        single = simulate_interpreted(
            sys, 2.0, x0=x0, params={"k": k}, output_step=0.01, rtol=RTOL, atol=ATOL
        )
        assert_allclose(
            batch.outputs[:, :, b].T,
            single.outputs,
            rtol=0 if dt else 1e-4,
            atol=1e-12 if dt else 1e-5,
        )


def test_algebraic_loop_names_blocks():
    a = ct.nlsys(None, lambda t, x, u, p: 2.0 * u, inputs=["z"], outputs=["w"], name="alpha")
    b = ct.ss([], [], [], [[0.5]], inputs=["w"], outputs=["z"], name="beta")
    c = ct.nlsys(
        lambda t, x, u, p: -x + u, None, inputs=["w"], outputs=["q"], states=1, name="gamma"
    )
    sys = ct.interconnect([a, b, c], inputs=[], outputs=["q"])
    with pytest.raises(ValueError, match="algebraic loop") as err:
        flatten(sys)
    assert "through blocks ['alpha', 'beta']" in str(err.value)


def test_feedthrough_probe_and_declaration():
    # An output that multiplies its input by 0 does not depend on it: the probe sees that.
    a = ct.nlsys(None, lambda t, x, u, p: 0.0 * u + 1.0, inputs=["z"], outputs=["w"], name="alpha")
    b = ct.ss([], [], [], [[0.5]], inputs=["w"], outputs=["z"], name="beta")
    sys = ct.interconnect([a, b], inputs=[], outputs=["z"])
    flat = flatten(sys)
    assert flat.order_names == ["alpha", "beta"]
    # A real loop, declared away by the user, is accepted as declared.
    a2 = ct.nlsys(None, lambda t, x, u, p: u, inputs=["z"], outputs=["w"], name="alpha")
    with pytest.raises(ValueError, match="algebraic loop"):
        flatten(ct.interconnect([a2, b], inputs=[], outputs=["z"]))
    flat = flatten(ct.interconnect([a2, b], inputs=[], outputs=["z"]), feedthrough={"alpha": False})
    assert flat.blocks[0].feedthrough_source == "declared"


def test_bad_inputs_raise_value_error(sampled_loop):
    n = sampled_loop.nstates
    with pytest.raises(ValueError, match="x0"):
        simulate_interpreted(sampled_loop, 0.01, x0=np.zeros(n - 1))
    with pytest.raises(ValueError, match=r"\(129, B\)"):
        simulate_batch(sampled_loop, 0.01, x0_batch=np.zeros((3, n)))
    with pytest.raises(ValueError, match="batch sizes disagree"):
        simulate_batch(
            sampled_loop,
            0.01,
            x0_batch=np.zeros((n, 2)),
            params_batch={"fault.effectiveness": EFFECTIVENESS[:, :3]},
        )
    with pytest.raises(
        ValueError, match=r"^params_batch: unknown parameter 'fault.efectiveness'; did you mean"
    ):
        simulate_batch(sampled_loop, 0.01, params_batch={"fault.efectiveness": np.ones((4, 2))})
    with pytest.raises(ValueError, match="disagree on the batch size"):
        simulate_batch(
            sampled_loop,
            0.01,
            params_batch={"fault.effectiveness": np.ones((4, 2)), "fault.bias": np.zeros((4, 3))},
        )
    with pytest.raises(ValueError, match="whole multiple"):
        simulate_batch(sampled_loop, 0.01, n_runs=2, output_step=0.0015)
    with pytest.raises(ValueError, match="unknown signal"):
        simulate_batch(sampled_loop, 0.01, n_runs=2, signals=["nope"])


def test_params_batch_as_list_of_dicts(sampled_loop):
    dicts = [{"fault.effectiveness": EFFECTIVENESS[:, b]} for b in range(2)]
    as_list = simulate_batch(sampled_loop, 0.05, params_batch=dicts)
    as_dict = simulate_batch(
        sampled_loop, 0.05, params_batch={"fault.effectiveness": EFFECTIVENESS[:, :2]}
    )
    assert_allclose(as_list.outputs, as_dict.outputs, rtol=0, atol=0)


def test_decimation_keeps_every_kth_sample(sampled_loop):
    full = simulate_batch(sampled_loop, 0.1, n_runs=2)
    dec = simulate_batch(sampled_loop, 0.1, n_runs=2, output_step=0.005)
    assert dec.time.size == 21
    assert_allclose(dec.outputs, full.outputs[::5], rtol=0, atol=0)


def test_cli_default_engine_is_compiled():
    import argparse
    import inspect

    from ftcblocks.studies import simulate_cmd

    parser = argparse.ArgumentParser()
    simulate_cmd.add_parser(parser.add_subparsers())
    assert parser.parse_args(["simulate"]).engine == "compiled"
    assert inspect.signature(simulate_cmd.run).parameters["engine"].default == "compiled"


def test_continuous_batch_stops_only_the_failing_run():
    # Run 1's bound shrinks fast: the continuous PPB loop stiffens against it until the
    # solver's step collapses.  Alone, the interpreter and python-control then raise
    # solve_ivp's RuntimeError; in a batch only that run is stopped.
    loop = paper_loop("as-printed", timebase="continuous")
    delta = np.array([[0.2, 4.0]] * 3)
    params = {"performance.delta": delta[:, 1]}
    with pytest.raises(RuntimeError, match="solve_ivp failed") as run_err:
        simulate_interpreted(loop, 0.4, params=params, rtol=RTOL, atol=ATOL)
    with pytest.raises(RuntimeError, match="solve_ivp failed") as ctl_err:
        simulate(loop, 0.4, params=params, rtol=RTOL, atol=ATOL)
    assert str(run_err.value) == str(ctl_err.value)
    res = simulate_batch(loop, 0.4, params_batch={"performance.delta": delta}, rtol=RTOL, atol=ATOL)
    assert res.ok.tolist() == [True, False]
    assert res.errors[1].run == 1 and 0.1 < res.errors[1].time < 0.4
    assert np.isfinite(res.outputs[:, :, 0]).all()
    assert np.isnan(res.outputs[res.time >= res.errors[1].time][:, :, 1]).all()
    alone = simulate_interpreted(
        loop, 0.4, params={"performance.delta": delta[:, 0]}, rtol=RTOL, atol=ATOL
    )
    # The interpreter solves each run alone: the survivor is its single run.
    assert_allclose(res.outputs[:, :, 0].T, alone.outputs, rtol=0, atol=0)


@pytest.mark.parametrize("engine", ["compiled", "interpreted", "control"])
def test_simulate_records_only_what_is_asked(sampled_loop, engine):
    full = simulate(sampled_loop, 0.05, engine=engine, return_states=True)
    assert full.states.shape == (sampled_loop.nstates, full.time.size)
    assert full.output_labels == list(sampled_loop.output_labels)
    default = simulate(sampled_loop, 0.05, engine=engine)
    assert default.states.shape == (0, full.time.size)  # no states unless asked
    assert_allclose(default.outputs, full.outputs, rtol=0, atol=0)
    some = simulate(sampled_loop, 0.05, engine=engine, signals=["e", "u[1]"])
    assert some.output_labels == ["e[0]", "e[1]", "e[2]", "u[1]"]
    cols = [full.output_labels.index(lab) for lab in some.output_labels]
    assert_allclose(some.outputs, full.outputs[cols], rtol=0, atol=0)
    assert list(trajectory_frame(some).columns) == ["time", *some.output_labels]
    ref = _control(sampled_loop, 0.05)
    assert_allclose(full.states, ref.states, rtol=0, atol=SAMPLED_TOL)
    with pytest.raises(ValueError, match=r"unknown signal 'ee' \(did you mean \['e'"):
        simulate(sampled_loop, 0.05, engine=engine, signals=["ee"])


def test_loop_pickles_and_simulates_identically(sampled_loop, tmp_path):
    import pickle
    import subprocess
    import sys
    from pathlib import Path

    loop = paper_loop()
    before = simulate(loop, 0.1, return_states=True)
    blob = pickle.dumps(loop)
    again = pickle.loads(blob)
    after = simulate(again, 0.1, return_states=True)
    assert_allclose(after.outputs, before.outputs, rtol=0, atol=0)
    assert_allclose(after.states, before.states, rtol=0, atol=0)
    # In another process (a process pool, a Dask worker): the unpickled kernels are the
    # library's own functions, so the compiled engine takes the loop (no fallback).
    (tmp_path / "loop.pkl").write_bytes(blob)
    script = (
        "import pickle, sys, warnings\n"
        "import numpy as np\n"
        "import ftcblocks\n"
        "warnings.simplefilter('error')\n"
        "loop = pickle.loads(open(sys.argv[1], 'rb').read())\n"
        "np.save(sys.argv[2], ftcblocks.simulate(loop, 0.1).outputs)\n"
    )
    root = Path(__file__).resolve().parents[1]
    subprocess.run(
        [sys.executable, "-c", script, str(tmp_path / "loop.pkl"), str(tmp_path / "y.npy")],
        check=True, cwd=root, capture_output=True,
    )  # fmt: skip
    assert_allclose(np.load(tmp_path / "y.npy"), before.outputs, rtol=0, atol=0)
