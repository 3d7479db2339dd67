"""Tests of ftcblocks.simulate: stop-and-report, grids, frames."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks.blocks.plant import DEFAULT_THRUSTER_MATRIX, PlantModel, attitude_plant
from ftcblocks.engines.api import simulate, time_grid, trajectory_frame
from ftcblocks.errors import SimulationDivergedError
from ftcblocks.paper import paper_loop


def test_time_grid():
    assert_allclose(time_grid(0.01, 1e-3), np.arange(11) * 1e-3)
    with pytest.raises(ValueError, match="whole multiple"):
        time_grid(0.0105, 1e-3)


def test_divergence_stops_and_reports():
    """Thrusters mounted the other way round (J sign-flipped): the no-PPB loop runs away."""
    plant = attitude_plant(
        PlantModel(J=-DEFAULT_THRUSTER_MATRIX), timebase="sampled", h=1e-3, divergence_limit=1e3
    )
    loop = paper_loop(controller="backstepping", plant=plant)
    nominal = {"model.J": DEFAULT_THRUSTER_MATRIX}  # the controller believes the usual mounting
    with pytest.raises(SimulationDivergedError, match="diverged at t = ") as info:
        simulate(loop, 1.0, params=nominal)
    assert 0 < info.value.time < 1.0
    resp = simulate(loop, 1.0, params=nominal, on_violation="truncate")
    assert resp.time[-1] < info.value.time and np.all(np.isfinite(resp.outputs))


def test_frame_columns_follow_python_control_names():
    frame = trajectory_frame(simulate(paper_loop(), 0.01))
    assert list(frame.columns[:4]) == ["time", "chi1[0]", "chi1[1]", "chi1[2]"]
    assert len(frame) == 11
    assert {"u[3]", "ua[0]", "dhat[2]", "d_l[1]", "bound[0]"} <= set(frame.columns)


def test_continuous_and_sampled_agree_on_a_short_horizon():
    """The continuous design model (Padé, tanh) stays close to the faithful sampled one."""
    t_final = 1.0
    fs = trajectory_frame(simulate(paper_loop(), t_final))
    fc = trajectory_frame(
        simulate(paper_loop(timebase="continuous", epsilon=0.01), t_final, rtol=1e-7, atol=1e-9)
    )
    cols = [f"chi1[{i}]" for i in range(3)]
    # Different models (boundary layer ε = 0.01 vs sgn at h = 1e-3): agree to ~1e-3 rad.
    assert_allclose(fc[cols].to_numpy(), fs[cols].to_numpy(), atol=5e-3)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(engine="jit"), "engine"),
        (dict(on_violation="ignore"), "on_violation"),
        (dict(x0=np.zeros(3)), "x0 must have shape"),
    ],
)
def test_bad_simulate_arguments_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        simulate(paper_loop(), 0.01, **kwargs)


# A mistyped key used to run the nominal loop silently (params=) on every engine.
_TYPO = {"fault.effectivenes": np.array([0.5, 1.0, 1.0, 0.7])}
_TYPO_MESSAGE = r"unknown parameter 'fault.effectivenes'; did you mean fault.effectiveness\?"


@pytest.mark.parametrize("engine", ["compiled", "fast", "control"])
def test_simulate_refuses_an_unknown_key_before_running(engine):
    with pytest.raises(ValueError, match=r"^params: " + _TYPO_MESSAGE):
        simulate(paper_loop(), 0.01, engine=engine, params=_TYPO)


@pytest.mark.parametrize("engine", ["compiled", "fast"])
@pytest.mark.parametrize(
    "kwargs, source",
    [
        ({"params": _TYPO}, "params"),
        ({"params_batch": {"fault.effectivenes": np.ones((4, 2))}}, "params_batch"),
        ({"params_batch": [{}, _TYPO]}, r"params_batch\[1\]"),
    ],
)
def test_simulate_batch_refuses_an_unknown_key_with_its_close_match(engine, kwargs, source):
    from ftcblocks import simulate_batch

    with pytest.raises(ValueError, match=rf"^{source}: " + _TYPO_MESSAGE):
        simulate_batch(paper_loop(), 0.01, engine=engine, **kwargs)


def test_write_float_csv_writes_what_pandas_writes(tmp_path):
    import pandas as pd

    from ftcblocks.studies.simulate_cmd import write_float_csv

    rng = np.random.default_rng(0)
    values = rng.standard_normal((200, 6)) * 10.0 ** rng.integers(-12, 12, (200, 6))
    values[3, 1], values[4, 2], values[5, 3] = np.nan, np.inf, -np.inf
    values[6, :] = [1.0, 0.0, -0.0, 1e300, 5e-324, 0.1]
    frame = pd.DataFrame(values, columns=["time", "e[0]", "e[1]", "u[0]", "u[1]", "u[2]"])
    write_float_csv(frame, tmp_path / "fast.csv")
    frame.to_csv(tmp_path / "pandas.csv", index=False)
    assert (tmp_path / "fast.csv").read_bytes() == (tmp_path / "pandas.csv").read_bytes()
