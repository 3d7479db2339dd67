"""Tests of the loop assembly and of the paper's closed loop."""

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks.errors import BoundViolationError
from ftcblocks.loop import LOOP_OUTPUTS, closed_loop, paper_loop
from ftcblocks.observers import LearningObserverGains, learning_observer
from ftcblocks.performance import PerformanceFunction
from ftcblocks.scenarios import paper_scenario
from ftcblocks.simulate import simulate, trajectory_frame


def test_loop_outputs_and_initial_state():
    loop = paper_loop()
    for base in LOOP_OUTPUTS:
        assert f"{base}[0]" in loop.output_labels
    sc = paper_scenario()
    y0 = loop._out(0.0, loop.ftc.x0, [])
    labels = loop.output_labels
    assert_allclose(y0[labels.index("chi1[0]") : labels.index("chi1[0]") + 3], sc.chi1_0)
    assert_allclose(
        y0[labels.index("e[0]") : labels.index("e[0]") + 3], [-1.3, 0.05, 0.6], atol=1e-12
    )
    assert_allclose(y0[labels.index("chi2hat[0]") : labels.index("chi2hat[0]") + 3], sc.chi2_0)


@pytest.mark.parametrize("controller", ["ppb", "backstepping"])
def test_paper_scenario_stays_inside_bound(controller, engine):
    resp = simulate(paper_loop(controller=controller), 20.0, engine=engine)
    frame = trajectory_frame(resp)
    e = frame[[f"e[{i}]" for i in range(3)]].to_numpy()
    lo = frame[[f"bound_lo[{i}]" for i in range(3)]].to_numpy()
    hi = frame[[f"bound_hi[{i}]" for i in range(3)]].to_numpy()
    assert resp.violation is None
    assert np.all((e > lo) & (e < hi))
    # and it actually tracks: the final error is inside the steady bound φ∞ = 0.1
    assert np.all(np.abs(e[-1]) < 0.1)


def test_as_printed_scenario_leaves_bound_and_reports_time():
    loop = paper_loop("as-printed")
    with pytest.raises(BoundViolationError) as info:
        simulate(loop, 3.5)
    err = info.value
    # spec §3 [D]: the literal faults leave the bound at about 2.9 s
    assert 2.8 < err.time < 3.0
    assert err.excess > 0
    assert "left the prescribed bound at t = " in str(err)


def test_as_printed_truncated_keeps_the_run_up_to_the_loss():
    resp = simulate(paper_loop("as-printed"), 3.5, on_violation="truncate")
    assert resp.violation is not None
    assert resp.time[-1] < resp.violation.time
    assert np.all(np.isfinite(resp.outputs))


def test_initial_error_outside_bound_rejected():
    sc = paper_scenario().with_(performance=PerformanceFunction(phi0=1.0))
    with pytest.raises(ValueError, match="outside the prescribed bound"):
        paper_loop(sc)


def test_swap_observer_block():
    """A variant architecture is one argument away: a TLO with a custom Q."""
    gains = LearningObserverGains(q=8.0, l3=0.0)
    obs = learning_observer(gains, timebase="sampled", h=1e-3)
    loop = paper_loop(observer_block=obs)
    assert loop.ftc.blocks["observer"] is obs
    resp = simulate(loop, 0.05)
    assert np.all(np.isfinite(resp.outputs))


def test_mixed_timebases_rejected():
    loop = paper_loop()
    blocks = dict(loop.ftc.blocks)
    blocks["observer"] = learning_observer(timebase="continuous")
    with pytest.raises(ValueError, match="one timebase"):
        closed_loop(**blocks, performance=PerformanceFunction())


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(observer="kalman"), "observer"),
        (dict(controller="pid"), "controller"),
        (dict(timebase="hybrid"), "timebase"),
        (dict(h=3e-3), "whole multiple"),
        (dict(scenario="nominal"), "unknown scenario"),
        (dict(actuator=None), "unknown block role"),
    ],
)
def test_bad_loop_arguments_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        paper_loop(**kwargs)


def test_continuous_loop_is_a_python_control_system():
    loop = paper_loop(timebase="continuous")
    assert isinstance(loop, ct.InterconnectedSystem) and loop.dt == 0
    assert loop.ftc.labels["robust"] == "tanh"
    resp = simulate(loop, 0.2)
    assert np.all(np.isfinite(resp.outputs))
