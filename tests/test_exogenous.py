"""Loops driven from outside (ftcblocks.exogenous): the reference and d as loop inputs."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks import simulate
from ftcblocks.paper import paper_loop
from ftcblocks.runrules import time_grid
from ftcblocks.scenarios import get_scenario

T_FINAL = 0.5
STEP = 1e-3
EXO = ("reference", "disturbance")


def paper_inputs(T: np.ndarray) -> np.ndarray:
    """The paper's y_d, its derivatives and d sampled on T, rows as the loop's inputs."""
    sc = get_scenario("paper")
    ref, dist = sc.reference, sc.disturbance
    return np.array(
        [np.r_[ref.value(t), ref.rate(t), ref.acceleration(t), dist.value(t)] for t in T]
    ).T


def other_inputs(T: np.ndarray) -> np.ndarray:
    """A reference and disturbance unlike the paper's: another attitude, a step in d."""
    w = 2.0
    yd = np.array([1.7 + 0.05 * np.sin(w * T), 0.1 + 0.0 * T, 0.5 * np.cos(w * T)])
    yd_dot = np.array([0.05 * w * np.cos(w * T), 0.0 * T, -0.5 * w * np.sin(w * T)])
    yd_ddot = np.array([-0.05 * w * w * np.sin(w * T), 0.0 * T, -0.5 * w * w * np.cos(w * T)])
    d = np.array([0.5 * (T > 0.2), -0.3 + 0.0 * T, np.sin(3 * T)])
    return np.vstack([yd, yd_dot, yd_ddot, d])


def _common(resp, ref) -> tuple[np.ndarray, np.ndarray]:
    labels = list(ref.output_labels)
    rows = [labels.index(lab) for lab in resp.output_labels]
    return np.asarray(resp.outputs), np.asarray(ref.outputs)[rows]


def test_exogenous_loop_takes_the_signals_as_inputs():
    loop = paper_loop(exogenous=EXO)
    closed = paper_loop()
    assert closed.ninputs == 0
    assert loop.ninputs == 12
    assert list(loop.input_labels[:3]) == ["yd[0]", "yd[1]", "yd[2]"]
    assert list(loop.input_labels[-3:]) == ["d[0]", "d[1]", "d[2]"]
    assert loop.nstates == closed.nstates
    assert "reference" not in loop.info.blocks and loop.info.exogenous == EXO
    only_d = paper_loop(exogenous=("disturbance",))
    assert list(only_d.input_labels) == ["d[0]", "d[1]", "d[2]"]


@pytest.mark.parametrize("timebase", ["sampled", "continuous"])
@pytest.mark.parametrize("engine", ["control", "compiled"])
def test_paper_signals_as_inputs_reproduce_the_closed_loop(timebase, engine):
    closed = paper_loop(timebase=timebase)
    loop = paper_loop(timebase=timebase, exogenous=EXO)
    U = paper_inputs(time_grid(T_FINAL, STEP))
    resp = simulate(loop, T_FINAL, engine=engine, inputs=U)
    ref = simulate(closed, T_FINAL, engine="compiled" if timebase == "continuous" else engine)
    got, want = _common(resp, ref)
    if timebase == "sampled":
        # The sampled loop reads its sources at the samples: the same numbers exactly.
        assert_allclose(got, want, rtol=0, atol=1e-12)
    else:
        # Continuous: the inputs are interpolated linearly between 1 ms samples (error
        # ≤ h²/8 max|ü| ≈ 1e-6 on ÿ_d), against the exact sources; the solver's own
        # tolerance (rtol 1e-6) is of the same order.
        assert_allclose(got, want, rtol=0, atol=2e-5)


@pytest.mark.parametrize("timebase", ["sampled", "continuous"])
def test_other_inputs_python_control_equals_compiled(timebase):
    loop = paper_loop(timebase=timebase, exogenous=EXO)
    T = time_grid(T_FINAL, STEP)
    U = other_inputs(T)
    direct = ct.input_output_response(
        loop,
        T,
        U,
        loop.info.x0,
        **(
            {} if timebase == "sampled" else {"solve_ivp_kwargs": {"rtol": 1e-6, "atol": 1e-8}}
        ),  # fmt: skip
    )
    via = simulate(loop, T_FINAL, engine="control", inputs=U)
    assert_allclose(via.outputs, direct.outputs, rtol=0, atol=1e-12)
    compiled = simulate(loop, T_FINAL, engine="compiled", inputs=U)
    assert list(compiled.output_labels) == list(loop.output_labels)
    assert_allclose(compiled.inputs, U)
    tol = 1e-9 if timebase == "sampled" else 1e-5  # continuous: the solvers' tolerance
    assert_allclose(compiled.outputs, direct.outputs, rtol=0, atol=tol)
    # The inputs matter: the paper's signals give another trajectory.
    paper = simulate(loop, T_FINAL, engine="compiled", inputs=paper_inputs(T))
    assert np.max(np.abs(np.asarray(paper.outputs) - np.asarray(compiled.outputs))) > 1e-2


def test_bad_inputs_are_refused():
    loop = paper_loop(exogenous=EXO)
    T = time_grid(T_FINAL, STEP)
    with pytest.raises(ValueError, match="give inputs="):
        simulate(loop, T_FINAL)
    with pytest.raises(ValueError, match=r"shape \(12, 501\)"):
        simulate(loop, T_FINAL, inputs=np.zeros((3, T.size)))
    U = paper_inputs(T)
    U[4, 7] = np.nan
    with pytest.raises(ValueError, match="finite"):
        simulate(loop, T_FINAL, inputs=U)
    with pytest.raises(ValueError, match="no exogenous inputs"):
        simulate(paper_loop(), T_FINAL, inputs=paper_inputs(T), engine="fast")
    with pytest.raises(ValueError, match="exogenous roles must be among"):
        paper_loop(exogenous=("plant",))
