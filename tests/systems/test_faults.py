"""Injected faults (cdpr_drake.systems.faults): each fault alone, then each
one in the closed loop of E4, checking that the run completes (or fails with
the right reason), that the logs are finite where they should be, that the
controller reacts as it should and that nothing logged before the fault is
lost."""

import math
import re

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.faults import FaultConfig, validate_faults
from cdpr_drake.model.scenario import load_scenario
from cdpr_drake.simulation.closed_loop import run, simulate
from cdpr_drake.simulation.run_dir import RUN_SIGNALS, read_run
from cdpr_drake.systems.faults import (
    CableBreak,
    CameraFaults,
    SensorFaults,
    WinchFaults,
)

DURATION = 2.0
# Signals that are finite in every run, whatever the fault (NaN sensor
# readings are logged as read, so tension_measured is checked separately).
FINITE = [
    k
    for k in RUN_SIGNALS
    if k not in ("t", "tension_measured", "target_visible", "n_taut")
]


def _scenario(*faults, duration=DURATION):
    return load_scenario(
        "E4",
        [f"duration_s={duration}", "record=false", f"faults=[{', '.join(faults)}]"],
    )


def _simulate(*faults, duration=DURATION):
    return simulate(_scenario(*faults, duration=duration))


@pytest.fixture(scope="module")
def nominal():
    return simulate(_scenario())


def _assert_finite(signals, also=()):
    for key in [*FINITE, *also]:
        assert np.all(np.isfinite(signals[key])), key


def _assert_same_before(signals, nominal_signals, t_fault):
    """Every signal logged before the fault is the fault-free run's, bit for
    bit: inserting a fault changes nothing before it."""
    before = nominal_signals["t"] < t_fault - 1e-9
    n = int(before.sum())
    assert n > 0
    for key, value in nominal_signals.items():
        if key == "features_desired":
            continue
        np.testing.assert_array_equal(signals[key][:n], value[:n], err_msg=key)


# --- the systems alone ------------------------------------------------------------


def test_cable_break_alone_makes_the_length_infinite_from_its_time():
    faults = [FaultConfig(kind="cable_break", cable=2, t_start=0.3)]
    system = CableBreak(3, faults)
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    system.cable_length_input.FixValue(context, [1.0, 2.0, 3.0])
    simulator.Initialize()
    np.testing.assert_array_equal(system.cable_length_output.Eval(context), [1, 2, 3])
    simulator.AdvanceTo(0.3 + 1e-9)  # the switch at 0.3 is the next step's
    np.testing.assert_array_equal(
        system.cable_length_output.Eval(context), [1.0, math.inf, 3.0]
    )


def test_sensor_faults_alone():
    faults = [
        FaultConfig(kind="sensor_nan", cable=1, t_start=0.1, t_end=0.2),
        FaultConfig(kind="sensor_stuck", cable=2, t_start=0.1, value=-3.0),
        FaultConfig(kind="sensor_dropout", cable=3, t_start=0.1, t_end=0.3),
    ]
    system = SensorFaults(3, faults)
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    out = system.tension_measured_output
    system.tension_measured_input.FixValue(context, [1.0, 2.0, 3.0])
    simulator.Initialize()
    np.testing.assert_array_equal(out.Eval(context), [1.0, 2.0, 3.0])
    simulator.AdvanceTo(0.1 + 1e-9)  # past the switch at 0.1
    system.tension_measured_input.FixValue(context, [4.0, 5.0, 6.0])
    np.testing.assert_array_equal(out.Eval(context), [np.nan, -3.0, 3.0])
    simulator.AdvanceTo(0.25)  # NaN over; the dropout still holds 3
    np.testing.assert_array_equal(out.Eval(context), [4.0, -3.0, 3.0])
    simulator.AdvanceTo(0.3 + 1e-9)  # the sensor is back
    np.testing.assert_array_equal(out.Eval(context), [4.0, -3.0, 6.0])


