"""Tests of the compiled engine (ftcblocks.compiled) against python-control on the same diagrams.

Tolerances: a sampled diagram is stepped by the same kernels, so compiled and python-control
agree to 1e-9 (in practice bit for bit); a continuous one is integrated by the same SciPy
solver with rtol = 1e-6, atol = 1e-8, so they agree to that tolerance.  A batch and its single
runs run the same compiled code, so they agree exactly.  The test blocks below are small
kernel blocks written here (a PD law with a bound check, a sine source) plus python-control
state-space blocks, around the library's plant.
"""

from __future__ import annotations

import math
import subprocess
import sys
import warnings

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks.blocks.plant import attitude_plant, thruster_pseudo_inverse
from ftcblocks.engines import cache, compiled
from ftcblocks.engines.api import simulate
from ftcblocks.engines.cache import load_source, source_key
from ftcblocks.engines.compiled import CompiledFallbackWarning, compilable, simulate_batch
from ftcblocks.errors import BoundViolationError, SimulationDivergedError
from ftcblocks.kernels import (
    BOUND_LOST,
    OK,
    Kernel,
    Param,
    ParamLayout,
    kernel,
    kernel_system,
)
from ftcblocks.signals import signal_names

H = 1e-3
RTOL, ATOL = 1e-6, 1e-8
SAMPLED_TOL = 1e-9
X0 = np.r_[0.3, -0.2, 0.1, 0.2, 0.1, -0.3, 0.0, 0.0, 0.0]


@kernel
def pd_output(t, x, u, p, y, info):
    """u = (chi1, chi2); y = M (-(kp chi1 + kd chi2)); BOUND_LOST if abs(chi1_i) >= limit."""
    for i in range(3):
        if not abs(u[i]) < p[6]:
            info[0] = i
            info[1] = u[i]
            info[2] = p[6] if u[i] >= 0 else -p[6]
            return BOUND_LOST
    for j in range(4):
        acc = 0.0
        for i in range(3):
            acc += p[7 + j * 3 + i] * (-(p[i] * u[i] + p[3 + i] * u[3 + i]))
        y[j] = acc
    return OK


@kernel
def sine_output(t, x, u, p, y, info):
    """y_i = amp_i sin(w t)."""
    for i in range(3):
        y[i] = p[i] * math.sin(p[3] * t)
    return OK


def _check_limit(value, key):
    v = float(np.asarray(value, dtype=float).reshape(-1)[0])
    if not v > 0:
        raise ValueError(f"{key} must be > 0 rad; got {value!r}")
    return v


def pd_block(dt, *, limit=2.0, name="ctrl"):
    layout = ParamLayout(
        [
            Param(f"{name}.kp", (3,)),
            Param(f"{name}.kd", (3,)),
            Param(f"{name}.limit", (), check=_check_limit),
            Param(f"{name}.M", (4, 3)),
        ]
    )
    kern = Kernel(name, 0, 6, 4, layout, pd_output)
    params = {
        f"{name}.kp": np.array([2.0, 2.5, 3.0]),
        f"{name}.kd": np.array([3.0, 3.0, 2.0]),
        f"{name}.limit": limit,
        f"{name}.M": thruster_pseudo_inverse(np.asarray(attitude_plant().params["plant.J"])),
    }
    return kernel_system(
        kern,
        inputs=signal_names("chi1", 3) + signal_names("chi2", 3),
        outputs=signal_names("ua", 4),
        params=params,
        dt=dt,
    )


def sine_block(dt, name="sine"):
    layout = ParamLayout([Param(f"{name}.amp", (3,)), Param(f"{name}.w", ())])
    kern = Kernel(name, 0, 0, 3, layout, sine_output)
    return kernel_system(
        kern,
        inputs=[],
        outputs=signal_names("ds", 3),
        params={f"{name}.amp": np.array([0.3, -0.2, 0.1]), f"{name}.w": 2.0},
        dt=dt,
    )


