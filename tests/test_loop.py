"""Tests of the loop assembly and of the paper's closed loop."""

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks.blocks.actuators import transport_delay
from ftcblocks.blocks.observers import LearningObserverGains, learning_observer
from ftcblocks.blocks.performance import PerformanceFunction
from ftcblocks.engines.api import simulate, trajectory_frame
from ftcblocks.errors import BoundViolationError
from ftcblocks.loop import (
    Insertion,
    Loop,
    LoopInfo,
    closed_loop,
    loop_roles,
)
from ftcblocks.paper import PAPER_OUTPUTS as LOOP_OUTPUTS
from ftcblocks.paper import PAPER_ROLES as ROLES
from ftcblocks.paper import paper_loop
from ftcblocks.scenarios import paper_scenario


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
    # [D] (docs: *The model*): the literal faults leave the bound at about 2.9 s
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
    loop = paper_loop(observer=obs)
    assert loop.info.blocks["observer"] is obs
    assert loop.info.labels["observer"] == obs.name
    resp = simulate(loop, 0.05)
    assert np.all(np.isfinite(resp.outputs))


def test_mixed_timebases_rejected():
    loop = paper_loop()
    blocks = dict(loop.info.blocks)
    blocks["observer"] = learning_observer(timebase="continuous")
    with pytest.raises(ValueError, match="one timebase"):
        loop.replace(observer=blocks["observer"])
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
        (dict(plant="flexible"), "plant must be one of"),
        (dict(observer=3), "observer must be"),
        (dict(fault="none"), "fault must be a python-control block"),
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


def _identity(n, name="ident"):
    return ct.nlsys(None, lambda t, x, u, p: u, inputs=n, outputs=n, name=name, dt=None)


@pytest.mark.parametrize("signal, to", [("u", "fault"), ("u", None), ("chi2", "observer")])
def test_identity_insertion_changes_nothing(signal, to, engine):
    base = paper_loop()
    n = 4 if signal == "u" else 3
    loop = base.insert(_identity(n), signal, to=to)
    assert isinstance(loop, Loop) and isinstance(loop.info, LoopInfo)
    r0, r1 = simulate(base, 0.3, engine=engine), simulate(loop, 0.3, engine=engine)
    assert_allclose(r1.outputs[: base.noutputs], r0.outputs, rtol=0, atol=1e-12)
    assert loop.output_labels[base.noutputs] == f"{signal}_ident[0]"


@pytest.mark.slow
def test_insert_routes_only_to_the_chosen_readers():
    base = paper_loop()
    loop = base.insert(transport_delay(steps=[3, 0, 0, 0]), "u", to="fault")
    table = loop.signals()
    assert table["u"]["destinations"] == ["observer", "delay"]  # the observer keeps u
    assert table["u_delay"] == {"source": "delay", "destinations": ["fault"], "size": 4}
    ins = loop.info.insertions[0]
    assert (ins.signal, ins.to, ins.output, ins.role) == ("u", ("fault",), "u_delay", "delay")
    assert [r for r, _ in loop_roles(loop)] == [*ROLES, "delay"]
    assert loop.info.blocks["observer"] is base.info.blocks["observer"]  # untouched
    # the initial state keeps every block's part; the delay starts empty
    assert_allclose(loop.info.x0[: base.nstates], base.info.x0)
    resp = simulate(loop, 0.02)
    frame = trajectory_frame(resp)
    assert_allclose(frame["u_delay[0]"].to_numpy()[3:], frame["u[0]"].to_numpy()[:-3])
    assert_allclose(frame["u_delay[1]"], frame["u[1]"])


def test_inserting_on_an_inserted_signal_and_replacing_keeps_the_wiring():
    base = paper_loop()
    loop = base.insert(transport_delay(steps=2), "u", to="fault").insert(
        _identity(4, "ident"), "u_delay"
    )
    assert loop.signals()["u_delay_ident"]["destinations"] == ["fault"]
    swapped = loop.replace(delay=transport_delay(steps=1))
    assert swapped.signals()["u_delay_ident"]["destinations"] == ["fault"]
    assert swapped.info.blocks["delay"].nstates == 4


def test_extra_block_is_connected_by_name():
    loop = paper_loop().add("probe", _identity(3, "probe").copy(name="probe"))
    assert "y[0]" in loop.output_labels  # the extra block's outputs are loop outputs
    extra = ct.nlsys(None, lambda t, x, u, p: 2 * u, inputs=["chi1[0]"], outputs=["double"],
                     name="twice", dt=None)  # fmt: skip
    loop = paper_loop().add("twice", extra)
    resp = trajectory_frame(simulate(loop, 0.01))
    assert_allclose(resp["double"], 2 * resp["chi1[0]"])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(signal="nope"), "no block of the loop outputs it"),
        (dict(signal="u", to="plant"), "read by"),
        (dict(signal="chi1"), "needs 3 inputs"),
        (dict(signal="u", role="plant"), "role 'plant' is taken"),
        (dict(signal="u", output="ua"), "already exists"),
    ],
)
def test_bad_insertions_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        paper_loop().insert(_identity(4), **kwargs)


def test_replace_and_add_reject_unknown_or_taken_roles():
    loop = paper_loop()
    with pytest.raises(ValueError, match="no block with role"):
        loop.replace(actuator=_identity(4))
    with pytest.raises(ValueError, match="is taken"):
        loop.add("plant", _identity(4))


def test_roles_listed_once_and_loop_roles_needs_a_loop():
    assert set(paper_loop().info.roles) == set(ROLES)
    with pytest.raises(ValueError, match="block table"):
        loop_roles(ct.interconnect([_identity(3)], inputs=[], outputs=[], check_unused=False))


