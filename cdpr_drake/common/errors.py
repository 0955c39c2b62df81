"""Errors meant for people, and the checks that raise them.

The one place for number checks: every config's `validate` and every
system's constructor check their numbers with these, so that a bound (and
its message) is written once. Each returns the value in the type the caller
stores, or raises ConfigError whose message starts with the field's dotted
name.
"""

import math

import numpy as np


class ConfigError(ValueError):
    """Bad input: the message is one line that names the field and what was
    expected. The command line prints it and exits with status 2."""


def is_real(value) -> bool:
    # bool is an int to Python, but never a number a person meant.
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool
    )


def finite_number(value, field: str) -> float:
    """value as a float, or a ConfigError naming `field`."""
    if not is_real(value) or not math.isfinite(value):
        raise ConfigError(f"{field}: expected a finite number, got {value!r}")
    return float(value)


def positive_number(value, field: str, allow_infinity: bool = False) -> float:
    """value as a float if finite (or +inf, with allow_infinity) and > 0, or a
    ConfigError naming `field`."""
    if (
        not is_real(value)
        or math.isnan(value)
        or value <= 0
        or (value == math.inf and not allow_infinity)
    ):
        raise ConfigError(f"{field}: expected a positive number, got {value!r}")
    return float(value)


def non_negative_number(
    value, field: str, what: str = "a number", unit: str = ""
) -> float:
    """value as a float if finite and ≥ 0, or a ConfigError naming `field`
    (and saying "expected {what} ≥ 0 {unit}", e.g. "a time", "s")."""
    if not is_real(value) or not math.isfinite(value) or value < 0:
        bound = f"≥ 0 {unit}" if unit else "≥ 0"
        raise ConfigError(f"{field}: expected {what} {bound}, got {value!r}")
    return float(value)


def whole_number(value, field: str, minimum: int | None = None) -> int:
    """value as an int if it is one (not a bool, not a float) and ≥ minimum,
    or a ConfigError naming `field`."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ConfigError(f"{field}: expected a whole number, got {value!r}")
    if minimum is not None and value < minimum:
        raise ConfigError(f"{field}: expected a whole number ≥ {minimum}, got {value}")
    return int(value)


# Drake's RandomGenerator (a std::mt19937) takes a 32-bit seed.
SEED_LIMIT = 2**32


def random_seed(value, field: str) -> int:
    """value as an int if it is a seed, 0 to 2**32 − 1, or a ConfigError
    naming `field`."""
    value = whole_number(value, field)
    if not 0 <= value < SEED_LIMIT:
        raise ConfigError(f"{field}: expected 0 to 2**32 - 1, got {value}")
    return value


def one_of(value, choices, field: str):
    """value if it is one of `choices`, or a ConfigError naming `field` and
    listing them."""
    choices = list(choices)
    if isinstance(value, type(choices[0])) and value in choices:
        return value
    if len(choices) == 2:
        expected = f"{choices[0]!r} or {choices[1]!r}"
    else:
        expected = f"one of {choices}"
    raise ConfigError(f"{field}: expected {expected}, got {value!r}")
