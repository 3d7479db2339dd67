"""Tests of ftcblocks.overrides: KEY=VALUE block-parameter overrides."""

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from ftcblocks.overrides import (
    check_parameter_keys,
    did_you_mean,
    loop_parameters,
    parameter_keys,
    parse_overrides,
    parse_value,
)
from ftcblocks.paper import paper_loop

KNOWN = {"fault.bias": np.zeros(4), "controller.nu": 0.5, "plant.J": np.zeros((3, 4))}


@pytest.mark.parametrize(
    "text, expected",
    [("0.9", 0.9), ("-2", -2.0), ("1e-3", 1e-3), (" 3 ", 3.0)],
)
def test_numbers_are_floats(text, expected):
    value = parse_value(text)
    assert isinstance(value, float) and value == expected


def test_lists_are_float_arrays():
    value = parse_value("[[1, 0], [0, 1]]")
    assert value.dtype == float
    assert_array_equal(value, np.eye(2))


@pytest.mark.parametrize(
    "text",
    ["True", "'x'", "{1: 2}", "1j", "[1, 'a']", "[[1, 2], [3]]", "open('f')", "1 +", ""],
)
def test_non_numbers_are_refused(text):
    with pytest.raises(ValueError, match="number"):
        parse_value(text, key="k")


def test_overrides_take_the_known_shape():
    out = parse_overrides(["controller.nu=2", "fault.bias=[0, 1, 2, 3]"], KNOWN)
    assert_array_equal(out["fault.bias"], [0, 1, 2, 3])
    assert out["controller.nu"] == 2.0
    assert_array_equal(parse_overrides(["fault.bias=1"], KNOWN)["fault.bias"], np.ones(4))
    broadcast = parse_overrides(["plant.J=[1, 2, 3, 4]"], KNOWN)["plant.J"]
    assert broadcast.shape == (3, 4)
    assert_array_equal(broadcast[2], [1, 2, 3, 4])


@pytest.mark.parametrize(
    "item, match",
    [
        ("fault.bais=1", r"unknown parameter 'fault.bais'; did you mean fault.bias\?"),
        ("zzz=1", "known keys: controller.nu, fault.bias, plant.J"),
        ("=1", "expects KEY=VALUE"),
        ("fault.bias", "expects KEY=VALUE"),
        ("controller.nu=[1, 2]", "is a scalar"),
        ("plant.J=[1, 2]", r"shape \(3, 4\); got shape \(2,\)"),
    ],
)
def test_bad_items_are_named(item, match):
    with pytest.raises(ValueError, match=match):
        parse_overrides([item], KNOWN)


def test_loop_parameters_include_the_fallback_keys():
    loop = paper_loop()
    known = loop_parameters(loop)
    assert set(loop.params) <= set(known)
    # The nominal model is read by the observer and the controller, falling back to the plant.
    assert "model.J" in known and "model.J" not in loop.params
    assert_array_equal(known["model.J"], loop.params["plant.J"])


def test_a_key_given_twice_is_refused():
    """Before, the later value silently won: which one was meant cannot be told."""
    with pytest.raises(ValueError, match=r"--set fault.bias is given twice; give each key once"):
        parse_overrides(["fault.bias=1", "controller.nu=2", "fault.bias=[0, 1, 2, 3]"], KNOWN)


@pytest.mark.parametrize(
    "keys, match",
    [
        (
            ["fault.effectivenes"],
            r"^params: unknown parameter 'fault.effectivenes'; did you mean "
            r"fault.effectiveness\?$",
        ),
        (
            ["fault.bias", "plant.JJ"],
            r"^params: unknown parameter 'plant.JJ'; did you mean plant.J",
        ),
        (["zz"], r"known keys: .*controller\.nu.*fault\.bias"),
        ([3], "parameter keys are strings"),
    ],
)
def test_check_parameter_keys_names_the_key_and_its_close_matches(keys, match):
    loop = paper_loop()
    with pytest.raises(ValueError, match=match):
        check_parameter_keys(keys, loop)


def test_check_parameter_keys_accepts_every_key_the_loop_reads():
    loop = paper_loop()
    keys = parameter_keys(loop)
    assert set(loop.params) <= keys and "model.J" in keys  # a kernel's fallback key
    check_parameter_keys(keys, loop)  # no error
    check_parameter_keys(["x0"], {"a.b"}, extra=["x0"], source="[params]")
    with pytest.raises(ValueError, match=r"^\[params\]: unknown parameter 'x1'"):
        check_parameter_keys(["x1"], {"a.b"}, extra=["x0"], source="[params]")


def test_did_you_mean():
    assert did_you_mean(["onsett"], ["onset", "bias"]) == "; did you mean onset?"
    assert did_you_mean(["zzz"], ["onset", "bias"]) == ""
    assert did_you_mean(["onsett", "bais"], ["onset", "bias"]) == (
        "; did you mean onset for 'onsett'; bias for 'bais'?"
    )