def make_loop(timebase="sampled", *, extra=(), limit=2.0, python_block=False):
    """plant + PD (kernel) + sine (kernel) + a state-space filter + a summing junction."""
    dt = H if timebase == "sampled" else 0
    plant = attitude_plant(timebase=timebase, h=H if timebase == "sampled" else None)
    a = 0.995 if timebase == "sampled" else -5.0
    filt = ct.ss(
        a * np.eye(3),
        0.5 * np.eye(3),
        np.eye(3),
        np.zeros((3, 3)),
        dt=dt,
        inputs=signal_names("ds", 3),
        outputs=signal_names("df", 3),
        name="filter",
    )
    junction = ct.summing_junction(
        inputs=["ds", "-df"], output="d", dimension=3, name="junction", dt=dt
    )
    blocks = [plant, pd_block(dt, limit=limit), sine_block(dt), filt, junction, *extra]
    if python_block:

        def out(t, x, u, params):
            return np.asarray(u, float) * 2.0

        blocks.append(
            ct.nlsys(
                None,
                out,
                inputs=signal_names("chi1", 3),
                outputs=signal_names("twice", 3),
                name="user",
                dt=dt,
            )
        )
    outputs = signal_names("chi1", 3) + signal_names("ua", 4) + signal_names("d", 3)
    outputs += ["-chi2[0]"]
    if python_block:
        outputs += signal_names("twice", 3)
    return ct.interconnect(blocks, inputs=[], outputs=outputs, dt=dt, check_unused=False)


@pytest.fixture(scope="module")
def sampled_loop():
    return make_loop("sampled")


@pytest.fixture(scope="module")
def continuous_loop():
    return make_loop("continuous")


def _control(loop, t_final, x0=X0, params=None):
    step = loop.dt if loop.dt else 1e-3
    T = np.arange(int(round(t_final / step)) + 1) * step
    kwargs = {}
    if loop.dt == 0:
        kwargs = dict(solve_ivp_method="RK45", solve_ivp_kwargs=dict(rtol=RTOL, atol=ATOL))
    return ct.input_output_response(loop, T, 0, x0, params=params, **kwargs)


def test_every_block_compiles(sampled_loop, continuous_loop):
    assert compilable(sampled_loop) == {}
    assert compilable(continuous_loop) == {}
    source = compiled.compile_diagram(sampled_loop).source
    # Only indices, literals and kernel imports: no block or signal name in the code.
    for name in ("ctrl", "sine", "filter", "junction", "chi1", "ua"):
        assert f"'{name}" not in source and f'"{name}' not in source


def test_sampled_matches_python_control(sampled_loop):
    ref = _control(sampled_loop, 0.5)
    res = simulate(sampled_loop, 0.5, x0=X0, engine="compiled", return_states=True)
    assert res.output_labels == ref.output_labels
    assert_allclose(res.time, ref.time, rtol=0, atol=1e-15)
    assert_allclose(res.states, ref.states, rtol=0, atol=SAMPLED_TOL)
    assert_allclose(res.outputs, ref.outputs, rtol=0, atol=SAMPLED_TOL)
    # The negative-gain output and the summing junction's gains went through.
    assert_allclose(res.outputs[-1], -res.states[3], rtol=0, atol=0)


def test_continuous_matches_python_control(continuous_loop):
    ref = _control(continuous_loop, 0.5)
    res = simulate(continuous_loop, 0.5, x0=X0, engine="compiled", rtol=RTOL, atol=ATOL,
                   return_states=True)  # fmt: skip
    assert_allclose(res.time, ref.time, rtol=0, atol=1e-12)
    scale = 1 + np.abs(ref.states).max(axis=1, keepdims=True)
    assert np.abs(res.states - ref.states).max() <= 10 * RTOL * scale.max()
    assert_allclose(res.outputs, ref.outputs, rtol=0, atol=10 * RTOL * scale.max())


def _per_run(batch: dict, b: int) -> dict:
    return {k: np.asarray(v)[..., b] for k, v in batch.items()}


