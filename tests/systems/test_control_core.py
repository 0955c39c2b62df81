"""The controller's arithmetic in the compiled core (cable_core.c:
servo_2half, cable_velocity, pose_step, matvec, tca, sensor_sample,
box_outside, features_2half, project_tag) against the numpy reference each
replaces, function by function on random inputs and block by block on a
context, and the noise made ahead in blocks (systems/noise.py) against a
fresh draw per sample.

Without the extension the comparisons skip, except under CI=true."""

import os

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from cdpr_drake.model.camera import CameraConfig
from cdpr_drake.model.control import (
    quaternion_product,
    rotation_from_theta_u,
    rotation_rows_from_quaternion,
    se3_exp_scalar,
)
from cdpr_drake.model.features import drake_twist, interaction_matrix_inverse
from cdpr_drake.model.kinematics import jacobian
from cdpr_drake.model.robot import load_robot
from cdpr_drake.model.tca import tension_correction
from cdpr_drake.systems.camera import GeometricCamera
from cdpr_drake.systems.control import (
    Adjoint,
    CableJacobian,
    PoseEstimator,
    VisualServoLaw,
)
from cdpr_drake.systems.feature_extraction import FeatureExtraction
from cdpr_drake.systems.noise import MAX_BLOCK, NoiseBlocks
from cdpr_drake.systems.plant import PURE_PYTHON_ENV
from cdpr_drake.systems.room import RoomMonitor
from cdpr_drake.systems.sensors import TensionSensors
from cdpr_drake.systems.tca import TensionCorrection
from cdpr_drake.systems.tracking import TwoTagCamera

try:
    from cdpr_drake.systems import cable_core as core
except ImportError:
    core = None
    if os.environ.get("CI") == "true":
        raise

needs_core = pytest.mark.skipif(
    core is None or not hasattr(core, "servo_2half"),
    reason="cdpr_drake.systems.cable_core was not built",
)

ROBOTS = ["acrobot", "cogiro", "fully_constrained_cube"]


def _both_paths(monkeypatch, make) -> list:
    """[make() on the compiled path, make() on the numpy reference]: the
    core is chosen when a block is made."""
    made = []
    for pure in ("0", "1"):
        monkeypatch.setenv(PURE_PYTHON_ENV, pure)
        made.append(make())
    return made


def _rng(seed=0):
    return np.random.default_rng(seed)


def _pose(rng) -> RigidTransform:
    return RigidTransform(
        RollPitchYaw(rng.normal(size=3) * 0.4), rng.normal(size=3) * 0.5 + [0, 0, 1]
    )


def _reference_servo(s, s_star, Z, tu):
    L_inv = interaction_matrix_inverse(rotation_from_theta_u(tu), s[3], s[4], Z)
    return drake_twist(L_inv @ (s - s_star))


@needs_core
@pytest.mark.parametrize("scale", [1e-9, 1e-5, 1e-3, 0.3, 1.5, 3.1])
def test_servo_matches_the_numpy_law_at_every_angle(scale):
    # θ from below the series' switch (1e-6) up to near π, where θu's
    # Shepperd branch changes.
    rng = _rng(1)
    for _ in range(300):
        tu = rng.normal(size=3)
        tu *= scale / np.linalg.norm(tu)
        s, s_star = rng.normal(size=6) * 0.3, rng.normal(size=6) * 0.3
        Z = rng.uniform(0.2, 2.0)
        out = np.empty(6)
        e_norm = core.servo_2half(s, s_star, Z, tu, out)
        ref = _reference_servo(s, s_star, Z, tu)
        np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-13)
        assert e_norm == pytest.approx(np.linalg.norm(s - s_star), rel=1e-15)


@needs_core
def test_servo_gives_nan_where_the_reference_fails():
    out = np.empty(6)
    s = np.array([0.1, 0.0, 0.2, 0.05, -0.02, 0.1])
    core.servo_2half(s, np.zeros(6), 0.0, np.zeros(3), out)  # zero depth
    assert np.isnan(out).all()
    with pytest.raises(ValueError, match="s_star: expected 6 numbers, got 5"):
        core.servo_2half(s, np.zeros(5), 1.0, np.zeros(3), out)
    with pytest.raises(TypeError, match="out: expected a float64 array"):
        core.servo_2half(s, np.zeros(6), 1.0, np.zeros(3), np.zeros(6, np.float32))


