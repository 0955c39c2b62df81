"""Typed YAML loading (cdpr_drake.common.config): the form of a document is
checked here, with the YAML path in the message; what the values mean is
each config's validate (tests/model/test_validate.py)."""

import dataclasses

import pytest

from cdpr_drake.common.config import load_yaml
from cdpr_drake.common.errors import ConfigError


@dataclasses.dataclass
class Inner:
    gain: float = 1.0
    count: int = 2


@dataclasses.dataclass
class Outer:
    name: str = "x"
    enabled: bool = True
    inner: Inner = dataclasses.field(default_factory=Inner)
    values: list[float] = dataclasses.field(default_factory=list)
    limit: float | None = None


def test_loads_over_the_defaults():
    loaded = load_yaml(Outer, "inner: {gain: 0.5}\nvalues: [1, 2.5]\n", "doc")
    assert loaded == Outer(inner=Inner(gain=0.5), values=[1.0, 2.5])
    assert load_yaml(Outer, "", "doc") == Outer()
    assert load_yaml(Outer, "# nothing but a comment\n", "doc") == Outer()
    again = load_yaml(Outer, "limit: 3.0\n", "doc", defaults=loaded)
    assert again.limit == 3.0 and again.inner.gain == 0.5


@pytest.mark.parametrize(
    "text, message",
    [
        ("inner: [1\n", "doc: not valid YAML"),
        ("- 1\n", "doc: expected a mapping"),
        ("innr: {}\n", "doc.innr: unknown key; expected one of"),
        ("inner: {gain: fast}\n", "doc.inner.gain: expected a number, got 'fast'"),
        ("inner: {count: 1.5}\n", "doc.inner.count: expected a whole number"),
        ("enabled: 1\n", "doc.enabled: expected true or false"),
        ("name: 3\n", "doc.name: expected a string"),
        ("values: 3\n", "doc.values: expected a list"),
        ("values: [1, x]\n", "doc.values[1]: expected a number"),
        ("limit: [1]\n", "doc.limit: expected one of"),
        # No field of any schema takes NaN or infinity.
        ("inner: {gain: .nan}\n", "doc.inner.gain: expected a finite number"),
        ("values: [1, -.inf]\n", "doc.values[1]: expected a finite number"),
    ],
)
def test_the_form_is_checked_with_the_yaml_path(text, message):
    with pytest.raises(ConfigError) as info:
        load_yaml(Outer, text, "doc")
    assert str(info.value).startswith(message), str(info.value)
    assert "\n" not in str(info.value)


def test_values_are_left_to_validate():
    # A negative gain has the right form: refusing it is Inner's business.
    assert load_yaml(Outer, "inner: {gain: -1.0}\n", "doc").inner.gain == -1.0