BATCHES = {
    "plant J (matrix)": {
        "plant.J": np.stack(
            [attitude_plant().params["plant.J"] * s for s in (1.0, 0.9, 1.1)], axis=-1
        )
    },
    "plant k (inertia ratios)": {
        "plant.k": np.array([[1.0, 0.5, 0.0], [0, 0, 0.2], [-1, -0.5, 0]])
    },
    "plant omega0, sigma (scalars)": {
        "plant.omega0": np.array([0.1, 0.0, 1e-3]),
        "plant.sigma": np.array([-1.0, 1.0, -1.0]),
    },
    "controller vectors and matrix": {
        "ctrl.kp": np.array([[2.0, 1.0, 4.0]] * 3),
        "ctrl.M": np.stack([np.full((4, 3), 0.1 * s) for s in (1, 2, 3)], axis=-1),
    },
}


@pytest.mark.parametrize("kind", list(BATCHES))
def test_batch_equals_its_single_runs(sampled_loop, kind):
    pb = BATCHES[kind]
    x0 = np.repeat(X0[:, None], 3, axis=1)
    res = simulate_batch(sampled_loop, 0.2, params_batch=pb, x0_batch=x0, keep_states=True)
    assert res.ok.all()
    for b in range(3):
        one = simulate(sampled_loop, 0.2, x0=X0, params=_per_run(pb, b), return_states=True)
        assert_allclose(res.states[:, :, b].T, one.states, rtol=0, atol=0)
    # ... and python-control agrees with the first one that differs from the defaults.
    ref = _control(sampled_loop, 0.2, params=_per_run(pb, 2))
    assert_allclose(res.states[:, :, 2].T, ref.states, rtol=0, atol=SAMPLED_TOL)


def test_continuous_batch_close_to_single_runs(continuous_loop):
    pb = BATCHES["plant J (matrix)"]
    res = simulate_batch(
        continuous_loop, 0.3, params_batch=pb, x0_batch=np.repeat(X0[:, None], 3, 1), rtol=RTOL,
        atol=ATOL, keep_states=True,
    )  # fmt: skip
    for b in range(3):
        ref = _control(continuous_loop, 0.3, params=_per_run(pb, b))
        assert np.abs(res.states[:, :, b].T - ref.states).max() < 1e-5


@pytest.mark.parametrize("timebase", ["sampled", "continuous"])
def test_results_do_not_depend_on_the_thread_count(sampled_loop, continuous_loop, timebase):
    loop = sampled_loop if timebase == "sampled" else continuous_loop
    pb = BATCHES["plant k (inertia ratios)"]
    x0 = np.repeat(X0[:, None], 3, axis=1)
    one = simulate_batch(loop, 0.2, params_batch=pb, x0_batch=x0, threads=1)
    two = simulate_batch(loop, 0.2, params_batch=pb, x0_batch=x0, threads=2)
    assert np.array_equal(one.outputs, two.outputs)


def test_bound_loss_reports_time_axis_block_and_run(sampled_loop):
    # A tight limit on the PD block's input: runs whose angle exceeds it stop alone.
    x0 = np.repeat(X0[:, None], 3, axis=1)
    limits = np.array([2.0, 0.31, 2.0])
    res = simulate_batch(sampled_loop, 0.5, params_batch={"ctrl.limit": limits}, x0_batch=x0)
    assert res.ok.tolist() == [True, False, True]
    err = res.errors[1]
    assert isinstance(err, BoundViolationError) and err.run == 1
    assert "ctrl" in str(err) and "(run 1)" in str(err)
    # The same failure, alone, on the python-control path (the kernel raises it there).
    with pytest.raises(BoundViolationError) as ref:
        _control(sampled_loop, 0.5, params={"ctrl.limit": 0.31})
    assert (err.time, err.axis) == (ref.value.time, ref.value.axis)
    assert err.error == ref.value.error and err.bound == ref.value.bound
    assert ref.value.run is None and str(ref.value) == str(err).replace(" (run 1)", "")
    # Samples from the failing step on are NaN; the others ran to the end.
    k = int(round(err.time / H))
    assert np.isnan(res.outputs[k:, :, 1]).all() and np.isfinite(res.outputs[:k, :, 1]).all()
    assert np.isfinite(res.outputs[:, :, [0, 2]]).all()


