"""Tests of the layout templates (one source of a block's offsets), the generic RK4 update,
the initial-state rules and kernel_system's timebases."""

import pickle

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks import actuators, faults, performance, plant, rigid_body, sensors, sources
from ftcblocks.kernels import (
    BUILD,
    OK,
    ConstantState,
    Kernel,
    LayoutTemplate,
    Param,
    SignalState,
    kernel_system,
)
from ftcblocks.plant import PlantModel, attitude_plant, plant_rates, rk4_step
from ftcblocks.rigid_body import RigidBodyModel, rigid_body_plant
from ftcblocks.validation import EntryCheck, static_timebase


def _template():
    return LayoutTemplate(
        [
            Param("k", (3,)),
            Param("h", (), constant=BUILD),
            Param("J", (3, "m"), check=EntryCheck()),
            Param("lim", ("m",), check=EntryCheck(positive=True)),
        ]
    )


def test_template_offsets_are_the_packed_ones():
    tpl = _template()
    assert tpl.offset("k") == 0 and tpl.offset("h") == 3 and tpl.offset("J") == 4
    assert tpl.linear_offset("lim", "m") == (4, 3)
    with pytest.raises(ValueError, match="not a constant"):
        tpl.offset("lim")
    layout = tpl.build("blk", sizes={"m": 5}, constants={"h": 0.01})
    assert layout.keys == ["blk.k", "blk.J", "blk.lim"]
    values = {"blk.k": [1.0, 2.0, 3.0], "blk.J": np.arange(15.0).reshape(3, 5),
              "blk.lim": np.full(5, 7.0)}  # fmt: skip
    p = layout.pack(values)
    a, b = tpl.linear_offset("lim", "m")
    assert_allclose(p[tpl.offset("k") : 3], [1, 2, 3])
    assert p[tpl.offset("h")] == 0.01
    assert_allclose(p[tpl.offset("J") : tpl.offset("J") + 15], np.arange(15.0))
    assert_allclose(p[a + 5 * b :], 7.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(sizes={}, constants={"h": 1.0}), "missing \\['m'\\]"),
        (dict(sizes={"m": 2, "q": 1}, constants={"h": 1.0}), "unknown \\['q'\\]"),
        (dict(sizes={"m": 2}), "constants are \\['h'\\]; missing \\['h'\\]"),
        (dict(sizes={"m": 2}, constants={"h": 1.0}, checks={"nope": None}), "nope"),
    ],
)
def test_template_build_checks_what_it_is_given(kwargs, match):
    with pytest.raises(ValueError, match=match):
        _template().build("blk", **kwargs)


def test_a_bad_value_is_refused_by_the_entry_check():
    layout = _template().build("blk", sizes={"m": 2}, constants={"h": 1.0})
    with pytest.raises(ValueError, match="blk.lim must be > 0"):
        layout.pack({"blk.k": np.zeros(3), "blk.J": np.zeros((3, 2)), "blk.lim": [1.0, -1.0]})


def test_layouts_pickle_with_the_standard_library():
    for block in (rigid_body_plant(), attitude_plant(), sensors.sensor_noise(sigma=0.1),
                  actuators.actuator_lag(0.05)):  # fmt: skip
        layout = block.kernel.layout
        again = pickle.loads(pickle.dumps(layout))
        assert_allclose(again.pack(block.params), layout.pack(block.params))


@pytest.mark.parametrize(
    "module, template, names",
    [
        (plant, plant.PLANT_PARAMS, ("_P_K", "_P_W", "_P_SIGMA", "_P_LIMIT", "_P_H",
                                     "_P_SUBSTEPS", "_P_J")),
        (rigid_body, rigid_body.RIGID_BODY_PARAMS, ("_P_I", "_P_IINV", "_P_W", "_P_LIMIT",
                                                    "_P_H", "_P_SUBSTEPS", "_P_J")),
        (actuators, actuators.LAG_PARAMS, ("_LAG_H", "_LAG_TAU")),
        (sources, sources.HARMONIC_PARAMS, ("_H_OFFSET", "_H_COS", "_H_SIN", "_H_FREQUENCY",
                                            "_H_PHASE")),
    ],
)  # fmt: skip
def test_kernel_offsets_come_from_the_block_layout(module, template, names):
    # The constants the kernels read are the template's, in its order: nothing hand-written.
    keys = [p.key for p in template.params]
    assert [getattr(module, n) for n in names] == [template.offset(k) for k in keys]


