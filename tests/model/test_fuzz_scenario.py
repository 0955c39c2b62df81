"""A hypothesis fuzz of the scenario loader: random YAML mappings that mix
valid and invalid keys and values, as a file and as --set overrides. The
loader may accept them or refuse them with a one-line ConfigError, and
nothing else: no other exception, ever."""

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.scenario import Scenario, load_scenario

# Real keys (so that many examples get past the first check) and a few
# misspelt or invented ones.
TOP_KEYS = [
    "experiment",
    "duration_s",
    "control_rate_hz",
    "lambda_gain",
    "latency_s",
    "adaptive",
    "tca",
    "camera",
    "initial_pose",
    "desired_pose",
    "slack_cables",
    "slack_m",
    "pretension_min_N",
    "settle_s",
    "ideal",
    "model_errors",
    "seed",
    "log_rate_hz",
    "end",
    "faults",
    "simulator",
    "record",
    "robot",
    "durration_s",
    "Tca",
    "",
]
NESTED_KEYS = [
    "enabled",
    "rate_hz",
    "tau_threshold_N",
    "k_c",
    "xyz",
    "rxyz_deg",
    "mode",
    "X_CdT",
    "tag_size_m",
    "kind",
    "cable",
    "t_start",
    "t_end",
    "value",
    "rate",
    "max_velocity_m_per_s",
    "gain_at_zero",
    "integration_scheme",
    "max_speed_m_per_s",
    "bogus",
]
FAULT_KINDS = ["cable_break", "sensor_nan", "tag_occlusion", "winch_stall", "meteor"]

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-2.0, 2.0),
    st.integers(-10, 600),
    st.sampled_from([0, 1, 8, 9, 25.0, 75.0, 0.04, -1e-9, 1e300]),
)
scalars = st.one_of(
    numbers,
    st.booleans(),
    st.none(),
    st.sampled_from(["E4", "acrobot", "geometric", "rendered", "yes", "", "1.0"]),
    st.sampled_from(FAULT_KINDS),
    st.text(max_size=8),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.dictionaries(st.sampled_from(NESTED_KEYS), inner, max_size=4),
    ),
    max_leaves=12,
)
scenarios = st.dictionaries(st.sampled_from(TOP_KEYS), values, max_size=5)


def _mostly(good, bad=values):
    """Usually a good value, sometimes anything."""
    return st.one_of(good, good, good, bad)


triples = st.lists(st.floats(-1.5, 1.5), min_size=3, max_size=3)
poses = st.fixed_dictionaries(
    {},
    optional={
        "xyz": _mostly(triples),
        "rxyz_deg": _mostly(st.lists(st.floats(-200, 200), min_size=3, max_size=3)),
    },
)
faults = st.fixed_dictionaries(
    {"kind": _mostly(st.sampled_from(FAULT_KINDS[:-1] + ["sensor_stuck"]))},
    optional={
        "cable": _mostly(st.integers(0, 9)),
        "t_start": _mostly(st.floats(0, 3)),
        "t_end": _mostly(st.floats(0, 3)),
        "value": _mostly(st.floats(-30, 80)),
        "rate": _mostly(st.floats(0, 1)),
        "max_velocity_m_per_s": _mostly(st.floats(0, 1)),
    },
)
# Scenarios that are valid but for a field or two, to reach the checks that
# need the robot (initial pose, tag in view, τ_t < τ_max, faults).
plausible = st.fixed_dictionaries(
    {},
    optional={
        "duration_s": _mostly(st.floats(0.1, 20)),
        "lambda_gain": _mostly(st.floats(0.01, 2)),
        "slack_m": _mostly(st.floats(0, 0.1)),
        "slack_cables": _mostly(st.lists(st.integers(1, 9), max_size=3)),
        "seed": _mostly(st.integers(-1, 2**33)),
        "initial_pose": _mostly(poses),
        "tca": _mostly(
            st.fixed_dictionaries(
                {},
                optional={
                    "rate_hz": _mostly(st.sampled_from([25.0, 100.0, 512.0, 513.0])),
                    "tau_threshold_N": _mostly(st.floats(-5, 100)),
                    "k_c": _mostly(st.floats(-0.1, 0.1)),
                },
            )
        ),
        "camera": _mostly(st.fixed_dictionaries({}, optional={"X_CdT": poses})),
        "faults": _mostly(st.lists(faults, max_size=3)),
        "model_errors": _mostly(
            st.fixed_dictionaries({}, optional={"cable_EA_scale": st.floats(0.5, 1.5)})
        ),
    },
)


def _yaml(value) -> str:
    """Flow-style YAML of a value (JSON has no NaN or infinity)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        escaped = value.replace("\\", "\\\\").replace('"', '\\"')
        escaped = "".join(c if c.isprintable() else f"\\x{ord(c):02x}" for c in escaped)
        return f'"{escaped}"'
    if isinstance(value, list):
        return "[" + ", ".join(_yaml(v) for v in value) + "]"
    return "{" + ", ".join(f"{_yaml(k)}: {_yaml(v)}" for k, v in value.items()) + "}"


def _accepts_or_refuses(load):
    try:
        scenario = load()
    except ConfigError as e:
        message = str(e)
        assert message and "\n" not in message
        return
    assert isinstance(scenario, Scenario)


@settings(
    max_examples=400,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(mapping=st.one_of(scenarios, plausible))
def test_scenario_files(tmp_path, mapping):
    path = tmp_path / "fuzz.yaml"
    path.write_text(_yaml(mapping) + "\n")
    _accepts_or_refuses(lambda: load_scenario(str(path)))


@settings(max_examples=200, deadline=None)
@given(
    key=st.lists(st.sampled_from(TOP_KEYS + NESTED_KEYS), min_size=1, max_size=3),
    value=values,
)
def test_overrides(key, value):
    item = ".".join(key) + "=" + _yaml(value)
    _accepts_or_refuses(lambda: load_scenario("E4", [item]))


@settings(max_examples=100, deadline=None)
@given(text=st.text(max_size=40))
def test_any_text(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("fuzz") / "text.yaml"
    path.write_text(text)
    _accepts_or_refuses(lambda: load_scenario(str(path)))
