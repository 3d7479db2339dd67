"""Tests of the layout templates (one source of a block's offsets), the generic RK4 update,
the initial-state rules and kernel_system's timebases."""

import pickle

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks.blocks import (
    actuators,
    controllers,
    faults,
    observers,
    performance,
    plant,
    rigid_body,
    sensors,
    sources,
)
from ftcblocks.blocks.plant import PlantModel, attitude_plant, plant_rates, rk4_step
from ftcblocks.blocks.rigid_body import RigidBodyModel, rigid_body_plant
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
    from ftcblocks.blocks.actuators import _saturation_output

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


def test_linear_offset_with_several_sizes():
    tpl = LayoutTemplate([Param("a", (2,)), Param("s", ("s",)), Param("m", ("m",)),
                          Param("z", ())])  # fmt: skip
    assert tpl.linear_offset("z", "s", "m") == (2, 1, 1)
    assert tpl.linear_offset("m", "s") == (2, 1)
    with pytest.raises(ValueError, match="sized by \\['m'\\]"):
        tpl.linear_offset("z", "s")
    layout = tpl.build("b", sizes={"s": 5, "m": 3})
    assert layout.offset("b.z") == 2 + 5 + 3


@pytest.mark.parametrize("timebase", ["sampled", "continuous"])
@pytest.mark.parametrize("model, saturated", [("paper", False), ("paper", True),
                                              ("rigid-body", False), ("rigid-body", True)])
def test_observer_kernels_read_the_block_layout(timebase, model, saturated):
    # The constants the observer's kernels read are where its built layout packs each entry.
    o = observers
    block = o.learning_observer(model=model, saturated_input=saturated, timebase=timebase)
    layout, m = block.kernel.layout, block.ninputs - 6
    assert [layout.offset(f"observer.{k}") for k in ("q", "l1", "l2", "l3")] == [
        o._Q, o._L1, o._L2, o._L3]
    affine = model != "paper" or saturated
    if timebase == "sampled":
        assert (layout.offset("h"), layout.offset("delay_steps")) == (o._H, o._N)
        start = (o._AS_MODEL + o._AS_MODEL_M * m) if affine else o._S_MODEL
        limit = o._AS_LIMIT
    else:
        assert [layout.offset(k) for k in ("pade_order", "pade_D", "pade")] == [
            o._PADE_N, o._PADE_D, o._PADE]
        n = int(layout.unpack(layout.pack(block.params))["pade_order"])
        s = n * n + 2 * n
        assert layout.offsets["pade"].stop - layout.offsets["pade"].start == s
        start = (o._AC_MODEL + o._AC_MODEL_S * s + o._AC_MODEL_M * m) if affine else (
            o._C_MODEL + o._C_MODEL_S * s)
        limit = o._AC_LIMIT + o._AC_LIMIT_S * s
    if affine:
        assert layout.offset("model_kind") == start
        key = controllers.THRUST_LIMIT_KEY if saturated else "thrust_limit"
        assert layout.offset(key) == limit
    else:
        assert [layout.offset(f"model.{k}") for k in ("k", "omega0", "sigma", "J")] == [
            start + o._M_K, start + o._M_W, start + o._M_SIGMA, start + o._M_J]


@pytest.mark.parametrize("ppb", [True, False])
@pytest.mark.parametrize("model, saturation", [("paper", "none"), ("paper", "auxiliary"),
                                               ("rigid-body", "none"),
                                               ("rigid-body", "auxiliary")])
def test_controller_kernels_read_the_block_layout(ppb, model, saturation):
    c = controllers
    build = c.ppb_controller if ppb else c.backstepping_controller
    block = build(model=model, saturation=saturation)
    layout, m = block.kernel.layout, block.noutputs
    assert [layout.offset(f"controller.{k}") for k in ("lambda1", "lambda2", "nu", "epsilon")] \
        + [layout.offset("robust")] == [c._L1, c._L2, c._NU, c._EPS, c._ROBUST]
    if ppb:
        assert [layout.offset(f"performance.{k}") for k in
                ("phi0", "phi_inf", "delta", "lower", "upper")] == [
            c._PHI0, c._PHI_INF, c._DELTA, c._LOWER, c._UPPER]  # fmt: skip
    if model == "paper" and saturation == "none":
        start = c._MODEL_PPB if ppb else c._MODEL_BS
        a, b = c._PINV_PPB if ppb else c._PINV_BS
        assert [layout.offset(f"model.{k}") for k in ("k", "omega0", "sigma")] == [
            start + c._M_K, start + c._M_W, start + c._M_SIGMA]
        assert layout.offset("model.J_pinv") == a + b * m
    else:
        aux = c._AUX_PPB if ppb else c._AUX_BS
        keyed = saturation == "auxiliary"
        assert layout.offset("compensate") == aux
        assert layout.offset("controller.k_xi" if keyed else "k_xi") == aux + c._AUX_KXI
        assert layout.offset("controller.xi0" if keyed else "xi0") == aux + c._AUX_XI0
        assert [layout.offset(k) for k in ("h", "n_thrusters")] == [aux + c._AUX_H,
                                                                    aux + c._AUX_M]
        limit = c.THRUST_LIMIT_KEY if keyed else "thrust_limit"
        assert layout.offset(limit) == aux + c._AUX_LIMIT
        assert layout.offset("model_kind") == aux + c._AUX_MODEL + c._AUX_MODEL_M * m


@pytest.mark.parametrize("timebase", ["sampled", "continuous"])
def test_the_observer_declares_its_initial_state(timebase):
    block = observers.learning_observer(timebase=timebase)
    x0 = block.kernel.initial_state({"chi1": np.zeros(3), "chi2": [0.1, -0.2, 0.3]})
    assert_allclose(x0, observers.observer_initial_state(block, [0.1, -0.2, 0.3]), rtol=0)


def test_saturated_layouts_pickle_with_the_standard_library():
    # (the per-thruster limit's check was a lambda: not picklable)
    for block in (observers.learning_observer(saturated_input=True),
                  controllers.ppb_controller(saturation="auxiliary")):  # fmt: skip
        layout = block.kernel.layout
        again = pickle.loads(pickle.dumps(layout))
        assert_allclose(again.pack(block.params), layout.pack(block.params))
