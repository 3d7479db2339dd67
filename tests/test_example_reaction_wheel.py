"""The new-block guide's example (docs/_examples/reaction_wheel.py), run as a reader would:
inserted in the paper's loop, compiled, checked against python-control and against its own
definition of momentum saturation."""

import pickle
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks import simulate, trajectory_frame
from ftcblocks.engines.compiled import compilable
from ftcblocks.paper import paper_loop

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "docs" / "_examples"))
from reaction_wheel import reaction_wheel  # noqa: E402

H = 1e-3
H_MAX = 3.0  # N s: the paper's commands reach it on two channels within the first second
T_END = 1.0
#: Engines agree to this (the library's tolerance between engines on the sampled model).
ENGINE_TOL = 1e-9


@pytest.fixture(scope="module")
def runs():
    loop = paper_loop().insert(reaction_wheel(H_MAX, 4, h=H), "u", to="fault")
    compiled = simulate(loop, T_END, on_violation="truncate")
    control = simulate(loop, 0.1, engine="control")
    return loop, compiled, control


def _rows(resp, base, n=4):
    labels = list(resp.output_labels)
    return resp.outputs[[labels.index(f"{base}[{i}]") for i in range(n)]]


def test_it_compiles_and_equals_the_python_control_engine(runs):
    loop, compiled, control = runs
    assert compilable(loop) == {}
    k = control.time.size
    assert_allclose(compiled.time[:k], control.time, rtol=0, atol=1e-15)
    assert_allclose(compiled.outputs[:, :k], control.outputs, rtol=0, atol=ENGINE_TOL)


def test_the_momentum_saturates_as_designed(runs):
    loop, resp, _ = runs
    h = _rows(resp, "wheel_h")  # readable by name: the block's extra output is logged
    u, y = _rows(resp, "u"), _rows(resp, "u_wheel")
    assert np.all(np.abs(h) <= H_MAX * (1 + 1e-12))
    saturated = np.abs(h) >= H_MAX * (1 - 1e-12)
    assert saturated.any(axis=1).sum() >= 1, "no wheel reached h_max: the test saw nothing"
    # The momentum integrates exactly what was delivered (held over each step)...
    assert_allclose(h[:, 1:], h[:, :1] + H * np.cumsum(y[:, :-1], axis=1), rtol=0, atol=1e-12)
    # ...a wheel below the limit delivers the command, a saturated one nothing that would
    # push it further (and the command did push: it was cut).
    free = np.abs(h + H * u) < H_MAX * (1 - 1e-9)
    assert_allclose(y[free], u[free], rtol=0, atol=1e-12)
    pushing = saturated & (np.sign(u) == np.sign(h)) & (u != 0)
    assert pushing.any()
    assert_allclose(y[pushing], 0.0, atol=1e-9)
    # the wheel's momentum is also a state of the loop, under its role
    x_rows = loop.state_slices()["wheel"]
    assert x_rows.stop - x_rows.start == 4


def test_the_momentum_is_in_the_trajectory_frame(runs):
    _, resp, _ = runs
    frame = trajectory_frame(resp)
    assert_allclose(frame["wheel_h[0]"].to_numpy(), _rows(resp, "wheel_h")[0])


def test_its_initial_state_is_its_own():
    h0 = [1.0, -0.5, 0.0, 2.0]
    loop = paper_loop().insert(reaction_wheel(H_MAX, 4, h0=h0, h=H), "u", to="fault")
    assert_allclose(loop.info.x0[loop.state_slices()["wheel"]], h0)
    base = paper_loop()
    assert_allclose(loop.info.x0[: base.nstates], base.info.x0)  # the others are kept
    x0 = np.zeros(4)
    other = paper_loop().insert(reaction_wheel(H_MAX, 4, h0=h0, h=H), "u", to="fault", x0=x0)
    assert_allclose(other.info.x0[other.state_slices()["wheel"]], x0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(h_max=-1.0), "h_max must be > 0"),
        (dict(h_max=1.0, h0=2.0), "within"),
        (dict(h_max=1.0, h=0.0), "sample time"),
        (dict(h_max=[1.0, 2.0]), "shape"),
    ],
)
def test_bad_arguments_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        reaction_wheel(n=4, **kwargs)


def test_a_bad_run_time_limit_is_refused():
    block = reaction_wheel(H_MAX, 4, h=H)
    with pytest.raises(ValueError, match="wheel.h_max must be > 0"):
        block.kernel.layout.pack({"wheel.h_max": np.array([1.0, -1.0, 1.0, 1.0])})


def test_the_block_pickles():
    block = reaction_wheel(H_MAX, 4, h=H)
    again = pickle.loads(pickle.dumps(block.kernel.layout))
    assert_allclose(again.pack(block.params), block.kernel.layout.pack(block.params))
