"""The exact-model loop (observer and controller on the rigid body's control-affine form)
against independent truth: the rigid-body truth plant, the closed-form lumped disturbance,
python-control, and the paper's loop it reduces to."""

from __future__ import annotations

import json

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks import simulate, trajectory_frame
from ftcblocks.blocks.affine_model import affine_model
from ftcblocks.blocks.faults import ActuatorFault
from ftcblocks.blocks.rigid_body import rigid_body_accel
from ftcblocks.blocks.sources import DisturbanceSignal, ReferenceSignal
from ftcblocks.errors import BoundViolationError
from ftcblocks.paper import paper_loop
from ftcblocks.scenarios import get_scenario

SAMPLED_TOL = 1e-9


def _cols(frame, base, n=3):
    return np.stack([frame[f"{base}[{i}]"].to_numpy() for i in range(n)], 1)


def _healthy():
    return get_scenario("paper").with_(name="paper-healthy", fault=ActuatorFault.healthy(4))


def _holds(loop):
    resp = simulate(loop, on_violation="truncate")
    assert resp.violation is None, str(resp.violation)
    f = trajectory_frame(resp)
    e, lo, hi = _cols(f, "e"), _cols(f, "bound_lo"), _cols(f, "bound_hi")
    assert f["time"].iloc[-1] == pytest.approx(20.0)
    # Inside the bound at every kept sample, with a margin (measured 0.14-0.15 rad).
    assert np.minimum(hi - e, e - lo).min() > 0.05
    return f


@pytest.mark.parametrize("scenario", ["paper", "healthy"])
def test_exact_model_loop_keeps_the_bound_on_the_rigid_body_sampled(scenario):
    sc = get_scenario("paper") if scenario == "paper" else _healthy()
    f = _holds(paper_loop(sc, plant="rigid-body", model="rigid-body"))
    late = f["time"].to_numpy() >= 10.0
    # Tracks to a few mrad after the transient (measured ≤ 1.6e-3 rad RMS on [10, 20] s).
    assert np.sqrt(np.mean(_cols(f, "e")[late] ** 2, 0)).max() < 5e-3


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["paper", "healthy"])
def test_exact_model_loop_keeps_the_bound_on_the_rigid_body_continuous(scenario):
    sc = get_scenario("paper") if scenario == "paper" else _healthy()
    _holds(paper_loop(sc, plant="rigid-body", model="rigid-body", timebase="continuous"))


@pytest.mark.parametrize("scenario", ["paper", "healthy"])
def test_paper_model_loop_still_loses_the_bound_on_the_rigid_body(scenario):
    """Recorded, not hidden: the paper's model treats J u_a as the Euler-angle acceleration;
    on the exact rigid body its loop leaves the bound at t ≈ 1.1 s (1.096 s with the paper's
    faults, 1.115 s without)."""
    sc = get_scenario("paper") if scenario == "paper" else _healthy()
    resp = simulate(paper_loop(sc, plant="rigid-body"), on_violation="truncate")
    assert isinstance(resp.violation, BoundViolationError)
    assert 1.0 < resp.violation.time < 1.2


