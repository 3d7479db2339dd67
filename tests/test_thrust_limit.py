"""The per-thruster thrust limit (``fault.thrust_limit``) on every engine."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from ftcblocks import simulate, simulate_batch
from ftcblocks.blocks.faults import ActuatorFault, actuator_fault
from ftcblocks.engines.api import ENGINES
from ftcblocks.paper import paper_loop
from ftcblocks.scenarios import paper_scenario

LIMIT = np.array([6.0, 5.0, 8.0, 4.0])


def _signal(resp, base):
    labels = list(resp.output_labels)
    return resp.outputs[[i for i, lab in enumerate(labels) if lab.startswith(base + "[")]]


@pytest.fixture(scope="module")
def limited_loop():
    return paper_loop(paper_scenario().with_(thrust_limit=LIMIT))


@pytest.fixture(scope="module")
def runs(limited_loop):
    return {eng: simulate(limited_loop, 0.2, engine=eng) for eng in ENGINES}


@pytest.mark.parametrize("engine", ENGINES)
def test_delivered_thrust_within_the_limit_at_every_step(runs, engine):
    ua, u = _signal(runs[engine], "ua"), _signal(runs[engine], "u")
    assert np.all(np.abs(ua) <= LIMIT[:, None])
    # The limit is active: the commands ask for more than the thrusters give.
    assert np.any(np.abs(u) > LIMIT[:, None])
    assert np.any(np.asarray(np.abs(ua)).max(axis=1) == LIMIT)  # some thruster at its limit


def test_engines_agree_with_the_limit(runs):
    ref = runs["control"].outputs
    for eng in ("compiled", "interpreted"):
        assert_allclose(runs[eng].outputs, ref, atol=1e-9, rtol=0)


def test_batch_of_limits(limited_loop):
    limits = np.stack([LIMIT, 2 * LIMIT, np.full(4, np.inf)], axis=-1)
    res = simulate_batch(limited_loop, 0.2, params_batch={"fault.thrust_limit": limits})
    for b in range(3):
        ua = np.stack([res.output(f"ua[{i}]")[:, b] for i in range(4)])
        assert np.all(np.abs(ua) <= limits[:, b : b + 1])


def test_unlimited_default_is_the_unsaturated_thrust_bit_for_bit():
    rng = np.random.default_rng(3)
    lam, bias = rng.uniform(0, 1, 4), rng.normal(size=4) * 50
    block = actuator_fault(ActuatorFault(lam, bias))
    assert_array_equal(block.params["fault.thrust_limit"], np.full(4, np.inf))
    for _ in range(20):
        u = rng.normal(size=4) * 10.0 ** rng.integers(-3, 6)
        out = block.output(0.0, [], np.concatenate([u, np.zeros(3)]))
        assert_array_equal(out[:4], lam * u + bias)


def test_bias_cannot_push_past_the_limit():
    block = actuator_fault(ActuatorFault([1, 1, 0.5, 1], [0, 3.0, 0, -9.0]), limit=4.0)
    out = block.output(0.0, [], np.array([10.0, 2.0, 10.0, 1.0, 0, 0, 0]))
    # sat(1 sat(10)) = 4; sat(2 + 3) = 4; sat(0.5 sat(10)) = 2; sat(1 - 9) = -4
    assert_allclose(out[:4], [4.0, 4.0, 2.0, -4.0], atol=1e-15)


def test_old_key_and_bad_limits_are_refused():
    with pytest.raises(ValueError, match="thrust_limit must be > 0"):
        paper_scenario().with_(thrust_limit=[1.0, 0.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="thrust_limit"):
        simulate(paper_loop(), 0.01, params={"fault.thrust_limit": -1.0 * np.ones(4)})