def _law(monkeypatch, pure: bool, **kw) -> VisualServoLaw:
    monkeypatch.setenv(PURE_PYTHON_ENV, "1" if pure else "0")
    s_star = np.array([0.0, 0.0, 0.0, 0.01, -0.02, 0.0])
    return VisualServoLaw(0.04, 0.6, s_star, **kw)


@needs_core
def test_servo_law_block_agrees_with_its_reference_on_a_context(monkeypatch):
    compiled, reference = _law(monkeypatch, False), _law(monkeypatch, True)
    assert compiled._core_servo is not None and reference._core_servo is None
    rng = _rng(2)
    for _ in range(20):
        s = rng.normal(size=6) * 0.2
        Z, tu = rng.uniform(0.3, 1.5), rng.normal(size=3) * 0.5
        outputs = []
        for law in (compiled, reference):
            context = law.CreateDefaultContext()
            law.features_input.FixValue(context, s)
            law.depth_input.FixValue(context, [Z])
            law.theta_u_CdC_input.FixValue(context, tu)
            law.visible_input.FixValue(context, [1.0])
            state = law.EvalUniquePeriodicDiscreteUpdate(context)
            outputs.append(state.get_vector(0).CopyToVector())
        assert np.linalg.norm(outputs[0]) > 1e-3
        np.testing.assert_allclose(outputs[0], outputs[1], rtol=1e-12, atol=1e-14)
    # A zero depth: the compiled call gives NaN, so the block takes the
    # reference's path and gives what it gives (numpy's inf and NaN).
    with np.errstate(all="ignore"):
        a = compiled.camera_twist(s, np.float64(0.0), tu)
        b = reference.camera_twist(s, np.float64(0.0), tu)
    np.testing.assert_array_equal(a, b)


@needs_core
@pytest.mark.parametrize("name", ROBOTS)
def test_cable_velocity_matches_the_jacobian(name):
    robot = load_robot(name)
    rng = _rng(3)
    p_WA = np.ascontiguousarray(robot.p_WA)
    p_PB = np.ascontiguousarray(robot.p_PB)
    out = np.empty(robot.num_cables)
    for _ in range(200):
        X, V = _pose(rng), rng.normal(size=6)
        core.cable_velocity(p_WA, p_PB, X.GetAsMatrix34().T, V, out)
        np.testing.assert_allclose(out, jacobian(robot, X) @ V, atol=1e-13)
    with pytest.raises(ValueError, match="out: expected"):
        core.cable_velocity(p_WA, p_PB, X.GetAsMatrix34().T, V, np.empty(3))


@needs_core
def test_cable_jacobian_block_agrees_with_its_reference(monkeypatch):
    robot = load_robot("cogiro")
    blocks = _both_paths(monkeypatch, lambda: CableJacobian(robot))
    rng = _rng(4)
    X, V = _pose(rng), rng.normal(size=6)
    values = []
    for block in blocks:
        context = block.CreateDefaultContext()
        block.V_P_P_input.FixValue(context, V)
        block.X_WP_hat_input.FixValue(context, X)
        values.append(block.cable_velocity_output.Eval(context))
    np.testing.assert_allclose(values[0], values[1], atol=1e-13)


def _pose_step_reference(q, p, V, T):
    dq, dp = se3_exp_scalar(V, T)
    q_new = np.array(quaternion_product(q.tolist(), dq))
    q_new /= np.sqrt(q_new @ q_new)
    R = np.array(rotation_rows_from_quaternion(q.tolist()))
    return np.concatenate([q_new, p + R @ np.array(dp)])


@needs_core
@pytest.mark.parametrize("scale", [0.0, 1e-8, 1e-4, 0.5, 5.0])
def test_pose_step_matches_the_reference(scale):
    rng = _rng(5)
    out = np.empty(7)
    for _ in range(200):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        p, V = rng.normal(size=3), rng.normal(size=6) * scale
        core.pose_step(q, p, V, 0.04, out)
        np.testing.assert_allclose(out, _pose_step_reference(q, p, V, 0.04), atol=1e-15)
        assert np.linalg.norm(out[:4]) == pytest.approx(1.0, abs=1e-15)