def test_observer_estimates_the_body_frame_lumped_disturbance():
    """Constant reference, constant d, the paper's faults: at rest d̂ = κ d_l exactly (κ the
    learning observer's steady gain 1/(1 + q(1 − l₁)/(l₂ + l₃))), with d_l in closed form
    J(Λ − I)u + JΔu + d from the commanded thrust and the fault, and equal to what the truth
    plant's states imply, G⁻¹(χ̈₁ − F) − J u.  Measured |d̂ − κ d_l| = 1.2e-6 at 30 s (still
    decaying with the loop's slowest mode)."""
    sc = get_scenario("paper").with_(
        name="steady", reference=ReferenceSignal.constant([1.8, 0.1, 0.6]),
        disturbance=DisturbanceSignal.constant([0.5, 2.0, 1.0]), t_final=30.0,
    )  # fmt: skip
    loop = paper_loop(sc, plant="rigid-body", model="rigid-body", robust="tanh")
    f = trajectory_frame(simulate(loop))
    J = np.asarray(loop.params["plant.J"], float)
    lam, bias = sc.fault.effectiveness, sc.fault.bias
    u, ua = _cols(f, "u", 4), _cols(f, "ua", 4)
    d = _cols(f, "d")
    closed = (J @ ((lam - 1.0) * u + bias).T).T + d
    assert_allclose(_cols(f, "d_l"), closed, rtol=0, atol=1e-12)
    # What the truth plant's states imply, at a few samples (affine decomposition).
    I = np.diag(sc.plant.inertia)
    for k in (0, len(f) // 2, len(f) - 2):
        x = np.concatenate([_cols(f, "chi1")[k], _cols(f, "chi2")[k]])
        acc = np.empty(3)
        rigid_body_accel(x, np.concatenate([ua[k], d[k]]), I, np.linalg.inv(I), sc.plant.omega0,
                         J, acc)  # fmt: skip
        F, G = affine_model(x[:3], x[3:], "rigid-body", inertia=I, omega0=sc.plant.omega0)
        assert_allclose(np.linalg.solve(G, acc - F) - J @ u[k], closed[k], rtol=0, atol=1e-9)
    kappa = sc.observer_gains.steady_gain
    assert_allclose(_cols(f, "dhat")[-1], kappa * closed[-1], rtol=1e-5)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(model="rigid-body"),
        # Each variant is one more diagram to compile (CI time): the default run keeps the
        # exact model and the flight law (exact model with the saturation-aware law).
        pytest.param(
            dict(model="rigid-body", observer="tlo", controller="backstepping"),
            marks=pytest.mark.slow,
        ),
        dict(model="rigid-body", saturation="auxiliary"),
        pytest.param(dict(model="paper", saturation="auxiliary"), marks=pytest.mark.slow),
    ],
)
def test_compiled_engine_equals_python_control_sampled(kwargs):
    loop = paper_loop(plant="rigid-body", **kwargs)
    params = {"fault.thrust_limit": np.full(4, 8.0)} if "saturation" in kwargs else None
    T = np.arange(101) * 1e-3
    ref = ct.input_output_response(loop, T, 0, loop.ftc.x0, params=params)
    res = simulate(loop, 0.1, params=params, return_states=True)
    assert_allclose(res.states, ref.states, rtol=0, atol=SAMPLED_TOL)
    assert_allclose(res.outputs, ref.outputs, rtol=0, atol=SAMPLED_TOL)
    if params:  # the limit is reached, so the compensator is exercised
        xi = res.states[loop.state_slices()["controller"]]
        assert np.abs(xi).max() > 1e-3


def test_compiled_engine_equals_python_control_continuous():
    rtol, atol = 1e-6, 1e-8
    loop = paper_loop(plant="rigid-body", model="rigid-body", timebase="continuous")
    params = None
    T = np.arange(51) * 1e-3
    ref = ct.input_output_response(loop, T, 0, loop.ftc.x0, params=params,
                                   solve_ivp_method="RK45",
                                   solve_ivp_kwargs=dict(rtol=rtol, atol=atol))  # fmt: skip
    res = simulate(loop, 0.05, rtol=rtol, atol=atol, params=params, return_states=True)
    scale = 1 + np.abs(ref.states).max()
    assert np.abs(res.states - ref.states).max() <= 10 * rtol * scale


@pytest.mark.parametrize("model", [pytest.param("paper", marks=pytest.mark.slow), "rigid-body"])
def test_saturation_aware_loop_is_the_papers_law_while_the_limit_is_not_reached(model):
    """No limit (the default +inf) or one never reached: the saturation-aware loop's
    trajectory is the plain loop's, bit for bit (ξ stays 0, sat(u) = u)."""
    plain = simulate(paper_loop(plant="rigid-body", model=model), 1.0)
    aware_loop = paper_loop(plant="rigid-body", model=model, saturation="auxiliary")
    for params in (None, {"fault.thrust_limit": np.full(4, 1e4)}):
        aware = simulate(aware_loop, 1.0, params=params)
        assert np.array_equal(aware.outputs, plain.outputs)


def test_saturation_aware_loop_keeps_the_thrust_it_asks_for_bounded():
    """With a limit that binds, the compensator's state moves and the run stays finite."""
    loop = paper_loop(plant="rigid-body", model="rigid-body", saturation="auxiliary")
    resp = simulate(loop, 2.0, params={"fault.thrust_limit": np.full(4, 8.0)},
                    on_violation="truncate", return_states=True)  # fmt: skip
    xi = resp.states[loop.state_slices()["controller"]]
    assert np.all(np.isfinite(xi)) and np.abs(xi).max() > 1e-3


def test_loop_labels_record_the_model():
    loop = paper_loop(plant="rigid-body", model="rigid-body", saturation="auxiliary")
    assert loop.ftc.labels["model"] == "rigid-body"
    assert loop.ftc.labels["saturation"] == "auxiliary"
    with pytest.raises(ValueError, match="model must be one of"):
        paper_loop(model="quaternion")


def test_simulate_command_selects_the_model(tmp_path):
    from ftcblocks.cli import main

    code = main(["simulate", "--plant", "rigid-body", "--model", "rigid-body", "--t-final",
                 "0.05", "--set", "model.inertia=[[210, 12, -8], [12, 390, 15], [-8, 15, 195]]",
                 "--out", str(tmp_path)])  # fmt: skip
    assert code == 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["run"]["model"] == "rigid-body"
    assert metrics["run"]["params"]["model.inertia"][0][1] == 12