def test_winch_faults_alone():
    faults = [
        FaultConfig(kind="winch_stall", cable=1, t_start=0.0, t_end=0.5),
        FaultConfig(kind="winch_saturation", cable=2, max_velocity_m_per_s=0.01),
    ]
    system = WinchFaults(3, faults)
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    system.cable_velocity_command_input.FixValue(context, [0.1, -0.1, 0.1])
    simulator.Initialize()
    out = system.cable_velocity_command_output
    np.testing.assert_allclose(out.Eval(context), [0.0, -0.01, 0.1])
    simulator.AdvanceTo(0.5 + 1e-9)
    np.testing.assert_allclose(out.Eval(context), [0.1, -0.01, 0.1])


def test_camera_faults_alone_are_a_function_of_the_frame():
    faults = [
        FaultConfig(kind="camera_frame_drop", rate=0.25, seed=3),
        FaultConfig(kind="tag_occlusion", t_start=0.4, t_end=0.6),
    ]
    system = CameraFaults(0.04, faults, seed=0)
    lost = [system.frame_lost(k) for k in range(400)]
    assert lost == [system.frame_lost(k) for k in range(400)]  # reproducible
    assert all(lost[10:15])  # frames at 0.40 ... 0.56 s are occluded
    assert not lost[15] or np.random.default_rng([3, 15]).random() < 0.25
    assert 0.15 < np.mean(lost[20:]) < 0.35
    context = system.CreateDefaultContext()
    system.corners_input.FixValue(context, np.arange(8.0))
    system.visible_input.FixValue(context, [1.0])
    context.SetTime(0.4 + 0.001)
    assert system.visible_output.Eval(context)[0] == 0.0
    np.testing.assert_array_equal(system.corners_output.Eval(context), np.arange(8))


@pytest.mark.parametrize(
    "fault, needle",
    [
        (FaultConfig(kind="meteor"), "faults[0].kind: expected one of"),
        (FaultConfig(kind="cable_break"), "faults[0].cable: required"),
        (FaultConfig(kind="cable_break", cable=9), "faults[0].cable: expected"),
        (FaultConfig(kind="cable_break", cable=1, t_end=2.0), "t_end: not used"),
        (FaultConfig(kind="sensor_stuck", cable=1), "value: required"),
        (FaultConfig(kind="tag_occlusion", t_start=1.0, t_end=0.5), "t_end"),
        (FaultConfig(kind="camera_frame_drop", rate=1.5), "rate: expected"),
        (FaultConfig(kind="winch_saturation", cable=1), "max_velocity_m_per_s"),
    ],
)
def test_bad_faults_are_refused_naming_the_field(fault, needle):
    with pytest.raises(ConfigError) as info:
        validate_faults([fault], 8)
    assert needle in str(info.value)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda f: CableBreak(8, f), "faults[1].cable"),
        (lambda f: SensorFaults(8, f), "faults[1].cable"),
        (lambda f: WinchFaults(8, f), "faults[1].cable"),
        (lambda f: CableBreak(0, []), "num_cables"),
        (lambda f: CameraFaults(0.0, [], seed=0), "period"),
        (lambda f: CameraFaults(0.04, [], seed=-1), "seed"),
        (
            lambda f: CameraFaults(0.04, [*f, FaultConfig(kind="x")], 0),
            "faults[2].kind",
        ),
    ],
)
def test_fault_systems_refuse_bad_faults_without_a_scenario(make, field):
    """Each fault system checks the list it is given (the scenario's check,
    for a system used alone), whatever kinds it keeps."""
    faults = [
        FaultConfig(kind="tag_occlusion", t_start=0.5),
        FaultConfig(kind="cable_break", cable=9, t_start=1.0),
    ]
    with pytest.raises(ConfigError, match=f"^{re.escape(field)}: "):
        make(faults)


def test_a_scenario_without_faults_has_no_fault_systems(nominal):
    _, _, h = nominal
    assert h.faults == {}


# --- in the closed loop -------------------------------------------------------