def test_truncation_keeps_the_same_samples_as_python_control(sampled_loop):
    params = {"ctrl.limit": 0.31}
    ref = simulate(sampled_loop, 0.5, x0=X0, engine="control", params=params,
                   on_violation="truncate", return_states=True)  # fmt: skip
    res = simulate(sampled_loop, 0.5, x0=X0, params=params, on_violation="truncate",
                   return_states=True)  # fmt: skip
    assert res.violation is not None and res.violation.run is None
    assert_allclose(res.time, ref.time, rtol=0, atol=0)
    assert_allclose(res.states, ref.states, rtol=0, atol=SAMPLED_TOL)


def test_divergence_reports_the_plant_and_the_run(sampled_loop):
    # Run 1's PD gains are negative: it spins out past the plant's divergence limit (1e6)
    # while runs 0 and 2 go on.
    params = {
        "ctrl.kp": np.array([[2.0, -1e4, 2.0]] * 3),
        "ctrl.limit": np.array([2.0, 1e9, 2.0]),
    }
    res = simulate_batch(sampled_loop, 0.3, x0_batch=np.repeat(X0[:, None], 3, 1),
                         params_batch=params)  # fmt: skip
    assert res.ok.tolist() == [True, False, True]
    err = res.errors[1]
    assert isinstance(err, SimulationDivergedError) and err.run == 1
    assert str(err).startswith("plant: state") and 0 < err.time < 0.3
    with pytest.raises(SimulationDivergedError) as ref:
        _control(sampled_loop, 0.3, params=_per_run(params, 1))
    assert (ref.value.time, ref.value.axis) == (err.time, err.axis)
    assert res.status.loc[1, "status"] == "diverged"


def test_bad_parameters_raise_before_compiling():
    loop = make_loop("sampled")
    bad_J = np.zeros((3, 4))
    with pytest.raises(ValueError) as ctl:
        _control(loop, 0.01, params={"plant.J": bad_J})
    with pytest.raises(ValueError) as comp:
        simulate(loop, 0.01, x0=X0, params={"plant.J": bad_J})
    assert str(comp.value) == str(ctl.value) and "rank" in str(comp.value)
    J = np.stack([attitude_plant().params["plant.J"], bad_J], axis=-1)
    with pytest.raises(ValueError, match=r"params_batch run 1: .*plant.J has rank 0"):
        simulate_batch(loop, 0.01, params_batch={"plant.J": J}, x0_batch=np.c_[X0, X0])
    with pytest.raises(ValueError, match="ctrl.limit must be > 0"):
        simulate_batch(loop, 0.01, params_batch={"ctrl.limit": np.array([1.0, -1.0])}, n_runs=2,
                       x0_batch=np.c_[X0, X0])  # fmt: skip
    with pytest.raises(ValueError, match="shape"):
        simulate(loop, 0.01, x0=X0, params={"ctrl.M": np.zeros((3, 3))})
    # Nothing was compiled or loaded for this loop: every check ran first.
    assert loop._ftc_compiled._module is None


def test_python_block_falls_back_with_one_warning():
    loop = make_loop("sampled", python_block=True)
    assert set(compilable(loop)) == {"user"}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = simulate(loop, 0.2, x0=X0, return_states=True)
    ours = [w for w in caught if issubclass(w.category, CompiledFallbackWarning)]
    assert len(ours) == 1 and "user" in str(ours[0].message)
    ref = _control(loop, 0.2)
    assert_allclose(res.states, ref.states, rtol=0, atol=SAMPLED_TOL)
    assert_allclose(res.outputs, ref.outputs, rtol=0, atol=SAMPLED_TOL)
    interpreted = simulate(loop, 0.2, x0=X0, engine="interpreted")
    assert_allclose(res.outputs, interpreted.outputs, rtol=0, atol=0)