def test_fault_and_performance_offsets_follow_their_layouts():
    m = 4
    layout = faults.actuator_fault().kernel.layout
    strides = [faults._F_LAM, faults._F_BIAS, faults._F_ON, faults._F_RAMP, faults._F_DRIFT,
               faults._F_STUCK, faults._F_WIN, faults._F_DUTY, faults._F_SEED, faults._F_LIMIT,
               faults._F_J]  # fmt: skip
    assert [s * m for s in strides] == [layout.offset(e.key) for e in layout.params]
    perf = performance.PERFORMANCE_PARAMS
    assert [performance.PERF_PHI0, performance.PERF_PHI_INF, performance.PERF_DELTA,
            performance.PERF_LOWER, performance.PERF_UPPER] == [
        perf.offset(k) for k in ("phi0", "phi_inf", "delta", "lower", "upper")
    ]  # fmt: skip


@pytest.mark.parametrize("substeps", [1, 3])
def test_the_generic_rk4_update_matches_the_python_reference(substeps):
    """The plant's sampled update (rk4_update on its derivative kernel) against the Python
    RK4 on the same rates (plant.rk4_step): an independent implementation of the scheme."""
    h = 2e-3
    block = attitude_plant(timebase="sampled", h=h, substeps=substeps)
    p = block.kernel.layout.pack(block.params)
    x = np.array([0.3, -0.2, 0.5, 0.1, -0.4, 0.2])
    u = np.array([1.0, -2.0, 0.5, 3.0, 0.01, -0.02, 0.03])

    def rates(s):
        dx = np.empty(6)
        plant_rates(s, u, p, dx)
        return dx

    xn, info = np.empty(6), np.zeros(3)
    assert block.kernel.update(0.0, x, u, p, xn, info) == OK
    assert_allclose(xn, rk4_step(rates, x, h, substeps), rtol=0, atol=1e-15)


def test_the_rigid_body_update_stops_at_gimbal_lock():
    block = rigid_body_plant(RigidBodyModel(), timebase="sampled", h=1e-3)
    p = block.kernel.layout.pack(block.params)
    x = np.array([0.0, np.pi / 2, 0.0, 0.0, 0.0, 0.0])
    xn, info = np.empty(6), np.zeros(3)
    code = block.kernel.update(0.0, x, np.zeros(7), p, xn, info)
    assert code != OK and int(info[0]) == 1


def test_initial_state_rules():
    rule = SignalState((("chi1", 3), ("chi2", 3)))
    assert_allclose(rule({"chi1": [1, 2, 3], "chi2": 0.5}), [1, 2, 3, 0.5, 0.5, 0.5])
    with pytest.raises(ValueError, match="needs the initial 'chi2'"):
        rule({"chi1": [1, 2, 3]})
    assert_allclose(SignalState((("chi2", 3),), nstates=5)({"chi2": [1, 2, 3]}), [1, 2, 3, 0, 0])
    assert_allclose(ConstantState((1.0, 2.0))({}), [1.0, 2.0])
    assert attitude_plant().kernel.initial_state is plant.PLANT_INITIAL_STATE


def test_one_check_for_the_dataclass_and_the_layout():
    with pytest.raises(ValueError, match="omega0 must be a finite orbit rate"):
        PlantModel(omega0=-1.0)
    with pytest.raises(ValueError, match="plant.omega0 must be a finite orbit rate"):
        attitude_plant().kernel.layout.pack({**attitude_plant().params, "plant.omega0": -1.0})
    with pytest.raises(ValueError, match="omega0 must be a finite orbit rate"):
        RigidBodyModel(omega0=-1.0)


def _static_kernel():
    from ftcblocks.actuators import _saturation_output

    layout = actuators.SATURATION_PARAMS.build("s", sizes={"n": 2})
    return Kernel("s", 0, 2, 2, layout, _saturation_output)


def test_kernel_system_dt_none_is_timebase_free():
    sys = kernel_system(_static_kernel(), inputs=["a[0]", "a[1]"], outputs=["b[0]", "b[1]"],
                        params={"s.lower": [-1, -1], "s.upper": [1, 1]})  # fmt: skip
    assert sys.dt is None  # fits a sampled or a continuous loop
    # a block with states is never timebase-free
    for timebase, match in (("sampled", "needs dt = h > 0"), ("continuous", "needs dt = 0")):
        lag = actuators.actuator_lag(0.1, timebase=timebase)
        with pytest.raises(ValueError, match=match):
            kernel_system(lag.kernel, inputs=lag.input_labels, outputs=lag.output_labels,
                          states=lag.state_labels, params=lag.params, dt=None)  # fmt: skip
        with pytest.raises(ValueError, match="only a stateless block"):
            static_timebase(lag)
