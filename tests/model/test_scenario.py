"""Scenarios: the built-in experiments, overrides, nominal vs truth, and bad
input refused with one line that names the field."""

import numpy as np
import pytest

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.scenario import (
    Scenario,
    builtin_scenarios,
    load_scenario,
    make_models,
)


def test_the_six_experiments_are_the_papers():
    assert {f"E{i}" for i in range(1, 7)} <= set(builtin_scenarios())
    expect = {
        "E1": (0.0, False),
        "E2": (0.0, True),
        "E3": (0.04, False),
        "E4": (0.04, True),
        "E5": (0.08, False),
        "E6": (0.08, True),
    }
    for name, (slack, tca) in expect.items():
        s = load_scenario(name)
        assert s.experiment == name
        assert s.slack_m == slack and s.tca.enabled == tca
        assert s.slack_cables == [1, 2]
        assert s.tca.tau_threshold_N == 1.0 and s.tca.k_c == 0.04
        assert s.control_rate_hz == 25.0 and s.tca.rate_hz == 25.0


def test_overrides_in_yaml_syntax():
    s = load_scenario(
        "E4",
        [
            "tca.k_c=0.02",
            "tca.enabled=false",
            "model_errors.cable_EA_scale=!Gaussian {mean: 1.0, stddev: 0.05}",
            "adaptive={gain_at_zero: 2.0, gain_at_infinity: 0.5, slope_at_zero: 10}",
            "camera.mode=rendered",
        ],
    )
    assert s.tca.k_c == 0.02 and not s.tca.enabled
    assert s.tca.rate_hz == 25.0  # untouched siblings keep their values
    assert s.adaptive.gain_at_zero == 2.0
    assert s.camera.mode == "rendered"
    assert s.slack_m == 0.04


def test_scenario_round_trips_through_yaml(tmp_path):
    s = load_scenario("E6", ["seed=7"])
    path = tmp_path / "s.yaml"
    path.write_text(s.to_yaml())
    again = load_scenario(str(path))
    assert again.to_yaml() == s.to_yaml()


@pytest.mark.parametrize(
    "overrides, needle",
    [
        (["tca.kc=1"], "scenario.tca.kc: unknown key"),
        (["tca.k_c=fast"], "scenario.tca.k_c: expected a number"),
        (["tca.k_c=-1"], "tca.k_c"),
        (["duration_s=0"], "duration_s"),
        (["duration_s=.nan"], "duration_s"),
        (["tca.rate_hz=1000"], "tca.rate_hz: expected 25 to 512"),
        (["slack_m=-0.01"], "slack_m"),
        (["camera.mode=fisheye"], "camera.mode"),
        (["lambda_gain=0"], "lambda_gain"),
        (["latency_s=0.5"], "latency_s"),
        (["initial_pose.xyz=[1, 2]"], "initial_pose"),
        (["slack_m"], "--set: expected key=value"),
        (["=3"], "--set"),
    ],
)
def test_bad_scenarios_are_refused_with_one_line(overrides, needle):
    with pytest.raises(ConfigError) as info:
        load_scenario("E4", overrides)
    assert needle in str(info.value)
    assert "\n" not in str(info.value)


def test_missing_file_and_unknown_experiment(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_scenario(str(tmp_path / "nope.yaml"))
    with pytest.raises(ConfigError, match="E1"):
        load_scenario("E9")


def test_models_ideal_and_perturbed():
    ideal = make_models(load_scenario("E4", ["ideal=true"]))
    assert ideal.true_robot is ideal.nominal_robot
    assert ideal.true_X_PC.IsExactlyEqualTo(ideal.nominal_X_PC)
    a = make_models(load_scenario("E4", ["seed=1"]))
    b = make_models(load_scenario("E4", ["seed=1"]))
    c = make_models(load_scenario("E4", ["seed=2"]))
    np.testing.assert_array_equal(a.true_robot.p_WA, b.true_robot.p_WA)
    assert not np.allclose(a.true_robot.p_WA, c.true_robot.p_WA)
    dA = a.true_robot.p_WA - a.nominal_robot.p_WA
    assert 0 < np.abs(dA).max() < 0.01  # millimetres, as the defaults say
    scale = a.true_robot.EA / a.nominal_robot.EA
    assert np.all((scale >= 0.9) & (scale <= 1.1))
    dX = a.nominal_X_PC.InvertAndCompose(a.true_X_PC)
    assert 0 < np.linalg.norm(dX.translation()) < 0.02


def test_default_scenario_validates():
    Scenario().validate()