@needs_core
def test_pose_estimator_block_agrees_with_its_reference(monkeypatch):
    X0 = RigidTransform(RollPitchYaw(0.1, -0.2, 0.3), [0.2, -0.1, 1.0])
    V = np.array([0.1, -0.05, 0.2, 0.03, 0.02, -0.04])
    poses = []
    for estimator in _both_paths(monkeypatch, lambda: PoseEstimator(0.04, X0)):
        context = estimator.CreateDefaultContext()
        estimator.V_P_P_input.FixValue(context, V)
        for _ in range(25):  # one second at 25 Hz
            context.SetDiscreteState(
                estimator.EvalUniquePeriodicDiscreteUpdate(context)
            )
        poses.append(estimator.X_WP_hat_output.Eval(context).GetAsMatrix34())
    assert np.abs(poses[0] - X0.GetAsMatrix34()).max() > 0.01  # it moved
    np.testing.assert_allclose(poses[0], poses[1], atol=1e-14)


@needs_core
def test_matvec_and_the_adjoint_block(monkeypatch):
    rng = _rng(6)
    A, x, out = rng.normal(size=(6, 6)), rng.normal(size=6), np.empty(6)
    core.matvec(A, x, out)
    np.testing.assert_allclose(out, A @ x, atol=1e-14)
    with pytest.raises(ValueError, match="A: expected 36 numbers"):
        core.matvec(A[:5], x, out)
    X_PC = RigidTransform(RotationMatrix.MakeXRotation(np.pi), [0.0, 0.05, -0.02])
    values = []
    for adjoint in _both_paths(monkeypatch, lambda: Adjoint(X_PC)):
        context = adjoint.CreateDefaultContext()
        adjoint.V_C_C_input.FixValue(context, x)
        values.append(adjoint.V_P_P_output.Eval(context))
    np.testing.assert_allclose(values[0], values[1], atol=1e-14)


@needs_core
def test_tca_is_the_reference_bit_for_bit():
    tau = np.array([3.0, 0.5, -2.0, 1.0, np.nan, -np.inf, np.inf, 0.999999])
    out = np.empty(8)
    core.tca(tau, 1.0, 0.04, out)
    np.testing.assert_array_equal(out, tension_correction(tau, 1.0, 0.04))
    rng = _rng(7)
    for _ in range(100):
        tau = rng.normal(size=8) * 3.0
        core.tca(tau, 1.0, 0.04, out)
        np.testing.assert_array_equal(out, tension_correction(tau, 1.0, 0.04))


@needs_core
def test_tca_block_agrees_with_its_reference(monkeypatch):
    tau = np.array([3.0, 0.5, -2.0, 1.0, np.nan, 20.0, 0.2, 0.9])
    values = []
    for tca in _both_paths(monkeypatch, lambda: TensionCorrection(0.04, 8, 1.0, 0.04)):
        context = tca.CreateDefaultContext()
        tca.tension_measured_input.FixValue(context, tau)
        state = tca.EvalUniquePeriodicDiscreteUpdate(context)
        values.append(state.get_vector(0).CopyToVector())
    np.testing.assert_array_equal(values[0], values[1])
    assert values[0][1] == pytest.approx(-0.04 * 0.5)


@needs_core
@pytest.mark.parametrize("ideal", [False, True])
def test_sensor_samples_are_the_reference_bit_for_bit(monkeypatch, ideal):
    tau = np.array([3.0, 0.5, -30.0, 1.0, np.nan, 80.0, 0.2, 74.99])
    samples = []
    for sensors in _both_paths(
        monkeypatch,
        lambda: TensionSensors(8, 0.04, -25.0, 75.0, 0.24, 0.01, 3, ideal=ideal),
    ):
        context = sensors.CreateDefaultContext()
        sensors.tension_true_input.FixValue(context, tau)
        row = []
        for _ in range(10):
            context.SetDiscreteState(sensors.EvalUniquePeriodicDiscreteUpdate(context))
            row.append(sensors.tension_measured_output.Eval(context).copy())
        samples.append(np.array(row))
    np.testing.assert_array_equal(samples[0], samples[1])
    assert np.isnan(samples[0][:, 4]).all()
    assert (samples[0][:, 2] == -25.0).all() and (samples[0][:, 5] == 75.0).all()
    # Fresh noise each sample (none when ideal), on top of the bias.
    assert (np.ptp(samples[0][:, 0]) > 0.0) != ideal