def test_cable_break(nominal):
    signals, outcome, h = _simulate("{kind: cable_break, cable: 3, t_start: 1.0}")
    assert outcome["status"] == "ok", outcome["failure"]
    assert set(h.faults) == {"cable"}
    t = signals["t"]
    assert t[-1] == pytest.approx(DURATION)
    _assert_finite(signals, ["tension_measured"])
    # A log at t shows the values before the updates at t (Drake publishes
    # at the end of a step), so the break shows from the log after 1.0 s.
    assert np.all(signals["tension_true"][t > 1.0, 2] == 0.0)
    assert np.all(signals["tension_true"][t <= 1.0, 2] > 0.0)
    _assert_same_before(signals, nominal[0], 1.0)


def test_breaking_four_cables_fails_the_run_as_unstable(tmp_path, nominal):
    faults = [f"{{kind: cable_break, cable: {c}, t_start: 1.0}}" for c in (5, 6, 7, 8)]
    run_dir = run(_scenario(*faults), tmp_path / "run")
    meta, signals = read_run(run_dir.path)
    assert meta["status"] == "failed"
    assert "unstable" in meta["failure"] and "m/s" in meta["failure"]
    # Logged up to the failure, and finite up to there.
    assert 1.0 < meta["sim_time_s"] < DURATION
    assert signals["t"][-1] == pytest.approx(meta["sim_time_s"], abs=0.04)
    _assert_finite(signals, ["tension_measured"])
    _assert_same_before(signals, nominal[0], 1.0)


def test_sensor_nan_is_logged_as_nan_and_ignored_by_tca(nominal):
    signals, outcome, _ = _simulate(
        "{kind: sensor_nan, cable: 1, t_start: 0.5, t_end: 1.5}"
    )
    assert outcome["status"] == "ok", outcome["failure"]
    t, tau = signals["t"], signals["tension_measured"]
    during = (t >= 0.5) & (t < 1.5)
    assert np.all(np.isnan(tau[during, 0]))
    assert np.all(np.isfinite(tau[~during, 0]))
    assert np.all(np.isfinite(tau[:, 1:]))
    # TCA ignores the NaN: no correction on C1 while it lasts (one TCA
    # period after its start, when the TCA has read it).
    assert np.all(signals["cable_velocity_tca"][during & (t >= 0.54), 0] == 0.0)
    _assert_finite(signals)
    _assert_same_before(signals, nominal[0], 0.5)


def test_sensor_stuck_at_zero_makes_tca_pull(nominal):
    scenario = _scenario("{kind: sensor_stuck, cable: 1, value: 0.0, t_start: 0.5}")
    signals, outcome, _ = simulate(scenario)
    assert outcome["status"] == "ok", outcome["failure"]
    t = signals["t"]
    assert np.all(signals["tension_measured"][t >= 0.5, 0] == 0.0)
    # Eq. 11 with τ_m = 0: δl̇ = −k_c τ_t, from the TCA update after 0.5 s.
    k_c, tau_t = scenario.tca.k_c, scenario.tca.tau_threshold_N
    np.testing.assert_allclose(
        signals["cable_velocity_tca"][t >= 0.56, 0], -k_c * tau_t, rtol=1e-12
    )
    _assert_finite(signals, ["tension_measured"])
    _assert_same_before(signals, nominal[0], 0.5)


def test_sensor_dropout_holds_the_last_reading(nominal):
    signals, outcome, _ = _simulate(
        "{kind: sensor_dropout, cable: 3, t_start: 0.5, t_end: 1.5}"
    )
    assert outcome["status"] == "ok", outcome["failure"]
    t, tau = signals["t"], signals["tension_measured"][:, 2]
    during = (t >= 0.5) & (t < 1.5)
    # The last reading before 0.5 s is the sample of 0.48 s, which the
    # fault-free run logs at 0.52 s (a log shows the values before the
    # updates of its instant).
    last = nominal[0]["tension_measured"][np.flatnonzero(t > 0.5)[0], 2]
    assert np.all(tau[during] == last)
    assert len(np.unique(tau[t >= 1.5])) > 1  # back to live readings
    _assert_finite(signals, ["tension_measured"])
    _assert_same_before(signals, nominal[0], 0.5)