def test_summary_recording_keeps_chosen_signals_on_a_coarse_grid(sampled_loop):
    x0 = np.repeat(X0[:, None], 2, axis=1)
    full = simulate_batch(sampled_loop, 0.2, x0_batch=x0)
    coarse = simulate_batch(sampled_loop, 0.2, x0_batch=x0, signals=["chi1"], output_step=0.01)
    assert coarse.output_labels == signal_names("chi1", 3)
    assert coarse.outputs.shape == (21, 3, 2)
    assert_allclose(coarse.outputs, full.outputs[::10, :3], rtol=0, atol=0)


def test_cache_key_follows_the_source(tmp_path, monkeypatch):
    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path))
    assert cache.cache_dir() == tmp_path
    src = "VALUE = 1\n"
    assert source_key(src) != source_key(src.replace("1", "2"))
    module = load_source(src)
    assert module.VALUE == 1
    assert (tmp_path / f"ftcblocks_diagram_{source_key(src)}.py").read_text() == src


@pytest.mark.slow
def test_a_second_process_loads_from_the_disk_cache(tmp_path):
    script = (
        "import sys\n"
        "sys.path.insert(0, 'tests')\n"  # the module name pytest gave the test kernels
        "from test_compiled import make_loop, X0\n"
        "from ftcblocks.engines.compiled import compile_diagram, simulate_compiled\n"
        "loop = make_loop('sampled')\n"
        "simulate_compiled(loop, 0.01, x0=X0)\n"
        "print(sum(compile_diagram(loop).module.run_sampled.stats.cache_hits.values()))\n"
    )
    env = {"FTCBLOCKS_CACHE_DIR": str(tmp_path), "PATH": "/usr/bin:/bin"}
    runs = [
        subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True,
                       check=True).stdout.split()[-1]
        for _ in range(2)
    ]  # fmt: skip
    assert runs == ["0", "1"]


def _limit_module():
    import importlib
    from pathlib import Path

    # Imported as the benchmarks import it ("limit"): numba's cache records the module name.
    bench = str(Path(__file__).resolve().parent / "oracles")
    if bench not in sys.path:
        sys.path.insert(0, bench)
    return importlib.import_module("limit")


def test_engine_equals_the_hand_written_limit():
    # tests/oracles/limit.py writes the paper's sampled loop (ILO + PPB) from the equations as one
    # numba loop, independently of the library: an oracle for the whole diagram.
    from ftcblocks.paper import paper_loop

    limit = _limit_module()
    loop = paper_loop()
    assert compilable(loop) == {}
    e_lim, x_lim, status = limit.simulate_limit(0.5)
    res = simulate(loop, 0.5)
    labels = list(res.output_labels)
    assert status == 0 and res.violation is None
    e = res.outputs[[labels.index(f"e[{i}]") for i in range(3)]].T
    chi = res.outputs[[labels.index(f"chi{j}[{i}]") for j in (1, 2) for i in range(3)]].T
    chi2hat = res.outputs[[labels.index(f"chi2hat[{i}]") for i in range(3)]].T
    assert_allclose(e, e_lim, rtol=0, atol=SAMPLED_TOL)
    assert_allclose(chi, x_lim[:, :6], rtol=0, atol=SAMPLED_TOL)
    assert_allclose(chi2hat, x_lim[:, 6:], rtol=0, atol=SAMPLED_TOL)