def test_noise_blocks_give_each_sample_its_own_draw_in_any_order():
    calls = []

    def draw(k):
        calls.append(k)
        return np.random.default_rng([11, k]).normal(size=3)

    noise = NoiseBlocks(draw)
    order = [0, 1, 2, 3, 4, 5, 17, 16, 200, 3, 64, 63, 0]
    for k in order:
        np.testing.assert_array_equal(
            noise(k), np.random.default_rng([11, k]).normal(size=3)
        )
    # Ahead by blocks, but no block longer than MAX_BLOCK, and a sample in
    # the current block is not drawn again.
    assert len(calls) < len(order) * MAX_BLOCK
    first = calls[:4]
    assert first == [0, 1, 2, 3]


def test_sensors_replay_their_noise_from_a_cloned_context():
    sensors = TensionSensors(8, 0.04, -25.0, 75.0, 0.24, 0.01, 5)
    context = sensors.CreateDefaultContext()
    sensors.tension_true_input.FixValue(context, np.full(8, 10.0))
    for _ in range(70):  # past the first blocks
        context.SetDiscreteState(sensors.EvalUniquePeriodicDiscreteUpdate(context))
    clone = context.Clone()
    a = sensors.EvalUniquePeriodicDiscreteUpdate(clone).Clone()
    # The noise of sample 3, out of order, is still its own draw.
    fresh = np.random.default_rng(np.random.SeedSequence(5, spawn_key=(1, 3))).normal(
        0.0, 0.01, 8
    )
    np.testing.assert_array_equal(sensors.noise(3), fresh)
    clone.SetDiscreteState(clone.get_discrete_state().Clone())  # drop the cache
    b = sensors.EvalUniquePeriodicDiscreteUpdate(clone)
    np.testing.assert_array_equal(a.get_vector(0).value(), b.get_vector(0).value())
    # Sample 70 is its seed's draw on top of the bias.
    fresh = np.random.default_rng(np.random.SeedSequence(5, spawn_key=(1, 70))).normal(
        0.0, 0.01, 8
    )
    np.testing.assert_array_equal(
        a.get_vector(0).value(), (np.full(8, 10.0) + sensors.bias) + fresh
    )


@needs_core
def test_box_outside_is_the_numpy_test(monkeypatch):
    robot = load_robot("acrobot")
    monitors = _both_paths(
        monkeypatch, lambda: RoomMonitor(robot, 0.04, interference=False)
    )
    assert monitors[0]._core_outside is not None
    assert monitors[1]._core_outside is None
    room = monitors[0].room
    lo = np.array([*room.frame_min_W, room.floor_z_m])
    hi = np.asarray(room.frame_max_W)
    rng = _rng(8)
    seen = set()
    for _ in range(500):
        # Poses across the frame's walls and the floor, so both answers come.
        X = RigidTransform(
            RollPitchYaw(rng.normal(size=3) * 0.5),
            lo + (hi - lo) * rng.uniform(-0.1, 1.1, 3),
        )
        a, b = (m._out(X) for m in monitors)
        assert a == b
        seen.add(a)
    assert seen == {True, False}


def _e4_trajectory(duration: float):
    from cdpr_drake.model.scenario import load_scenario
    from cdpr_drake.simulation.closed_loop import setup_run
    from cdpr_drake.simulation.harness import simulate_to_outcome

    scenario = load_scenario(
        "E4", ["camera.mode=geometric", "record=false", f"duration_s={duration}"]
    )
    setup, handles = setup_run(scenario)
    outcome, _ = simulate_to_outcome(setup)
    root = setup.simulator.get_context()
    x = handles.plant.GetMyContextFromRoot(root).get_continuous_state_vector()
    return outcome, x.CopyToVector()


@needs_core
def test_closed_loop_with_the_compiled_controller_stays_on_the_reference(monkeypatch):
    # E4's first 2 s, slack and TCA included: the compiled controller's
    # rounding moves the integrator's steps, not the motion.
    monkeypatch.setenv(PURE_PYTHON_ENV, "0")
    outcome, x = _e4_trajectory(2.0)
    monkeypatch.setenv(PURE_PYTHON_ENV, "1")
    outcome_py, x_py = _e4_trajectory(2.0)
    assert outcome.status == outcome_py.status == "ok"
    assert np.linalg.norm(x[4:7] - x_py[4:7]) < 1e-5  # m
    assert np.abs(x[0:4] - x_py[0:4]).max() < 1e-5