def test_tag_occlusion_stops_the_winches_and_the_servo_resumes(nominal):
    signals, outcome, _ = _simulate("{kind: tag_occlusion, t_start: 1.0, t_end: 1.4}")
    assert outcome["status"] == "ok", outcome["failure"]
    t, visible = signals["t"], signals["target_visible"]
    lost = ~visible
    # The log at k T shows the frame of (k − 1) T: frames 1.00 ... 1.36 s.
    np.testing.assert_array_equal(
        np.flatnonzero(lost), np.flatnonzero((t > 1.0 + 1e-9) & (t < 1.4 + 0.04 - 1e-9))
    )
    # VS commands nothing while the target is lost (eq. 2 is not applied).
    assert np.all(signals["cable_velocity_vs"][lost] == 0.0)
    after = t > 1.5
    assert np.all(visible[after])
    assert np.all(np.linalg.norm(signals["cable_velocity_vs"][after], axis=1) > 0)
    _assert_finite(signals, ["tension_measured"])
    _assert_same_before(signals, nominal[0], 1.0)


def test_camera_frame_drops(nominal):
    signals, outcome, h = _simulate("{kind: camera_frame_drop, rate: 0.3, seed: 5}")
    assert outcome["status"] == "ok", outcome["failure"]
    visible = signals["target_visible"]
    camera = h.faults["camera"]
    # The log at k T shows frame k − 1 (see the previous test).
    expect = [not camera.frame_lost(k - 1) for k in range(1, len(visible))]
    np.testing.assert_array_equal(visible[1:], expect)
    assert 0.15 < 1 - np.mean(visible) < 0.45
    assert np.all(signals["cable_velocity_vs"][~visible] == 0.0)
    _assert_finite(signals, ["tension_measured"])


def test_winch_stall(nominal):
    signals, outcome, _ = _simulate(
        "{kind: winch_stall, cable: 1, t_start: 0.2, t_end: 1.2}"
    )
    assert outcome["status"] == "ok", outcome["failure"]
    t = signals["t"]
    # The winch velocity loop (T = 0.1 s) brings it to rest exponentially.
    stalled = (t >= 0.7) & (t < 1.2)
    assert np.all(np.abs(signals["cable_velocity"][stalled, 0]) < 1e-3)
    length = signals["cable_length"][stalled, 0]
    assert np.ptp(length) < 1e-3
    assert np.any(np.abs(signals["cable_velocity"][t > 1.4, 0]) > 1e-3)  # turns again
    _assert_finite(signals, ["tension_measured"])
    _assert_same_before(signals, nominal[0], 0.2)


def test_winch_saturation():
    signals, outcome, _ = _simulate(
        "{kind: winch_saturation, cable: 3, max_velocity_m_per_s: 0.005}"
    )
    assert outcome["status"] in ("ok", "failed")
    if outcome["status"] == "failed":
        assert outcome["failure"]
    assert np.all(np.abs(signals["cable_velocity"][:, 2]) <= 0.005 + 1e-12)
    assert np.any(
        np.abs(signals["cable_velocity_vs"][:, 2]) > 0.005
    )  # it asked for more
    _assert_finite(signals, ["tension_measured"])


# --- determinism ----------------------------------------------------------------


def test_same_seed_same_signals_bit_for_bit_and_another_seed_differs():
    """Model errors, sensor bias and noise, and frame drops all come from the
    seed: the same seed gives the same signals, bit for bit."""
    fault = "{kind: camera_frame_drop, rate: 0.2}"  # seed: the scenario's

    def signals(seed):
        scenario = _scenario(fault, duration=1.0)
        scenario.seed = seed
        return simulate(scenario)[0]

    a, b, c = signals(3), signals(3), signals(4)
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
        assert a[key].tobytes() == b[key].tobytes(), key
    assert not np.array_equal(a["tension_measured"], c["tension_measured"])
    assert not np.array_equal(a["target_visible"], c["target_visible"])
