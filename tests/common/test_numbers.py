"""Numbers written as YAML 1.2 writes them (`2.0e5`, `2e5`) are numbers
wherever a float is expected, though YAML 1.1 (PyYAML, Drake's loader)
reads them as strings; a quoted one, or one in a string field, stays a
string; an overflow is refused as not finite; bounds refuse huge values."""

import dataclasses

import pytest

from cdpr_drake.common.config import load_yaml, plain_floats
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.robot import RobotConfig, load_robot_config
from cdpr_drake.model.scenario import Scenario, load_scenario


@dataclasses.dataclass
class Inner:
    gain: float = 0.0
    count: int = 0


@dataclasses.dataclass
class Outer:
    name: str = ""
    value: float = 0.0
    maybe: float | None = None
    values: list[float] = dataclasses.field(default_factory=list)
    table: dict[str, float] = dataclasses.field(default_factory=dict)
    inner: Inner = dataclasses.field(default_factory=Inner)


@pytest.mark.parametrize(
    "text, number",
    [
        ("2.0e5", 2.0e5),
        ("2e5", 2.0e5),
        ("-1E-3", -1.0e-3),
        ("+3e+2", 300.0),
        (".5e1", 5.0),
        ("1e-5", 1.0e-5),
        ("2.0e+5", 2.0e5),  # YAML 1.1's own form, left as it is
    ],
)
def test_an_exponent_is_a_number_in_a_float_field(text, number):
    config = load_yaml(Outer, f"value: {text}\nmaybe: {text}\n", "x")
    assert config.value == number and config.maybe == number


def test_lists_mappings_nested_fields_anchors_and_merge_keys():
    text = "values: [2e5, 1.5e-3, 7]\ntable: {a: 1e2, b: &n 4e1}\ninner: {gain: *n}\n"
    config = load_yaml(Outer, text, "x")
    assert config.values == [2.0e5, 1.5e-3, 7.0]
    assert config.table == {"a": 100.0, "b": 40.0}
    assert config.inner.gain == 40.0
    merged = load_yaml(Outer, "table: &b {gain: 3e0}\ninner: {<<: *b}\n", "x")
    assert merged.inner.gain == 3.0 and merged.table == {"gain": 3.0}


def test_quoted_numbers_strings_and_whole_numbers_are_left_alone():
    with pytest.raises(ConfigError, match=r"x.value: expected a number, got '2e5'"):
        load_yaml(Outer, 'value: "2e5"\n', "x")
    assert load_yaml(Outer, "name: 2e5\n", "x").name == "2e5"
    with pytest.raises(ConfigError, match=r"x.inner.count: expected a whole number"):
        load_yaml(Outer, "inner: {count: 2e5}\n", "x")
    # Text whose numbers are already YAML 1.1's is returned unchanged.
    text = "value: 2.0e+5  # a comment\nvalues: [1, 2.5]\n"
    assert plain_floats(Outer, text) == text


def test_an_overflow_is_refused_as_not_finite():
    with pytest.raises(ConfigError, match=r"x.value: expected a finite number"):
        load_yaml(Outer, "value: 1e400\n", "x")


def test_robot_file_and_scenario_overrides(tmp_path):
    text = load_robot_config("acrobot")
    path = tmp_path / "robot.yaml"
    # The robot's own numbers, written with exponents.
    source = (
        "name: r\n"
        f"exit_points_W: {[list(map(float, p)) for p in text.exit_points_W]}\n"
        f"anchor_points_P: {[list(map(float, p)) for p in text.anchor_points_P]}\n"
        "mass_kg: 3.5e0\n"
        "cable_EA_N: [2.0e3]\n"
    )
    path.write_text(source)
    robot = load_yaml(RobotConfig, path.read_text(), "robot")
    assert robot.cable_EA_N == [2000.0] and robot.mass_kg == 3.5
    assert load_scenario("E4", ["tca.k_c=4e-2"]).tca.k_c == 0.04
    e4 = load_scenario("E4", ["duration_s=1e1"])
    assert isinstance(e4, Scenario) and e4.duration_s == 10.0
    gaussian = load_scenario(
        "E4", ["model_errors.cable_EA_scale=!Gaussian {mean: 1e0, stddev: 5e-2}"]
    ).model_errors.cable_EA_scale
    assert (gaussian.mean, gaussian.stddev) == (1.0, 0.05)


def test_a_huge_number_reaches_the_bounds_and_is_refused():
    with pytest.raises(ConfigError, match=r"robot.cable_EA_N: .*expected at most"):
        load_scenario("E4", ["robot.cable_EA_N=[2e12]"])
