"""Each config dataclass validates its own fields: the default (or a good
value) passes, a bad value is refused with one line that starts with the
field's dotted name. Scenario.validate and TrackingScenario.validate reach
every one of them, with the same names."""

import dataclasses
import inspect
import math
import re
import typing

import pytest
from pydrake.common.schema import Gaussian, Uniform, UniformDiscrete

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.camera import CameraConfig, IntrinsicsConfig, PoseConfig
from cdpr_drake.model.faults import FaultConfig
from cdpr_drake.model.robot import (
    DemoProfileConfig,
    PulleyConfig,
    RobotConfig,
    TensionSensorConfig,
    WinchConfig,
    load_robot_config,
)
from cdpr_drake.model.scenario import (
    EndConfig,
    ModelErrorConfig,
    Scenario,
    ServoConfig,
    TcaConfig,
    TdaConfig,
    validate_simulator,
)
from cdpr_drake.model.tracking import (
    FixedTagConfig,
    TrackConfig,
    TrackingScenario,
    load_tracking_scenario,
)

NAN, INF = math.nan, math.inf


def _fault(**fields):
    return FaultConfig(**({"kind": "winch_stall", "cable": 3, "t_start": 1.0} | fields))


def _nested(name, **fields):
    """A mutation of the sub-config `name` (e.g. the camera's intrinsics)."""

    def mutate(config):
        inner = getattr(config, name)
        return dataclasses.replace(
            config, **{name: dataclasses.replace(inner, **fields)}
        )

    return mutate


