"""Distributions, grids and per-run draws of ftcblocks.campaigns.dispersions."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import stats

from ftcblocks.campaigns.dispersions import (
    Choice,
    Dispersions,
    Grid,
    LogUniform,
    Normal,
    TruncatedNormal,
    Uniform,
    parse_key,
    run_stream,
)

N = 4000  # runs per moment check
BASE = {"a.x": np.zeros(()), "a.v": np.zeros(3), "a.M": np.zeros((2, 2))}


def _sample(dist, n=N, seed=11):
    disp = Dispersions({"a.x": (parse_key("a.x"), dist)}, seed=seed)
    return np.array([float(disp.draw(i, BASE)["a.x"]) for i in range(n)])


CASES = [
    (Uniform(-1.0, 3.0), stats.uniform(loc=-1.0, scale=4.0)),
    (Normal(2.0, 0.5), stats.norm(2.0, 0.5)),
    (TruncatedNormal(0.5, 0.3, 0.0, 1.0), stats.truncnorm(-0.5 / 0.3, 0.5 / 0.3, 0.5, 0.3)),
    (TruncatedNormal(0.0, 1.0, 1.0, np.inf), stats.truncnorm(1.0, np.inf)),
    (LogUniform(1e-3, 1e1), stats.loguniform(1e-3, 1e1)),
]


@pytest.mark.parametrize("dist, truth", CASES, ids=lambda c: getattr(c, "name", ""))
def test_sample_moments(dist, truth):
    x = _sample(dist)
    mean, var = truth.mean(), truth.var()
    mu4 = truth.expect(lambda y: (y - mean) ** 4)
    # Tolerances: 5 standard errors of the sample mean (sqrt(var/N)) and of the sample
    # variance (sqrt((mu4 - var^2)/N)); a correct sampler fails with probability < 1e-6.
    assert abs(x.mean() - mean) < 5 * np.sqrt(var / N)
    assert abs(x.var(ddof=1) - var) < 5 * np.sqrt((mu4 - var**2) / N)
    lo, hi = truth.support()
    assert x.min() >= lo and x.max() <= hi
    # And the whole distribution: Kolmogorov-Smirnov against SciPy's.
    assert stats.kstest(x, truth.cdf).pvalue > 1e-4


def test_choice_frequencies():
    values, p = [0.0, 1.0, 5.0], [0.2, 0.5, 0.3]
    x = _sample(Choice(values, p))
    for v, pv in zip(values, p, strict=True):
        freq = np.mean(x == v)
        # 5 binomial standard errors.
        assert abs(freq - pv) < 5 * np.sqrt(pv * (1 - pv) / N)
    assert set(np.unique(x)) <= set(values)


def test_whole_vector_entries_are_independent_and_broadcast():
    disp = Dispersions(
        {"a.v": (parse_key("a.v"), Normal([0.0, 10.0, 20.0], [1.0, 2.0, 3.0]))}, seed=3
    )
    x = np.array([disp.draw(i, BASE)["a.v"] for i in range(N)])
    assert x.shape == (N, 3)
    assert_allclose(x.mean(axis=0), [0, 10, 20], atol=5 * 3 / np.sqrt(N))
    assert_allclose(x.std(axis=0), [1, 2, 3], rtol=5 * np.sqrt(0.5 / N))
    corr = np.corrcoef(x.T)[np.triu_indices(3, 1)]
    assert np.all(np.abs(corr) < 5 / np.sqrt(N))


def test_a_runs_draw_depends_on_nothing_but_seed_run_and_key():
    disp = Dispersions(
        {
            "a.x": (parse_key("a.x"), Uniform(0, 1)),
            "a.v[1]": (parse_key("a.v[1]"), Normal(0, 1)),
        },
        seed=42,
    )
    forward = [disp.draw(i, BASE) for i in range(20)]
    backward = [disp.draw(i, BASE) for i in reversed(range(20))][::-1]
    for f, b in zip(forward, backward, strict=True):
        assert f.keys() == b.keys()
        for k in f:
            assert np.array_equal(f[k], b[k])
    # Adding a dispersion leaves the other keys' draws unchanged.
    more = Dispersions({**disp.random, "a.v[0]": (parse_key("a.v[0]"), Normal(0, 1))}, seed=42)
    assert all(more.draw(i, BASE)["a.x"] == forward[i]["a.x"] for i in range(20))
    # The stream is the run's child of SeedSequence(seed), split by key.
    ss = np.random.SeedSequence(42).spawn(8)[7]
    assert ss.spawn_key == (7,)
    rng = run_stream(42, 7, "a.x")
    assert rng.bit_generator.seed_seq.spawn_key[0] == 7
    assert rng.bit_generator.seed_seq.entropy == ss.entropy
    # A different seed changes the draws.
    other = Dispersions(disp.random, seed=43)
    assert other.draw(0, BASE)["a.x"] != forward[0]["a.x"]


def test_apply_and_columns():
    disp = Dispersions({}, seed=0)
    full = disp.apply({"a.v[1]": np.array(2.0), "a.M[0, 1]": np.array(5.0)}, BASE)
    assert_allclose(full["a.v"], [0, 2, 0])
    assert_allclose(full["a.M"], [[0, 5], [0, 0]])
    assert BASE["a.v"][1] == 0  # the base is not modified
    cols = disp.columns({"a.v": np.array([1.0, 2.0, 3.0]), "a.M[0, 1]": np.array(4.0)})
    assert cols == {"a.v[0]": 1.0, "a.v[1]": 2.0, "a.v[2]": 3.0, "a.M[0, 1]": 4.0}


def test_grid_cells_full_factorial():
    grid = Grid(
        {
            "g": ((parse_key("a.v[0]"), parse_key("a.v[1]")), np.array([0.0, 1.0, 2.0])),
            "a.x": ((parse_key("a.x"),), np.array([10.0, 20.0])),
        }
    )
    assert grid.n_cells == 6 and grid.shape == (3, 2)
    cells = [tuple(grid.cell(i).values()) for i in range(12)]
    assert cells[:6] == [(0, 10), (0, 20), (1, 10), (1, 20), (2, 10), (2, 20)]
    assert cells[6:] == cells[:6]
    disp = Dispersions({}, grid, seed=0)
    d = disp.draw(3, BASE)
    assert float(d["a.v[0]"]) == float(d["a.v[1]"]) == 1.0 and float(d["a.x"]) == 20.0


@pytest.mark.parametrize(
    "key, match",
    [
        ("a.nope", "dispersed key 'a.nope': unknown parameter 'a.nope'; known keys: a.M, a.v"),
        ("a.v[3]", "index out of range"),
        ("a.v[0, 0]", "index out of range"),
    ],
)
def test_check_rejects_bad_keys(key, match):
    disp = Dispersions({key: (parse_key(key), Uniform(0, 1))})
    with pytest.raises(ValueError, match=match):
        disp.check(BASE)


def test_check_rejects_an_entry_set_twice():
    disp = Dispersions(
        {
            "a.v": (parse_key("a.v"), Uniform(0, 1)),
            "a.v[2]": (parse_key("a.v[2]"), Uniform(0, 1)),
        }
    )
    with pytest.raises(ValueError, match=r"set by both 'a.v' and 'a.v\[2\]'"):
        disp.check(BASE)


@pytest.mark.parametrize("text", ["", "a.v[", "a.v[x]", "1a", "a.v[1,]", 3])
def test_parse_key_rejects(text):
    with pytest.raises(ValueError, match="bad"):
        parse_key(text)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: Uniform(1, 1), "low must be < high"),
        (lambda: Normal(0, -1), "std must be >= 0"),
        (lambda: TruncatedNormal(0, 1, 2, 1), "low must be < high"),
        (lambda: TruncatedNormal(0, 0, 0, 1), "std must be > 0"),
        (lambda: LogUniform(0, 1), "0 < low < high"),
        (lambda: Choice([]), "non-empty"),
        (lambda: Choice([1, 2], [0.5, 0.6]), "summing to 1"),
    ],
)
def test_bad_distribution_arguments(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_shape_mismatch_is_reported():
    disp = Dispersions({"a.v": (parse_key("a.v"), Uniform([0, 0], [1, 1]))})
    with pytest.raises(ValueError, match="does not broadcast"):
        disp.draw(0, BASE)


def test_tied_keys_get_one_draw():
    tied = (parse_key("a.v[0]"), parse_key("a.x"))
    disp = Dispersions({"both": (tied, Uniform(0, 1))}, seed=5)
    disp.check(BASE)
    for i in range(5):
        d = disp.draw(i, BASE)
        assert float(d["a.v[0]"]) == float(d["a.x"])
    assert disp.draw(0, BASE)["a.x"] != disp.draw(1, BASE)["a.x"]
    bad = Dispersions({"b": ((parse_key("a.v"), parse_key("a.x")), Uniform(0, 1))})
    with pytest.raises(ValueError, match="different shapes"):
        bad.check(BASE)