def test_the_documented_example_block_compiles_and_agrees():
    from pathlib import Path

    docs = str(Path(__file__).resolve().parents[1] / "docs" / "_examples")
    if docs not in sys.path:
        sys.path.insert(0, docs)
    from saturation_block import saturation

    sat = saturation(limit=0.05, inputs="u_cmd", outputs="ua")
    pd = pd_block(H)
    cmd = kernel_system(pd.kernel, inputs=signal_names("chi1", 3) + signal_names("chi2", 3),
                        outputs=signal_names("u_cmd", 4), params=pd.params, dt=H)  # fmt: skip
    passthrough = ct.ss([], [], [], np.eye(3), dt=H, inputs=signal_names("ds", 3),
                        outputs=signal_names("d", 3), name="pass")  # fmt: skip
    ctrl = ct.interconnect(
        [attitude_plant(timebase="sampled", h=H), sat, sine_block(H), passthrough, cmd],
        inputs=[],
        outputs=signal_names("chi1", 3) + signal_names("ua", 4),
        dt=H,
        check_unused=False,
    )
    assert compilable(ctrl) == {}
    res = simulate(ctrl, 0.2, x0=X0[:6])
    ref = _control(ctrl, 0.2, x0=X0[:6])
    assert_allclose(res.outputs, ref.outputs, rtol=0, atol=SAMPLED_TOL)
    assert np.abs(res.outputs[3:]).max() == pytest.approx(0.05)  # it did saturate


# --- The library's blocks, alone and in the paper's loops -------------------------------


def _driver(labels, dt):
    """A state-space oscillator whose outputs drive ``labels`` with small sinusoids of
    different amplitudes and phases (a linear block: compiled by the generic ss kernel)."""
    w = 3.0
    A = np.array([[0.0, w], [-w, 0.0]])
    if dt:
        A = np.array([[np.cos(w * dt), np.sin(w * dt)], [-np.sin(w * dt), np.cos(w * dt)]])
    n = len(labels)
    phases = np.linspace(0.0, np.pi, n, endpoint=False) if n else np.zeros(0)
    amps = 0.05 + 0.25 * (np.arange(n) % 4) / 4
    C = np.stack([amps * np.cos(phases), amps * np.sin(phases)], axis=1)
    return ct.ss(A, np.zeros((2, 0)), C, np.zeros((n, 0)), dt=dt, inputs=[], outputs=labels,
                 name="driver")  # fmt: skip


def _alone(role, timebase):
    from ftcblocks.paper import paper_loop

    loop = paper_loop(timebase=timebase)
    block = loop.ftc.blocks[role]
    dt = loop.dt
    parts = [block]
    if block.ninputs:
        parts.append(_driver(list(block.input_labels), dt))
    diagram = ct.interconnect(parts, inputs=[], outputs=list(block.output_labels), dt=dt,
                              check_unused=False)  # fmt: skip
    offset = loop.state_offset[loop.syslist.index(block)]
    x0 = np.concatenate([loop.ftc.x0[offset : offset + block.nstates], np.ones(len(parts) - 1)])
    x0 = np.concatenate([x0[: block.nstates], [1.0, 0.0]]) if block.ninputs else x0
    return diagram, x0


ROLES = ("plant", "fault", "observer", "controller", "reference", "disturbance", "monitor")
#: Each block alone is one more compiled diagram (seconds on a fresh machine); every block is
#: also in the paper loops checked against python-control below, so the default run keeps
#: the two with the most logic; the others run with ``-m slow`` (they say which block
#: differs when a loop test fails).
DEFAULT_ALONE = ("observer", "controller")


def _roles(roles):
    return [r if r in DEFAULT_ALONE else pytest.param(r, marks=pytest.mark.slow) for r in roles]


@pytest.mark.parametrize("role", _roles(ROLES))
def test_each_library_block_alone_sampled(role):
    diagram, x0 = _alone(role, "sampled")
    assert compilable(diagram) == {}
    ref = _control(diagram, 0.1, x0=x0)
    res = simulate(diagram, 0.1, x0=x0, return_states=True)
    if diagram.nstates:  # (python-control has no state array for a stateless diagram)
        assert_allclose(res.states, ref.states, rtol=0, atol=SAMPLED_TOL)
    assert_allclose(res.outputs, ref.outputs, rtol=0, atol=SAMPLED_TOL)
    assert np.abs(res.outputs).max() > 0  # the block was driven


