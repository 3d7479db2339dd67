"""Tests of ftcblocks.blocks.monitor, and of the parameter namespace the blocks share in a loop."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks.blocks.controllers import ppb_controller
from ftcblocks.blocks.faults import actuator_fault
from ftcblocks.blocks.monitor import tracking_monitor
from ftcblocks.blocks.observers import learning_observer
from ftcblocks.blocks.performance import PerformanceFunction
from ftcblocks.blocks.plant import DEFAULT_THRUSTER_MATRIX, attitude_plant
from ftcblocks.blocks.sources import disturbance_source, reference_source
from ftcblocks.engines.api import simulate, simulate_batch
from ftcblocks.engines.compiled import simulate_compiled
from ftcblocks.loop import closed_loop
from ftcblocks.paper import loop_initial_state, paper_loop


@pytest.mark.parametrize("t", [0.0, 1.3, 7.0])
def test_monitor_against_closed_form(t):
    pf = PerformanceFunction(phi0=[2.9, 2.0, 1.5], phi_inf=0.1, delta=[0.2, 0.5, 1.0],
                             lower=[1.0, 0.5, 0.8], upper=[0.7, 1.0, 1.0])  # fmt: skip
    block = tracking_monitor(pf)
    chi1, yd = np.array([0.3, -0.2, 0.1]), np.array([0.1, 0.1, 0.1])
    out = block.output(t, [], np.concatenate([chi1, yd]))
    phi = (pf.phi0 - pf.phi_inf) * np.exp(-pf.delta * t) + pf.phi_inf
    assert_allclose(out[:3], chi1 - yd, rtol=1e-15)
    assert_allclose(out[3:6], phi, rtol=1e-14)
    assert_allclose(out[6:9], -pf.lower * phi, rtol=1e-14)
    assert_allclose(out[9:12], pf.upper * phi, rtol=1e-14)
    lo, hi = pf.band([t])
    assert_allclose(np.concatenate([lo[:, 0], hi[:, 0]]), out[6:12], rtol=1e-15)


def test_monitor_and_controller_read_one_bound():
    """performance.phi0 moves the monitor's reported bound AND the controller's law."""
    loop = paper_loop()
    params = {"performance.phi0": np.full(3, 3.5)}
    resp = simulate_compiled(loop, 0.05, params=params)
    assert_allclose(resp.outputs[resp.output_labels.index("bound[0]"), 0], 3.5, rtol=1e-15)
    # The controller saw 3.5 too: its thrust equals a controller built with phi0 = 3.5.
    ctrl = ppb_controller(PerformanceFunction(phi0=3.5))
    lab = resp.output_labels
    k = 10
    sig = {name: resp.outputs[[lab.index(f"{name}[{i}]") for i in range(3)], k]
           for name in ("chi1", "chi2", "dhat", "yd")}  # fmt: skip
    ref = loop.ftc.scenario.reference
    t = resp.time[k]
    inp = np.concatenate([sig["chi1"], sig["chi2"], sig["dhat"], sig["yd"], ref.rate(t),
                          ref.acceleration(t)])  # fmt: skip
    u = resp.outputs[[lab.index(f"u[{i}]") for i in range(4)], k]
    assert_allclose(u, ctrl.output(t, [], inp), rtol=1e-12)
    default = simulate_compiled(loop, 0.05)
    assert not np.allclose(default.outputs[[lab.index(f"u[{i}]") for i in range(4)], k], u)


def test_old_per_block_keys_are_gone():
    loop = paper_loop()
    with pytest.raises(ValueError, match="unknown parameter"):
        simulate_batch(loop, 0.01, params_batch={"controller.phi0": np.full((3, 2), 3.5)})
    with pytest.raises(ValueError, match="unknown parameter"):
        simulate_batch(loop, 0.01, params_batch={"observer.omega0": np.zeros(2)})


def test_controller_and_monitor_with_different_bounds_refused():
    blocks = _default_blocks()
    blocks["monitor"] = tracking_monitor(PerformanceFunction(phi0=3.5))
    with pytest.raises(ValueError, match="performance.phi0"):
        closed_loop(**blocks, performance=PerformanceFunction())


def _default_blocks():
    return dict(
        plant=attitude_plant(),
        fault=actuator_fault(),
        observer=learning_observer(),
        controller=ppb_controller(),
        reference=reference_source(),
        disturbance=disturbance_source(),
        monitor=tracking_monitor(),
    )


def test_loop_from_every_block_default_runs():
    """Every block defaults to timebase='sampled', h = 1e-3: their loop assembles and runs."""
    blocks = _default_blocks()
    assert {sys.dt for sys in blocks.values()} == {1e-3}
    loop = closed_loop(**blocks, performance=PerformanceFunction())
    x0 = loop_initial_state(loop, [0.5, 0.15, 1.2], [0.5, 1.0, 0.7])
    resp = simulate(loop, 0.005, x0=x0)
    assert resp.outputs.shape[1] == 6 and np.all(np.isfinite(resp.outputs))
    paper = simulate(paper_loop(fault=actuator_fault()), 0.005)  # the paper's, healthy
    # The generic loop outputs every block's signals (in role order), the paper's loop its
    # selection: compare every signal the paper's loop records, by name.
    labels = list(resp.output_labels)
    rows = [labels.index(lab) for lab in paper.output_labels]
    assert_allclose(resp.outputs[rows], paper.outputs, rtol=1e-13, atol=1e-13)


def _misaligned(rng, B):
    J = DEFAULT_THRUSTER_MATRIX[..., None] + 0.02 * rng.normal(size=(3, 4, B))
    return J


@pytest.mark.parametrize(
    "key",
    ["plant.J", "fault.effectiveness", "performance.phi0", "controller.nu", "observer.l1",
     "disturbance.sin", "reference.frequency", "model.J"],
)  # fmt: skip
def test_batch_equals_single_runs_for_every_kind(key):
    """A batch over one parameter (scalar, vector, matrix) equals its single runs."""
    rng = np.random.default_rng(4)
    B = 2
    values = {
        "plant.J": _misaligned(rng, B),
        "model.J": _misaligned(rng, B),
        "fault.effectiveness": rng.uniform(0.5, 1.0, (4, B)),
        "performance.phi0": rng.uniform(3.0, 4.0, (3, B)),
        "controller.nu": rng.uniform(0.2, 1.0, B),
        "observer.l1": rng.uniform(0.5, 0.9, (3, B)),
        "disturbance.sin": rng.uniform(0.5, 2.0, (3, B)),
        "reference.frequency": rng.uniform(0.0, 2.0, (3, B)),
    }[key]
    loop = paper_loop()
    t_final = 0.05
    batch = simulate_batch(loop, t_final, params_batch={key: values}, progress=False)
    assert batch.ok.all()
    for b in range(B):
        single = simulate_compiled(loop, t_final, params={key: values[..., b]})
        assert_allclose(batch.outputs[:, :, b].T, single.outputs, rtol=1e-12, atol=1e-12)
    assert not np.allclose(batch.outputs[:, :, 0], batch.outputs[:, :, 1])


@pytest.mark.parametrize(
    "key, value, match",
    [
        ("plant.J", np.ones((3, 4)), "plant.J has rank 1"),
        ("performance.delta", -1.0, "performance.delta must be"),
        ("observer.l1", 1.2, r"observer.l1 must satisfy abs\(l1\) < 1"),
        ("fault.effectiveness", [2, 1, 1, 1], "fault.effectiveness must lie"),
    ],
)
@pytest.mark.parametrize("engine", ["python-control", "compiled"])
def test_bad_parameter_raises_before_any_step(key, value, match, engine):
    loop = paper_loop()
    with pytest.raises(ValueError, match=match):
        if engine == "compiled":
            simulate_compiled(loop, 0.01, params={key: value})
        else:
            simulate(loop, 0.01, params={key: value})


@pytest.mark.parametrize("role", ["fault", "observer", "controller", "monitor", "plant"])
def test_declared_feedthrough_covers_the_probed_one(role):
    """A kernel's declared feedthrough never misses a direct input → output dependence."""
    from ftcblocks.flatten import probe_feedthrough
    from ftcblocks.kernels import kernel_of

    loop = paper_loop()
    sys = loop.ftc.blocks[role]
    x0 = loop.ftc.x0[: sys.nstates] if role == "plant" else None
    if role == "observer":
        x0 = np.full(sys.nstates, 0.1)
    probed = probe_feedthrough(sys, sys.outfcn, x0=x0, params=dict(loop.params))
    declared = kernel_of(sys).feedthrough
    assert not np.any(probed & ~declared)
    assert probed.any() or role == "plant"  # the probe saw something to cover


def test_continuous_batch_over_J_equals_single_runs():
    """The continuous loop under the solver: a batch over plant.J equals its single runs."""
    rng = np.random.default_rng(8)
    J = _misaligned(rng, 2)
    loop = paper_loop(timebase="continuous")
    tol = dict(rtol=1e-8, atol=1e-10)
    batch = simulate_batch(loop, 0.05, params_batch={"plant.J": J}, progress=False, **tol)
    assert batch.ok.all()
    for b in range(2):
        single = simulate_compiled(loop, 0.05, params={"plant.J": J[..., b]}, **tol)
        # Each run's own step control in a batch: agreement to the solver's tolerance.
        assert_allclose(batch.outputs[:, :, b].T, single.outputs, rtol=1e-5, atol=1e-6)