@needs_core
def test_features_match_the_reference_state_vector():
    config = CameraConfig()
    extraction = FeatureExtraction(config)
    assert extraction._core_features is not None
    rng = _rng(9)
    out = np.empty(25)
    X_CdT = extraction.X_CdT
    for _ in range(300):
        # Poses of the tag in front of the camera, up to 80° from the goal's.
        X_CT = RigidTransform(
            RollPitchYaw(rng.normal(size=3) * 0.5).ToRotationMatrix()
            @ X_CdT.rotation(),
            X_CdT.translation() + rng.normal(size=3) * [0.1, 0.1, 0.05],
        )
        R = np.ascontiguousarray(X_CT.rotation().matrix())
        assert core.features_2half(R, X_CT.translation(), extraction._X_CdT_packed, out)
        np.testing.assert_allclose(
            out, extraction._state_vector(X_CT, 1.0), rtol=1e-12, atol=1e-13
        )
    # Not a rotation (θu's divisor is zero): the reference's turn.
    assert not core.features_2half(
        np.full(9, np.nan), X_CdT.translation(), extraction._X_CdT_packed, out
    )


@needs_core
def test_compiled_camera_sees_what_the_python_camera_sees(monkeypatch):
    config = CameraConfig(pixel_noise_std_px=0.3, seed=2)
    cameras = _both_paths(monkeypatch, lambda: GeometricCamera(config))
    assert cameras[0]._core_project is not None
    assert cameras[1]._core_project is None
    X_WP0 = RigidTransform([0.0, 0.0, 1.0])
    rng = _rng(10)
    seen = set()
    for _ in range(300):
        X_WP = RigidTransform(
            RollPitchYaw(rng.normal(size=3) * 0.3), rng.normal(size=3) * [0.6, 0.6, 0.3]
        )
        X_WP = X_WP0 @ X_WP
        frames = []
        for camera in cameras:
            context = camera.CreateDefaultContext()
            camera.X_WP_input.FixValue(context, X_WP)
            camera.ExecuteInitializationEvents(context)
            frames.append(context.get_discrete_state(0).CopyToVector())
        assert frames[0][8] == frames[1][8]
        np.testing.assert_allclose(frames[0], frames[1], rtol=0, atol=1e-9)
        seen.add(frames[0][8])
    assert seen == {0.0, 1.0}


@needs_core
@pytest.mark.parametrize("margin", [0.0, 40.0])
def test_compiled_two_tag_camera_sees_what_its_python_path_sees(monkeypatch, margin):
    config = CameraConfig(pixel_noise_std_px=0.4, seed=5)
    X_WT2 = config.X_WT_transform() @ RigidTransform([0.3, 0.0, 0.0])
    cameras = _both_paths(monkeypatch, lambda: TwoTagCamera(config, X_WT2, margin))
    assert cameras[0]._core_project is not None
    assert cameras[1]._core_project is None
    rng = _rng(12)
    seen = set()
    for i in range(200):
        X_WP = RigidTransform(
            RollPitchYaw(rng.normal(size=3) * 0.3),
            rng.normal(size=3) * [0.6, 0.6, 0.3] + [0.0, 0.0, 1.0],
        )
        X_WT = config.X_WT_transform() @ RigidTransform(rng.normal(size=3) * 0.2)
        frames = []
        for camera in cameras:
            context = camera.CreateDefaultContext()
            context.SetTime(0.04 * i)
            camera.X_WP_input.FixValue(context, X_WP)
            camera.X_WT_input.FixValue(context, X_WT)
            camera.ExecuteInitializationEvents(context)
            frames.append(context.get_discrete_state(0).CopyToVector())
        assert frames[0][8] == frames[1][8] and frames[0][17] == frames[1][17], i
        np.testing.assert_allclose(frames[0], frames[1], rtol=0, atol=1e-9)
        seen.add((frames[0][8], frames[0][17]))
    assert {s[0] for s in seen} == {0.0, 1.0} and {s[1] for s in seen} == {0.0, 1.0}