def test_identity_insertion_changes_nothing_in_continuous_time():
    base = paper_loop(timebase="continuous")
    loop = base.insert(_identity(3), "chi2", to=["observer", "controller"])
    r0, r1 = simulate(base, 0.05), simulate(loop, 0.05)
    assert_allclose(r1.outputs[: base.noutputs], r0.outputs, rtol=0, atol=1e-12)


def test_inserted_loop_linearizes_and_opens():
    from ftcblocks.linear.openings import loop_signals, open_loop

    loop = paper_loop(timebase="continuous").insert(
        transport_delay(0.01, timebase="continuous", pade_order=2), "u", to="fault"
    )
    assert loop_signals(loop)["u_delay"]["destinations"] == ["fault"]
    broken = open_loop(loop, "u_delay")
    assert broken.ninputs == 4 and broken.nstates == loop.nstates
    lin = loop.linearize(loop.info.x0, [])
    assert lin.nstates == loop.nstates


def test_paper_loop_takes_insertions_and_the_loop_copies():
    ins = Insertion(transport_delay(steps=[1, 0, 0, 0]), "u", to="fault")
    a = paper_loop(insertions=[ins])
    b = paper_loop().insert(ins.block, "u", to="fault")
    assert a.signals() == b.signals()
    assert_allclose(a.info.x0, b.info.x0)
    c = a.copy(name=a.name)
    assert isinstance(c, Loop) and c.info.insertions[0].output == "u_delay"


# --- the generic assembly: no paper roles, explicit bindings, its own wiring -------------


def _paper_blocks(plant_name="plant"):
    from ftcblocks.blocks.plant import attitude_plant

    blocks = dict(paper_loop().info.given)
    blocks["plant"] = attitude_plant(name=plant_name)
    return blocks


def test_a_renamed_plant_is_bound_explicitly_never_by_silent_fallback():
    blocks = _paper_blocks("truth")
    with pytest.raises(ValueError, match="no other block of this loop gives"):
        closed_loop(**blocks, performance=PerformanceFunction())
    bind = {"plant": "truth"}
    loop = closed_loop(**blocks, performance=PerformanceFunction(),
                       bindings={"controller": bind, "observer": bind, "fault": bind})  # fmt: skip
    assert loop.info.bindings["controller"] == bind
    assert loop.info.reads["controller"]["model.J"] == "truth.J"
    assert loop.info.reads["fault"]["plant.J"] == "truth.J"
    assert "truth.J" in loop.info.blocks["controller"].kernel.layout.keys


def test_the_paper_loop_records_its_bindings():
    loop = paper_loop()
    assert loop.info.reads["observer"]["model.k"] == "plant.k"
    rigid = paper_loop(plant="rigid-body")
    # the exact rigid body has no k: the nominal model keeps the paper's, and says so
    assert rigid.info.reads["controller"]["model.k"] is None
    assert rigid.info.reads["controller"]["model.J"] == "plant.J"


def test_the_generic_assembly_knows_no_roles_or_outputs():
    a = ct.nlsys(None, lambda t, x, u, p: np.ones(2), inputs=0, outputs=["s[0]", "s[1]"],
                 name="src", dt=None)  # fmt: skip
    b = ct.nlsys(None, lambda t, x, u, p: 3 * u, inputs=["s[0]", "s[1]"], outputs=["y[0]", "y[1]"],
                 name="gain", dt=None)  # fmt: skip
    loop = closed_loop(anything=a, other=b)
    assert list(loop.output_labels) == ["s[0]", "s[1]", "y[0]", "y[1]"]
    assert loop.info.roles == ("anything", "other")
    with pytest.warns(DeprecationWarning, match="PAPER_ROLES"):
        from ftcblocks import loop as loop_module

        assert loop_module.ROLES == ROLES


def test_the_loop_wiring_is_the_one_python_control_resolves():
    from ftcblocks.wiring import wiring_of

    loop = paper_loop().insert(transport_delay(steps=[2, 0, 0, 0]), "u", to="fault")
    wiring = loop.info.wiring
    assert wiring_of(loop) is wiring
    assert np.array_equal(wiring.connect_map(), loop.connect_map)
    assert np.array_equal(wiring.output_map(), loop.output_map)
    for idx, role in enumerate(wiring.roles):
        assert wiring.states[role].start == loop.state_offset[idx]
        assert wiring.inputs[role].start == loop.input_offset[idx]
        assert wiring.outputs[role].start == loop.output_offset[idx]
    # a bare interconnect's wiring is read from python-control, and agrees
    bare = ct.interconnect(list(loop.syslist), inputs=[], outputs=list(loop.output_labels),
                           dt=loop.dt, check_unused=False)  # fmt: skip
    read = wiring_of(bare)
    assert np.array_equal(read.connect_map(), wiring.connect_map())
    assert np.array_equal(read.output_map(), wiring.output_map())


def test_an_added_block_has_its_own_initial_state_and_logged_outputs():
    from ftcblocks.blocks.actuators import actuator_lag

    lag = actuator_lag(0.1, 3, signal="chi1", name="filt")
    loop = paper_loop().add("filt", lag, x0=[0.1, 0.2, 0.3])
    assert_allclose(loop.info.x0[loop.state_slices()["filt"]], [0.1, 0.2, 0.3])
    assert "chi1_filt[0]" in loop.output_labels
    again = loop.insert(_identity(4), "u", to="fault")
    assert_allclose(again.info.x0[again.state_slices()["filt"]], [0.1, 0.2, 0.3])