# (a good config, the `where` it is given, a change that breaks it, the
# field the message must start with).
CASES = [
    (TcaConfig, "tca", dict(rate_hz=10.0), "tca.rate_hz"),
    (TcaConfig, "tca", dict(rate_hz=600.0), "tca.rate_hz"),
    (TcaConfig, "tca", dict(tau_threshold_N=NAN), "tca.tau_threshold_N"),
    (TcaConfig, "tca", dict(k_c=-0.01), "tca.k_c"),
    (TdaConfig, "tda", dict(rate_hz=0.0), "tda.rate_hz"),
    (TdaConfig, "tda", dict(tau_lb_N=-1.0), "tda.tau_lb_N"),
    (TdaConfig, "tda", dict(tau_ref_N=INF), "tda.tau_ref_N"),
    (TdaConfig, "tda", dict(k=-1e-3), "tda.k"),
    (TdaConfig, "tda", dict(deadband_N=NAN), "tda.deadband_N"),
    (
        ModelErrorConfig,
        "model_errors",
        dict(cable_EA_scale=Uniform(min=1.1, max=0.9)),
        "model_errors.cable_EA_scale.max",
    ),
    (
        ModelErrorConfig,
        "model_errors",
        dict(exit_point_error_m=Gaussian(mean=0.0, stddev=-1.0)),
        "model_errors.exit_point_error_m.stddev",
    ),
    (
        ModelErrorConfig,
        "model_errors",
        dict(anchor_point_error_m=UniformDiscrete(values=[])),
        "model_errors.anchor_point_error_m.values",
    ),
    (
        ModelErrorConfig,
        "model_errors",
        dict(camera_mount_rotation_error_deg=NAN),
        "model_errors.camera_mount_rotation_error_deg",
    ),
    (EndConfig, "end", dict(converged_tolerance=0.0), "end.converged_tolerance"),
    (EndConfig, "end", dict(converged_hold_s=-1.0), "end.converged_hold_s"),
    (EndConfig, "end", dict(target_lost_timeout_s=INF), "end.target_lost_timeout_s"),
    (EndConfig, "end", dict(max_speed_m_per_s=0.0), "end.max_speed_m_per_s"),
    (PoseConfig, "pose", dict(xyz=[1.0, 2.0]), "pose"),
    (PoseConfig, "pose", dict(xyz=None), "pose"),
    (PoseConfig, "pose", dict(rxyz_deg=[0.0, NAN, 0.0]), "pose.rxyz_deg[1]"),
    (IntrinsicsConfig, "k", dict(width=0), "k.width"),
    (IntrinsicsConfig, "k", dict(height=480.0), "k.height"),
    (IntrinsicsConfig, "k", dict(fx=-400.0), "k.fx"),
    (IntrinsicsConfig, "k", dict(fy=NAN), "k.fy"),
    (IntrinsicsConfig, "k", dict(cx=640.0), "k.cx"),
    (IntrinsicsConfig, "k", dict(cy=0.0), "k.cy"),
    (CameraConfig, "camera", dict(mode="fisheye"), "camera.mode"),
    (CameraConfig, "camera", dict(renderer="ospray"), "camera.renderer"),
    (CameraConfig, "camera", dict(period_s=0.0), "camera.period_s"),
    (CameraConfig, "camera", dict(tag_id=-1), "camera.tag_id"),
    (CameraConfig, "camera", dict(tag_size_m=0.0), "camera.tag_size_m"),
    (
        CameraConfig,
        "camera",
        dict(pixel_noise_std_px=-0.5),
        "camera.pixel_noise_std_px",
    ),
    (CameraConfig, "camera", dict(seed=2**32), "camera.seed"),
    (CameraConfig, "camera", _nested("intrinsics", cx=-1.0), "camera.intrinsics.cx"),
    (CameraConfig, "camera", _nested("X_CdT", xyz=[0.0]), "camera.X_CdT"),
    (CameraConfig, "camera", _nested("X_PC", xyz=[0, INF, 0]), "camera.X_PC.xyz[1]"),
    (WinchConfig, "w", dict(max_velocity_m_per_s=0.0), "w.max_velocity_m_per_s"),
    (
        WinchConfig,
        "w",
        dict(max_acceleration_m_per_s2=INF),
        "w.max_acceleration_m_per_s2",
    ),
    (WinchConfig, "w", dict(time_constant_s=-0.1), "w.time_constant_s"),
    (TensionSensorConfig, "s", dict(min_N=NAN), "s.min_N"),
    (TensionSensorConfig, "s", dict(max_N=-30.0), "s.max_N"),
    (TensionSensorConfig, "s", dict(accuracy_N=-0.1), "s.accuracy_N"),
    (TensionSensorConfig, "s", dict(repeatability_N=INF), "s.repeatability_N"),
    (load_robot_config, "robot", dict(mass_kg=0.0), "robot.mass_kg"),
    (load_robot_config, "robot", dict(cable_EA_N=[1.0, 2.0]), "robot.cable_EA_N"),
    (
        load_robot_config,
        "robot",
        _nested("winch", time_constant_s=NAN),
        "robot.winch.time_constant_s",
    ),
    (
        load_robot_config,
        "robot",
        _nested("tension_sensor", accuracy_N=-1.0),
        "robot.tension_sensor.accuracy_N",
    ),
    (PulleyConfig, "p", dict(cable=0), "p.cable"),
    (PulleyConfig, "p", dict(fixed_location_W=[NAN, 0, 0]), "p.fixed_location_W"),
    (PulleyConfig, "p", dict(radius_m=-0.01), "p.radius_m"),
    (PulleyConfig, "p", dict(cable_entry_vector_W=[0.0] * 3), "p.cable_entry_vector_W"),
    (
        load_robot_config,
        "robot",
        dict(pulleys=[PulleyConfig(cable=9)]),
        "robot.pulleys[0].cable",
    ),
    (DemoProfileConfig, "d", dict(first_cables=[0]), "d.first_cables"),
    (DemoProfileConfig, "d", dict(second_m=-0.01), "d.second_m"),
    (DemoProfileConfig, "d", dict(move_m=[0.0]), "d.move_m"),
    (ServoConfig, "servo", dict(law="vs"), "servo.law"),
    (ServoConfig, "servo", dict(ibvs_interaction="goal"), "servo.ibvs_interaction"),
    (_fault, "f", dict(kind="meteor"), "f.kind"),
    (_fault, "f", dict(cable=None), "f.cable"),
    (_fault, "f", dict(cable=9), "f.cable"),
    (_fault, "f", dict(t_start=-1.0), "f.t_start"),
    (_fault, "f", dict(t_end=0.5), "f.t_end"),
    (_fault, "f", dict(value=3.0), "f.value"),
    (_fault, "f", dict(kind="sensor_stuck", value=NAN), "f.value"),
    (_fault, "f", dict(kind="camera_frame_drop", cable=None, rate=1.5), "f.rate"),
    (
        _fault,
        "f",
        dict(kind="camera_frame_drop", cable=None, rate=0.5, seed=-1),
        "f.seed",
    ),
    (
        _fault,
        "f",
        dict(kind="winch_saturation", max_velocity_m_per_s=-0.1),
        "f.max_velocity_m_per_s",
    ),
    (TrackConfig, "track", dict(shape="square"), "track.shape"),
    (TrackConfig, "track", dict(center_xy=[NAN, 0.0]), "track.center_xy[0]"),
    (TrackConfig, "track", dict(semi_axes_m=[0.1, 0.0]), "track.semi_axes_m"),
    (
        TrackConfig,
        "track",
        dict(shape="rounded_rectangle", corner_radius_m=0.5),
        "track.corner_radius_m",
    ),
    (TrackConfig, "track", dict(height_m=INF), "track.height_m"),
    (TrackConfig, "track", dict(speed_m_per_s=0.0), "track.speed_m_per_s"),
    (FixedTagConfig, "fixed_tag", dict(tag_id=-2), "fixed_tag.tag_id"),
    (
        FixedTagConfig,
        "fixed_tag",
        _nested("X_WT", xyz=[NAN] * 3),
        "fixed_tag.X_WT.xyz[0]",
    ),
    (FixedTagConfig, "fixed_tag", dict(margin_px=-1.0), "fixed_tag.margin_px"),
    # What the simulator can run (model/limits.py): the renderer's image and
    # field of view, the camera's rate, the tag family, the winch's lag.
    (IntrinsicsConfig, "k", dict(width=5000, cx=2500.0), "k.width"),
    (IntrinsicsConfig, "k", dict(height=100000), "k.height"),
    (IntrinsicsConfig, "k", dict(fx=1e6), "k.fx"),
    (IntrinsicsConfig, "k", dict(fy=1.0), "k.fy"),
    (CameraConfig, "camera", dict(period_s=1e-4), "camera.period_s"),
    (CameraConfig, "camera", dict(tag_id=587), "camera.tag_id"),
    (CameraConfig, "camera", dict(tag_id=1.0), "camera.tag_id"),
    (FixedTagConfig, "fixed_tag", dict(tag_id=1000), "fixed_tag.tag_id"),
    (WinchConfig, "w", dict(time_constant_s=1e-6), "w.time_constant_s"),
]