@pytest.mark.parametrize("role", _roles(["plant", "observer", "controller", "fault"]))
def test_each_library_block_alone_continuous(role):
    diagram, x0 = _alone(role, "continuous")
    assert compilable(diagram) == {}
    ref = _control(diagram, 0.1, x0=x0)
    res = simulate(diagram, 0.1, x0=x0, rtol=RTOL, atol=ATOL, return_states=True)
    scale = 1 + np.abs(ref.states).max()
    assert np.abs(res.states - ref.states).max() <= 10 * RTOL * scale
    assert np.abs(res.outputs - ref.outputs).max() <= 10 * RTOL * (1 + np.abs(ref.outputs).max())


def _variants():
    from ftcblocks.scenarios import scenario_variants

    return list(scenario_variants())


@pytest.mark.parametrize(
    "controller", ["ppb", pytest.param("backstepping", marks=pytest.mark.slow)]
)
@pytest.mark.parametrize("observer", ["ilo", pytest.param("tlo", marks=pytest.mark.slow)])
def test_paper_loops_every_variant_sampled(observer, controller):
    from ftcblocks.paper import paper_loop

    for variant in _variants():
        loop = paper_loop(variant, observer=observer, controller=controller)
        assert compilable(loop) == {}
        ref = _control(loop, 0.1, x0=loop.ftc.x0)
        res = simulate(loop, 0.1, return_states=True)
        assert_allclose(res.states, ref.states, rtol=0, atol=SAMPLED_TOL, err_msg=variant)
        assert_allclose(res.outputs, ref.outputs, rtol=0, atol=SAMPLED_TOL, err_msg=variant)


@pytest.mark.parametrize("controller", ["ppb", "backstepping"])
@pytest.mark.parametrize("observer", ["ilo", "tlo"])
def test_paper_loops_continuous(observer, controller):
    from ftcblocks.paper import paper_loop

    loop = paper_loop(observer=observer, controller=controller, timebase="continuous")
    ref = _control(loop, 0.05, x0=loop.ftc.x0)
    res = simulate(loop, 0.05, rtol=RTOL, atol=ATOL, return_states=True)
    scale = 1 + np.abs(ref.states).max()
    assert np.abs(res.states - ref.states).max() <= 10 * RTOL * scale


def test_paper_batch_over_J_and_inertia_equals_single_runs():
    # The dispersions the studies need: true J misaligned per run (the model keeps the
    # nominal J), inertia ratios and fault magnitudes; each batch run = its single run.
    from ftcblocks.paper import paper_loop

    loop = paper_loop()
    J = np.asarray(loop.params["plant.J"], float)
    rng = np.random.default_rng(3)
    pb = {
        "plant.J": J[:, :, None] + 0.02 * rng.standard_normal((3, 4, 3)),
        "plant.k": np.array([[1.0, 0.9, 1.1], [0.0, 0.1, -0.1], [-1.0, -0.9, -1.1]]),
        "fault.effectiveness": np.array([[0.5, 0.6, 0.4], [1, 1, 0.9], [1, 0.9, 1], [0.7] * 3]),
    }
    nominal = {"model.J": J, "model.k": np.array([1.0, 0.0, -1.0])}
    res = simulate_batch(loop, 0.1, params_batch=pb, params=nominal, keep_states=True)
    assert res.ok.all()
    for b in range(3):
        one = simulate(loop, 0.1, params={**nominal, **_per_run(pb, b)}, return_states=True)
        assert_allclose(res.states[:, :, b].T, one.states, rtol=0, atol=0)
    ref = _control(loop, 0.1, x0=loop.ftc.x0, params={**nominal, **_per_run(pb, 1)})
    assert_allclose(res.states[:, :, 1].T, ref.states, rtol=0, atol=SAMPLED_TOL)
