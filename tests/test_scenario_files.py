"""Tests of ftcblocks.scenario_files: scenarios written as TOML files."""

import textwrap
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks import scenario_files
from ftcblocks._toml import tomllib
from ftcblocks.scenario_files import load_scenario, resolve_scenario, scenario_from_dict
from ftcblocks.scenarios import get_scenario


def _documented_example() -> str:
    doc = scenario_files.__doc__
    block = doc.split("Example (all keys optional)::", 1)[1].split("\nA table's keys", 1)[0]
    return textwrap.dedent(block)


def _write(tmp_path, text, name="case.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_documented_example_loads(tmp_path):
    sc = load_scenario(_write(tmp_path, _documented_example()))
    assert sc.name == "half-thrust"
    assert_allclose(sc.fault.onset, [5.0, 0.0, 0.0, 0.0], rtol=0)
    assert_allclose(sc.fault.effectiveness, [0.5, 1.0, 1.0, 0.7], rtol=0)
    assert_allclose(sc.reference.value(3.0), [0.0, 0.0, 0.0], atol=0)
    # The documented harmonic disturbance, against its formula written out.
    t = 0.7
    expected = [1.5 * np.sin(t), 0.0, 1.0]
    assert_allclose(sc.disturbance.value(t), expected, rtol=1e-12, atol=1e-15)
    # Fields the file leaves out keep the base scenario's values.
    paper = get_scenario("paper")
    assert_allclose(sc.observer_gains.l3, paper.observer_gains.l3, rtol=0)
    assert_allclose(sc.plant.J, paper.plant.J, rtol=0)
    assert sc.plant.omega0 == paper.plant.omega0


def test_empty_file_is_the_base(tmp_path):
    sc = load_scenario(_write(tmp_path, 'base = "as-printed"\n'))
    printed = get_scenario("as-printed")
    assert_allclose(sc.fault.effectiveness, printed.fault.effectiveness, rtol=0)
    assert sc.name == "case"  # the file's stem when the file gives no name


def test_values_reach_the_dataclasses(tmp_path):
    sc = load_scenario(
        _write(
            tmp_path,
            """
            t_final = 7.5
            chi1_0 = [0.1, 0.2, 0.3]
            [plant]
            omega0 = 0.0
            sigma = 1
            [controller_gains]
            robust = "tanh"
            lambda1 = [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 3.0]]
            [disturbance]
            kind = "constant"
            value = [0.1, 0.2, 0.3]
            """,
        )
    )
    assert sc.t_final == 7.5 and sc.plant.sigma == 1.0 and sc.controller_gains.robust == "tanh"
    assert_allclose(sc.controller_gains.lambda1, [1.0, 2.0, 3.0], rtol=0)
    assert_allclose(sc.initial_state[:3], [0.1, 0.2, 0.3], rtol=0)
    assert_allclose(sc.disturbance.value(4.0), [0.1, 0.2, 0.3], rtol=0)


def test_harmonic_reference_has_consistent_derivatives(tmp_path):
    sc = load_scenario(
        _write(
            tmp_path,
            """
            [reference]
            kind = "harmonic"
            offset = [1.8, 0.1, 0.0]
            cos = [0.0, 0.0, 0.6]
            frequency = 1.5
            """,
        )
    )
    t, h = 1.3, 1e-6
    assert_allclose(sc.reference.value(t), [1.8, 0.1, 0.6 * np.cos(1.5 * t)], rtol=1e-12)
    fd = (sc.reference.value(t + h) - sc.reference.value(t - h)) / (2 * h)
    assert_allclose(sc.reference.rate(t), fd, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize(
    "text, match",
    [
        (
            "colour = 1\n",
            r"unknown key\(s\) \['colour'\]; allowed: actuator_lag, angle_noise, base, chi1_0",
        ),
        ("[fault]\nonsett = 1.0\n", r"\[fault\]: unknown key\(s\) \['onsett'\]; allowed: bias,"),
        ("[observer_gains]\nT = 0.02\n", r"allowed: delay, l1, l2, l3, q"),
        ("[reference]\nkind = 'paper'\nvalue = 1\n", r"\(kind = 'paper'\): unknown key"),
        ("[reference]\nkind = 'constant'\n", r"needs value = \[3 numbers\]"),
        ("[reference]\nkind = 'harmonic'\nvalue = 1\n", r"allowed: cos, frequency, kind"),
        (
            "[reference]\nkind = 'sine'\n",
            r"kind must be one of \['constant', 'harmonic', 'paper'\]",
        ),
        ("[disturbance]\nkind = 'zero'\nshape = 'x'\n", r"unknown key\(s\) \['shape'\]"),
        ("[disturbance]\nvalue = 1\n", r"kind must be one of .*; got None"),
        ("fault = 3\n", r"fault must be a table"),
        ("base = 'kepler'\n", "base must be one of"),
    ],
)
def test_unknown_keys_are_named(tmp_path, text, match):
    with pytest.raises(ValueError, match=match):
        load_scenario(_write(tmp_path, text))


@pytest.mark.parametrize(
    "text, match",
    [
        # The same messages as the dataclasses give in Python, prefixed with file and table.
        ("[fault]\neffectiveness = [1.5, 1, 1, 1]\n", r"\[fault\]: effectiveness must lie in"),
        # A vector of the wrong length is blamed on itself, not on the base's bias.
        ("[fault]\neffectiveness = [1.0, 1.0]\n", r"\[fault\]: effectiveness has shape \(2,\)"),
        (
            "[fault]\neffectiveness = [1.0, 1.0]\nbias = [1, 2, 3]\nonset = 0.0\nramp = 0.0\n"
            "drift = 0.0\nstuck = 0.0\nintermittent_window = 0.0\nintermittent_duty = 1.0\n"
            "intermittent_seed = 0\n",
            r"bias must be a scalar or have shape \(2,\)",
        ),
        ("[disturbance]\nkind = 'harmonic'\nsin = [1, 2]\n", r"\[disturbance\]: sin must be"),
        ("[observer_gains]\nl1 = 1.2\n", r"\[observer_gains\]: l1 must satisfy abs\(l1\) < 1"),
        ("[plant]\nsigma = 0\n", r"\[plant\]: sigma must be -1"),
        ("[performance]\nphi0 = 0.05\n", "phi0 must be >= phi_inf"),
        ("[controller_gains]\nrobust = 'sign'\n", "robust must be one of"),
        ("t_final = -1.0\n", "t_final must be a finite number > 0"),
        ("chi1_0 = [1, 2]\n", r"chi1_0 must be a scalar or have shape \(3,\)"),
        ("t_final = 'long'\n", "case.toml: "),
        ("[fault\n", "not valid TOML"),
    ],
)
def test_bad_values_get_the_dataclass_errors(tmp_path, text, match):
    with pytest.raises(ValueError, match=match) as exc:
        load_scenario(_write(tmp_path, text))
    assert str(exc.value).startswith(str(tmp_path / "case.toml"))


def test_missing_file(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_scenario(tmp_path / "nope.toml")


def test_resolve_scenario_names_files_and_objects(tmp_path):
    path = _write(tmp_path, "t_final = 3.0\n")
    assert resolve_scenario(str(path)).t_final == 3.0
    sc = get_scenario("alt-bias")
    assert resolve_scenario(sc) is sc
    assert resolve_scenario("alt-bias").name == "alt-bias"
    with pytest.raises(ValueError, match="give a file ending in .toml or one of"):
        resolve_scenario("papr")


def test_from_dict_matches_the_toml_route(tmp_path):
    text = "[fault]\nbias = [0.0, 1.0, 0.0, 0.0]\n"
    a = scenario_from_dict(tomllib.loads(text), source="x.toml")
    b = load_scenario(_write(tmp_path, text))
    assert np.array_equal(a.fault.bias, b.fault.bias)


def test_readme_example_loads(tmp_path):
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    block = readme.split("```toml\n", 1)[1].split("```", 1)[0]
    sc = load_scenario(_write(tmp_path, block))
    assert sc.t_final == 10.0
    assert_allclose(sc.fault.onset, [5.0, 0.0, 0.0, 0.0], rtol=0)


@pytest.mark.parametrize(
    "text, match",
    [
        (
            "[fault]\neffectiveness = [0.5, 1.0, 1.0]\n",
            r"\[fault\]: effectiveness has shape \(3,\), the base scenario's has \(4,\) "
            r"\(like its bias, onset",
        ),
        ("[fault]\nbias = [1.0, 2.0]\n", r"\[fault\]: bias has shape \(2,\)"),
    ],
)
def test_a_vector_of_the_wrong_length_is_blamed_on_itself(text, match):
    with pytest.raises(ValueError, match=match):
        scenario_files.scenario_from_dict(tomllib.loads(text), source="x.toml")