def _validate(config, where):
    # A fault's cable is checked against the robot's number of cables.
    if isinstance(config, FaultConfig):
        config.validate(where, num_cables=8)
    else:
        config.validate(where)


def _broken(make, change):
    good = make()
    if callable(change):
        return change(good)
    return dataclasses.replace(good, **change)


@pytest.mark.parametrize("make", sorted({c[0] for c in CASES}, key=str))
def test_a_good_config_passes(make):
    _validate(make(), "x")


@pytest.mark.parametrize(
    "make, where, change, field",
    CASES,
    ids=[c[3] + "-" + str(i) for i, c in enumerate(CASES)],
)
def test_a_bad_field_is_named(make, where, change, field):
    with pytest.raises(ConfigError) as info:
        _validate(_broken(make, change), where)
    message = str(info.value)
    assert message.startswith(f"{field}: "), message
    assert "\n" not in message


@pytest.mark.parametrize(
    "change, field",
    [
        (dict(integration_scheme="magic"), "simulator.integration_scheme"),
        (dict(accuracy=0.0), "simulator.accuracy"),
        (dict(max_step_size=NAN), "simulator.max_step_size"),
        (dict(target_realtime_rate=-1.0), "simulator.target_realtime_rate"),
        (dict(max_step_size=1e-9), "simulator.max_step_size"),
        (dict(accuracy=1e-14), "simulator.accuracy"),
        (dict(accuracy=2.0), "simulator.accuracy"),
    ],
)
def test_the_simulator_config(change, field):
    config = Scenario().simulator
    validate_simulator(config)
    for name, value in change.items():
        setattr(config, name, value)
    with pytest.raises(ConfigError, match=f"^{re.escape(field)}: "):
        validate_simulator(config, "simulator")


def _config_types(schema, seen=None) -> set:
    """Every dataclass of this package reachable from `schema`'s fields."""
    seen = set() if seen is None else seen
    for hint in typing.get_type_hints(schema).values():
        for t in (hint, *typing.get_args(hint)):
            for u in (t, *typing.get_args(t)):
                if (
                    dataclasses.is_dataclass(u)
                    and u.__module__.startswith("cdpr_drake")
                    and u not in seen
                ):
                    seen.add(u)
                    _config_types(u, seen)
    return seen


def test_every_config_validates_itself():
    """Each config in the scenario, tracking and robot schemas has a
    validate(where) and a case above: the one place for its bounds."""
    types = _config_types(TrackingScenario) | _config_types(RobotConfig)
    assert {TcaConfig, CameraConfig, FaultConfig, WinchConfig} <= types
    covered = {type(c[0]()) for c in CASES}
    for t in types:
        validate = getattr(t, "validate", None)
        assert validate is not None, t
        assert "where" in inspect.signature(validate).parameters, t
        # AdaptiveGain belongs to the control model, tested there.
        assert t in covered or t.__name__ == "AdaptiveGain", t


