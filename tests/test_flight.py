"""The flight-like scenario: its blocks, its values, both models from the API and the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks import simulate
from ftcblocks.blocks.rigid_body import validate_inertia
from ftcblocks.cli import main
from ftcblocks.paper import paper_loop
from ftcblocks.scenario_files import scenario_from_dict
from ftcblocks.scenarios import FLIGHT_INERTIA, flight_scenario, get_scenario, paper_scenario

H = 1e-3
DELAY_STEPS = 4


@pytest.fixture(scope="module")
def flight_run():
    loop = paper_loop("flight")
    return loop, simulate(loop, 0.3)


def _sig(resp, base):
    labels = list(resp.output_labels)
    return np.asarray(resp.outputs[[labels.index(f"{base}[{i}]") for i in range(3)]])


def test_values_and_blocks():
    sc = flight_scenario()
    assert sc is not None and get_scenario("flight").name == "flight"
    assert sc.truth == "rigid-body"
    assert_allclose(sc.truth_inertia, FLIGHT_INERTIA)
    validate_inertia(FLIGHT_INERTIA)  # a physical rigid body, products of inertia included
    assert np.count_nonzero(FLIGHT_INERTIA - np.diag(np.diag(FLIGHT_INERTIA))) == 6
    assert_allclose(sc.thrust_limit, 30.0)
    assert (sc.actuator_lag, sc.measurement_delay) == (0.02, 0.004)
    loop = paper_loop(sc)
    roles = set(loop.info.blocks) if hasattr(loop.info, "blocks") else set()
    names = {s.name for s in loop.syslist}
    assert {"lag", "delay_chi1", "delay_chi2", "noise_chi1", "noise_chi2"} <= names | roles
    assert loop.ftc.labels["plant"] == "rigid-body"
    assert_allclose(loop.params["plant.inertia"], FLIGHT_INERTIA)
    assert_allclose(loop.params["fault.thrust_limit"], 30.0)


def test_the_sensors_the_controller_reads(flight_run):
    # chi1_meas(t_k) = chi1(t_{k-4}) + white noise of 1e-4 rad; the monitor's e is the truth.
    loop, resp = flight_run
    chi1, meas = _sig(resp, "chi1"), _sig(resp, "chi1_meas")
    err = meas[:, DELAY_STEPS:] - chi1[:, :-DELAY_STEPS]
    assert abs(err.std() / 1e-4 - 1) < 0.1  # 900 draws: the std is known to about 3 %
    rate = _sig(resp, "chi2_meas")[:, DELAY_STEPS:] - _sig(resp, "chi2")[:, :-DELAY_STEPS]
    assert abs(rate.std() / 1.4e-3 - 1) < 0.1
    yd = _sig(resp, "yd")
    assert_allclose(_sig(resp, "e"), chi1 - yd, atol=1e-12)


def test_thrust_limited_and_lagged(flight_run):
    _, resp = flight_run
    labels = list(resp.output_labels)
    ua = np.asarray(resp.outputs[[labels.index(f"ua[{i}]") for i in range(4)]])
    assert np.all(np.abs(ua) <= 30.0)
    u = np.asarray(resp.outputs[[labels.index(f"u[{i}]") for i in range(4)]])
    lag = np.asarray(resp.outputs[[labels.index(f"u_lag[{i}]") for i in range(4)]])
    a = np.exp(-H / 0.02)  # the exact discretisation of tau y' = u - y, inputs held
    assert_allclose(lag[:, 1:], a * lag[:, :-1] + (1 - a) * u[:, :-1], atol=1e-9)


def test_noise_needs_the_sampled_timebase():
    with pytest.raises(ValueError, match="timebase='sampled'"):
        paper_loop("flight", timebase="continuous")
    # Without noise the rest of the flight hardware builds in continuous time.
    quiet = flight_scenario().with_(angle_noise=0.0, rate_noise=0.0)
    assert paper_loop(quiet, timebase="continuous").dt == 0


def test_paper_scenario_has_none_of_it():
    loop = paper_loop(paper_scenario())
    assert not {"lag", "noise_chi1", "delay_chi1"} & {s.name for s in loop.syslist}
    assert np.all(np.isinf(loop.params["fault.thrust_limit"]))


def test_scenario_file_keys_and_checks():
    sc = scenario_from_dict(
        {"base": "paper", "truth": "rigid-body", "thrust_limit": [10, 20, 30, 40],
         "actuator_lag": 0.03, "angle_noise": 2e-4, "noise_seed": 7},
        source="f.toml",
    )  # fmt: skip
    assert_allclose(sc.thrust_limit, [10, 20, 30, 40])
    assert (sc.truth, sc.actuator_lag, sc.noise_seed) == ("rigid-body", 0.03, 7)
    assert scenario_from_dict({"base": "flight"}, source="g.toml").truth == "rigid-body"
    for bad, match in [
        ({"truth": "exact"}, "truth must be one of"),
        ({"actuator_lag": -0.01}, "actuator_lag must be a time"),
        ({"inertia": [[200, 0, 0], [0, 400, 0], [0, 0, 100]]}, "triangle inequality"),
        ({"noise_seed": 1.5}, "noise_seed must be an integer"),
        ({"thrust_lim": 3.0}, "unknown key"),
    ]:
        with pytest.raises(ValueError, match=match):
            scenario_from_dict({"base": "paper", **bad}, source="bad.toml")


@pytest.mark.parametrize("model", ["paper", pytest.param("rigid-body", marks=pytest.mark.slow)])
def test_cli_runs_both_models_on_flight(tmp_path, model):
    out = tmp_path / model
    code = main(["simulate", "--scenario", "flight", "--model", model, "--t-final", "0.1",
                 "--out", str(out)])  # fmt: skip
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["outcome"]["value"] == "held"
    assert metrics["controllable"]["value"] is True
    assert metrics["sigma_min"]["value"] > 0
    assert metrics["run"]["plant"] == "rigid-body" and metrics["run"]["model"] == model


def test_lock_in_place_states_change_nothing_until_a_thruster_sticks(flight_run):
    # The python-control path (no new compiled diagram): the fault block with its
    # lock-in-place states gives the stateless block's run bit for bit while nothing is
    # stuck, and a stuck thruster then holds its delivered thrust of the onset sample.
    plain = simulate(flight_run[0], 0.3, engine="control")
    loop = paper_loop("flight", lock_in_place=True)
    assert loop.nstates == flight_run[0].nstates + 8  # held thrust and flag per thruster
    held = simulate(loop, 0.3, engine="control")
    assert list(held.output_labels) == list(plain.output_labels)
    assert np.array_equal(held.outputs, plain.outputs)
    onset = np.array([0.0, 0.1, 0.0, 0.0])
    stuck = simulate(loop, 0.3, engine="control",
                     params={"fault.stuck": [0, 1, 0, 0], "fault.onset": onset})  # fmt: skip
    free = simulate(loop, 0.3, engine="control", params={"fault.onset": onset})
    k = int(np.searchsorted(stuck.time, 0.1 - 1e-9))
    ua1 = np.asarray(stuck.outputs[list(stuck.output_labels).index("ua[1]")])
    assert np.array_equal(stuck.outputs[:, : k + 1], free.outputs[:, : k + 1])
    assert np.all(ua1[k:] == ua1[k]) and not np.all(free.outputs[:, k:] == stuck.outputs[:, k:])


def test_lock_in_place_keyword_is_checked():
    for kwargs, match in [
        (dict(lock_in_place=1), "True or False"),
        (dict(lock_in_place=True, timebase="continuous"), "timebase='sampled'"),
    ]:
        with pytest.raises(ValueError, match=match):
            paper_loop("paper", **kwargs)
    with pytest.raises(ValueError, match="with fault= given"):
        paper_loop("paper", fault=paper_loop("paper").info.given["fault"], lock_in_place=True)
