"""Tests of the sensor blocks: noise statistics, reproducibility, quantization, delay."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks.blocks.sensors import counter_normal, measurement_delay, quantizer, sensor_noise

H = 1e-3


def _run(sys, U, params=None):
    x = np.zeros(sys.nstates)
    out = []
    for k in range(U.shape[1]):
        t = k * H
        out.append(sys.output(t, x, U[:, k], params=params))
        x = sys.dynamics(t, x, U[:, k], params=params)
    return np.array(out).T


def test_white_noise_statistics():
    K = 20000
    noise = sensor_noise(sigma=[0.1, 0.2, 0.0], bias=[0.0, 0.05, 0.3], seed=11)
    y = _run(noise, np.zeros((3, K)))
    for i, (s, b) in enumerate([(0.1, 0.0), (0.2, 0.05), (0.0, 0.3)]):
        if s == 0:
            assert_allclose(y[i], b, atol=0)
            continue
        z = (y[i] - b) / s
        # N = 20000 iid N(0,1): standard errors 0.007 (mean), 0.01 (variance), 0.007 (lag-1).
        assert abs(z.mean()) < 0.03
        assert abs(z.var() - 1) < 0.04
        assert abs(np.corrcoef(z[:-1], z[1:])[0, 1]) < 0.03
    # channels are independent
    assert abs(np.corrcoef(y[0], y[1])[0, 1]) < 0.03


def test_normals_pass_a_moment_check():
    z = np.array([counter_normal(5, k, 2, 0) for k in range(50000)])
    # skewness 0, kurtosis 3 (standard errors 0.011, 0.022)
    assert abs(np.mean(z**3)) < 0.05
    assert abs(np.mean(z**4) - 3) < 0.1


def test_random_walk_variance_grows_linearly():
    q, K, runs = 0.3, 400, 400
    noise = sensor_noise(n=1, walk=q, seed=0)
    finals = []
    for seed in range(runs):
        y = _run(noise, np.zeros((1, K)), params={"noise.seed": seed})
        finals.append(y[0, [99, 399]])
    finals = np.array(finals)
    t = np.array([99, 399]) * H
    # Var b(t) = q² t; with 400 runs the sample variance is within ±15 % (3.2 std errors).
    assert_allclose(finals.var(axis=0), q**2 * t, rtol=0.15)
    assert abs(finals[:, 1].mean()) < 3 * q * np.sqrt(t[1] / runs)


def test_noise_is_reproducible_and_seeded():
    noise = sensor_noise(sigma=0.1, walk=0.1, seed=4)
    U = np.zeros((3, 50))
    a, b = _run(noise, U), _run(noise, U)
    assert_allclose(a, b, atol=0)
    c = _run(noise, U, params={"noise.seed": 5})
    assert np.abs(a - c).max() > 1e-3


@pytest.mark.slow
def test_noise_of_a_run_does_not_depend_on_the_batch():
    from ftcblocks.engines.api import simulate_batch
    from ftcblocks.paper import paper_loop

    loop = paper_loop().insert(sensor_noise(sigma=1e-3, seed=0), "chi2", to="observer")
    alone = simulate_batch(loop, 0.02, params_batch={"noise.seed": [7]})
    mixed = simulate_batch(loop, 0.02, params_batch={"noise.seed": [3, 7, 9]})
    col = list(alone.output_labels).index("chi2_noise[0]")
    assert_allclose(mixed.outputs[:, col, 1], alone.outputs[:, col, 0], atol=0)
    assert np.abs(mixed.outputs[:, col, 0] - mixed.outputs[:, col, 1]).max() > 1e-5


def test_quantization_staircase():
    qz = quantizer([0.1, 0.5, 1.0])
    u = np.linspace(-2, 2, 401)
    y = np.array([qz.output(0.0, [], np.array([v, v, v])) for v in u]).T
    for i, step in enumerate([0.1, 0.5, 1.0]):
        assert_allclose(y[i] / step, np.round(y[i] / step), atol=1e-9)  # on the grid
        assert np.all(np.abs(y[i] - u) <= step / 2 + 1e-12)  # nearest level
        assert np.all(np.diff(y[i]) >= -1e-12)  # monotone staircase
    with pytest.raises(ValueError, match="step"):
        quantizer(0.0)


def test_measurement_delay_shifts_the_measurement():
    md = measurement_delay(steps=3)
    U = np.arange(30.0).reshape(3, 10)
    y = _run(md, U)
    assert_allclose(y[:, 3:], U[:, :7])


@pytest.mark.parametrize(
    "kwargs, match", [(dict(sigma=-1), "sigma"), (dict(seed=-1), "seed"), (dict(seed=1.5), "seed")]
)
def test_bad_noise_arguments_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        sensor_noise(**kwargs)