@pytest.mark.parametrize(
    "change, field",
    [
        (lambda s: s.tca.__setattr__("k_c", -1.0), "tca.k_c"),
        (lambda s: s.tda.__setattr__("deadband_N", -1.0), "tda.deadband_N"),
        (lambda s: s.camera.intrinsics.__setattr__("fx", 0.0), "camera.intrinsics.fx"),
        (lambda s: s.camera.X_WT.__setattr__("xyz", [0, 0, NAN]), "camera.X_WT.xyz[2]"),
        (lambda s: s.initial_pose.__setattr__("rxyz_deg", [0, 0]), "initial_pose"),
        (
            lambda s: s.desired_pose.__setattr__("xyz", [INF, 0, 0]),
            "desired_pose.xyz[0]",
        ),
        (
            lambda s: s.end.__setattr__("max_speed_m_per_s", -1.0),
            "end.max_speed_m_per_s",
        ),
        (
            lambda s: s.model_errors.__setattr__("cable_EA_scale", Gaussian(1.0, -1)),
            "model_errors.cable_EA_scale.stddev",
        ),
        (lambda s: s.faults.append(_fault(cable=12)), "faults[0].cable"),
        (lambda s: s.simulator.__setattr__("accuracy", -1.0), "simulator.accuracy"),
        (lambda s: s.__setattr__("tension_management", "both"), "tension_management"),
        (lambda s: s.__setattr__("pretension", "max"), "pretension"),
        (lambda s: s.__setattr__("seed", -1), "seed"),
        (lambda s: s.__setattr__("log_rate_hz", 0.0), "log_rate_hz"),
        (lambda s: s.__setattr__("log_rate_hz", 1e9), "log_rate_hz"),
        (lambda s: s.__setattr__("control_rate_hz", 1e6), "control_rate_hz"),
        (lambda s: s.__setattr__("settle_s", 1e9), "settle_s"),
        (lambda s: s.__setattr__("duration_s", 1e9), "duration_s"),
        (lambda s: s.__setattr__("experiment", "../E4"), "experiment"),
        (lambda s: s.__setattr__("experiment", "runs/E4"), "experiment"),
        (lambda s: s.__setattr__("experiment", ""), "experiment"),
        (
            lambda s: s.simulator.__setattr__("max_step_size", 1e-9),
            "simulator.max_step_size",
        ),
        (lambda s: s.camera.__setattr__("tag_id", 1000), "camera.tag_id"),
        # Across fields: the latency against the periods, τ_t against the
        # robot's maximum tension, the slack cables against its cables.
        (lambda s: s.__setattr__("latency_s", 0.05), "latency_s"),
        (lambda s: s.tca.__setattr__("tau_threshold_N", 75.0), "tca.tau_threshold_N"),
        (lambda s: s.__setattr__("slack_cables", [9]), "slack_cables"),
    ],
)
def test_scenario_validate_reaches_every_field(change, field):
    scenario = Scenario()
    scenario.validate()
    change(scenario)
    with pytest.raises(ConfigError, match=f"^{re.escape(field)}: "):
        scenario.validate()


@pytest.mark.parametrize(
    "change, field",
    [
        # Scenario's own checks, through super().validate().
        (lambda s: s.tca.__setattr__("k_c", -1.0), "tca.k_c"),
        (lambda s: s.track.__setattr__("speed_m_per_s", NAN), "track.speed_m_per_s"),
        (lambda s: s.fixed_tag.__setattr__("margin_px", -1.0), "fixed_tag.margin_px"),
        (lambda s: s.__setattr__("laps", 0), "laps"),
        (lambda s: s.__setattr__("chunk_rows", 0), "chunk_rows"),
        (lambda s: s.__setattr__("tension_limit_N", 0.0), "tension_limit_N"),
        (lambda s: s.__setattr__("stability_check_period_s", 0.0), "stability_check"),
        (lambda s: s.__setattr__("stability_check_period_s", 1e-6), "stability_check"),
        (lambda s: s.__setattr__("chunk_rows", 10**12), "chunk_rows"),
        (lambda s: s.__setattr__("experiment", "a\\b"), "experiment"),
        (
            lambda s: s.__setattr__("initial_estimate_error_m", [0, 0]),
            "initial_estimate",
        ),
        # Across fields: the two tags' ids.
        (
            lambda s: s.fixed_tag.__setattr__("tag_id", s.camera.tag_id),
            "fixed_tag.tag_id",
        ),
    ],
)
def test_tracking_validate_is_scenarios_plus_its_own(change, field):
    scenario = load_tracking_scenario("tracking", ["laps=1"])
    change(scenario)
    with pytest.raises(ConfigError, match=f"^{re.escape(field)}"):
        scenario.validate()


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["laps"], "--set: expected key=value"),
        (["track..shape=ellipse"], "--set: expected a dotted key"),
        (["track.shap=ellipse"], "scenario.track.shap: unknown key"),
        (
            ["track.speed_m_per_s=.nan"],
            "scenario.track.speed_m_per_s: expected a finite",
        ),
    ],
)
def test_tracking_overrides_are_read_as_the_scenarios(overrides, message):
    """One loader for both: the same --set rules and the same messages."""
    with pytest.raises(ConfigError, match=f"^{re.escape(message)}"):
        load_tracking_scenario("tracking", overrides)
