"""Errors meant for people, and the checks that raise them."""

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


def positive_number(value, field: str) -> float:
    """value as a float if finite and > 0, or a ConfigError naming `field`."""
    if not is_real(value) or not math.isfinite(value) or value <= 0:
        raise ConfigError(f"{field}: expected a positive number, got {value!r}")
    return float(value)


def non_negative_number(value, field: str) -> float:
    """value as a float if finite and ≥ 0, or a ConfigError naming `field`."""
    if not is_real(value) or not math.isfinite(value) or value < 0:
        raise ConfigError(f"{field}: expected a number ≥ 0, got {value!r}")
    return float(value)
