"""The number checks of cdpr_drake.common.errors: what each accepts, what it
returns, and a refusal that starts with the field's name."""

import math

import numpy as np
import pytest

from cdpr_drake.common.errors import (
    ConfigError,
    finite_number,
    is_real,
    non_negative_number,
    one_of,
    positive_number,
    random_seed,
    whole_number,
)


def _refused(check, value, *args, **kwargs) -> str:
    with pytest.raises(ConfigError) as info:
        check(value, "a.b", *args, **kwargs)
    message = str(info.value)
    assert message.startswith("a.b: expected "), message
    assert "\n" not in message
    return message


def test_is_real_takes_numbers_but_not_bools_or_text():
    assert all(is_real(v) for v in (0, 1.5, np.float64(2), np.int32(3), math.inf))
    assert not any(is_real(v) for v in (True, False, "1", None, [1.0]))


@pytest.mark.parametrize("value", [0, -2, 1.5, np.float64(3.0), np.int64(4)])
def test_finite_number_returns_a_float(value):
    out = finite_number(value, "a.b")
    assert type(out) is float and out == value


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, True, "1", None])
def test_finite_number_refuses(value):
    assert "a finite number" in _refused(finite_number, value)


def test_positive_number():
    assert positive_number(0.5, "a.b") == 0.5
    assert type(positive_number(np.int64(2), "a.b")) is float
    for value in (0, -1.0, math.nan, math.inf, -math.inf, False, "2"):
        assert "a positive number" in _refused(positive_number, value)


def test_positive_number_may_allow_infinity():
    # A winch limit may be infinite (no limit); NaN and −∞ are still refused.
    assert positive_number(math.inf, "a.b", allow_infinity=True) == math.inf
    for value in (math.nan, -math.inf, 0.0):
        _refused(positive_number, value, allow_infinity=True)


def test_non_negative_number():
    assert non_negative_number(0, "a.b") == 0.0
    for value in (-1e-12, math.nan, math.inf, None):
        assert "a number ≥ 0" in _refused(non_negative_number, value)
    message = _refused(non_negative_number, -1.0, "a time", "s")
    assert message == "a.b: expected a time ≥ 0 s, got -1.0"


def test_whole_number():
    assert whole_number(3, "a.b") == 3
    assert type(whole_number(np.int64(3), "a.b", minimum=1)) is int
    for value in (1.0, True, "3", None):
        assert "a whole number" in _refused(whole_number, value)
    assert _refused(whole_number, 0, minimum=1) == (
        "a.b: expected a whole number ≥ 1, got 0"
    )


def test_random_seed_is_32_bit():
    assert random_seed(0, "a.b") == 0
    assert random_seed(2**32 - 1, "a.b") == 2**32 - 1
    for value in (-1, 2**32):
        assert "0 to 2**32 - 1" in _refused(random_seed, value)
    assert "a whole number" in _refused(random_seed, 1.0)


def test_one_of():
    def refused(value, choices):
        return _refused(lambda v, field: one_of(v, choices, field), value)

    assert one_of("b", ("a", "b"), "a.b") == "b"
    assert refused("c", ("a", "b")) == "a.b: expected 'a' or 'b', got 'c'"
    message = refused("d", ("a", "b", "c"))
    assert message == "a.b: expected one of ['a', 'b', 'c'], got 'd'"
    # Not a string at all: refused, not compared element-wise.
    refused(np.array(["a", "b"]), ("a", "b"))
    refused(None, ("a", "b"))
