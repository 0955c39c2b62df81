"""The fast forms of the speed work against the straightforward ones they replace.

What feeds the closed loop (the Jacobian, θu, L_s⁻¹, exp([θu]×), se3_exp,
the camera's projection, the features) must give the same bits as before:
the loop amplifies a last-bit change in a command to µm within seconds (the
error-controlled integrator's step choices). The references below are the
code as it was, with np.cross, np.linalg.norm, np.eye, np.trace, np.clip.

Where both sides do the same arithmetic the test asks for the same bits.
Where one side calls BLAS or LAPACK and the other computes in scalars, the
rounding depends on the CPU kernel BLAS picks (np.linalg.norm of a 3-vector
is BLAS's dot product, which may fuse multiply and add), so the test asks
for a few ulps of the size of the terms, times the condition number where
a matrix is inverted.
"""

import math

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from scipy.spatial.transform import Rotation

from cdpr_drake.model import control, features, kinematics, stability
from cdpr_drake.model.camera import CameraConfig, project_tag_corners, tag_in_view
from cdpr_drake.systems.camera import GeometricCamera
from cdpr_drake.systems.plant import PURE_PYTHON_ENV
from cdpr_drake.systems.stability import StabilityMonitor

RNG = np.random.default_rng(6)
EPS = np.finfo(float).eps


def assert_within_ulps(actual, desired, scale, ulps=8):
    """|actual − desired| ≤ ulps ε scale for every entry: two forms of one
    formula that round differently, scale being the size of what an entry
    is made from."""
    np.testing.assert_allclose(actual, desired, rtol=0, atol=ulps * EPS * scale)


def pinv_condition(a) -> float:
    """σ_max / σ_min over the singular values that pinv keeps: how much an
    ulp of rounding in the SVD can grow in the pseudo-inverse."""
    s = np.linalg.svd(a, compute_uv=False)
    kept = s[s > 1e-15 * s[0]]
    return float(kept[0] / kept[-1])


def _rotations(n):
    """Random rotations, with small angles and angles near π among them."""
    for i in range(n):
        rv = RNG.normal(size=3)
        rv /= np.linalg.norm(rv)
        if i % 4 == 0:
            rv *= 10.0 ** RNG.uniform(-9, -2)
        elif i % 4 == 1:
            rv *= np.pi - 10.0 ** RNG.uniform(-8, -1)
        else:
            rv *= RNG.uniform(0, np.pi)
        yield Rotation.from_rotvec(rv).as_matrix()


def _poses(n, scale=0.3):
    for R in _rotations(n):
        yield RigidTransform(RotationMatrix(R), RNG.uniform(-scale, scale, 3))


# --- the references: the code as it was ---------------------------------------


def _jacobian_reference(robot, X_WP):
    R = X_WP.rotation().matrix()
    p_AB_W = X_WP.translation() + robot.p_PB @ R.T - robot.p_WA
    u_W = p_AB_W / np.linalg.norm(p_AB_W, axis=1)[:, None]
    u_P = u_W @ R
    return np.hstack([np.cross(robot.p_PB, u_P), u_P])


def _L_omega_reference(R):
    tu = features._theta_u_reference(np.asarray(R, dtype=float))
    th = np.linalg.norm(tu)
    if th < 1e-4:
        c = 1.0 / 12.0 + th**2 / 720.0
    else:
        c = (1.0 - 0.5 * th / np.tan(0.5 * th)) / th**2
    S = features.skew(tu)
    return np.eye(3) + 0.5 * S + c * (S @ S)


def _interaction_matrix_reference(R, x, y, Z):
    L = np.zeros((6, 6))
    L[0:3, 0:3] = R
    L[3] = [-1.0 / Z, 0.0, x / Z, x * y, -(1.0 + x * x), y]
    L[4] = [0.0, -1.0 / Z, y / Z, 1.0 + y * y, -x * y, -x]
    L[5, 3:6] = _L_omega_reference(R)[2]
    return L


def _interaction_matrix_inverse_reference(R, x, y, Z):
    L = _interaction_matrix_reference(R, x, y, Z)
    Rt = L[0:3, 0:3].T
    C_inv = np.linalg.inv(L[3:6, 3:6])
    L_inv = np.zeros((6, 6))
    L_inv[0:3, 0:3] = Rt
    L_inv[3:6, 0:3] = -C_inv @ L[3:6, 0:3] @ Rt
    L_inv[3:6, 3:6] = C_inv
    return L_inv


def _rotation_from_theta_u_reference(tu):
    tu = np.asarray(tu, dtype=float)
    th = math.sqrt(float(tu @ tu))
    S = features.skew(tu)
    if th < 1e-6:
        a, b = 1.0 - th * th / 6.0, 0.5 - th * th / 24.0
    else:
        a, b = math.sin(th) / th, (1.0 - math.cos(th)) / (th * th)
    return np.eye(3) + a * S + b * (S @ S)


def _se3_exp_reference(V, dt):
    wx, wy, wz = (float(c) * dt for c in V[0:3])
    rho = np.asarray(V[3:6], dtype=float) * dt
    th2 = wx * wx + wy * wy + wz * wz
    th = math.sqrt(th2)
    if th < 1e-6:
        b, c = 0.5 - th2 / 24.0, 1.0 / 6.0 - th2 / 120.0
        s_half = 0.5 - th2 / 48.0
    else:
        b = (1.0 - math.cos(th)) / th2
        c = (th - math.sin(th)) / (th2 * th)
        s_half = math.sin(0.5 * th) / th
    q = np.array([math.cos(0.5 * th), s_half * wx, s_half * wy, s_half * wz])
    phi = np.array([wx, wy, wz])
    phi_x_rho = np.cross(phi, rho)
    return q, rho + b * phi_x_rho + c * np.cross(phi, phi_x_rho)


# --- bit for bit: what feeds the loop -------------------------------------------


def test_cross_products_are_np_cross():
    a, b = RNG.normal(size=(2, 50, 3))
    np.testing.assert_array_equal(kinematics.cross_rows(a, b), np.cross(a, b))
    for i in range(50):
        np.testing.assert_array_equal(
            kinematics.cross3(a[i], b[i]), np.cross(a[i], b[i])
        )
    out = np.empty((50, 6))
    kinematics.cross_rows(a, b, out=out[:, 0:3])
    np.testing.assert_array_equal(out[:, 0:3], np.cross(a, b))


def test_jacobian_is_the_reference_bit_for_bit(robot):
    for X in _poses(300):
        np.testing.assert_array_equal(
            kinematics.jacobian(robot, X), _jacobian_reference(robot, X)
        )
        p_AB, d, u, _ = kinematics.cable_vectors(robot, X)
        np.testing.assert_array_equal(d, np.linalg.norm(p_AB, axis=1))


def test_wrench_matrix_and_gravity_wrench_use_np_cross_bits(robot):
    for X in _poses(50):
        _, _, u_W, p_PB_W = kinematics.cable_vectors(robot, X)
        ref = np.vstack([np.cross(p_PB_W, -u_W).T, -u_W.T])
        np.testing.assert_array_equal(kinematics.wrench_matrix(robot, X), ref)
        f = robot.mass * kinematics.GRAVITY_W
        p = X.rotation().matrix() @ robot.p_PScm
        np.testing.assert_array_equal(
            kinematics.gravity_wrench(robot, X), np.concatenate([np.cross(p, f), f])
        )


def test_theta_u_and_L_omega_are_the_reference_within_ulps():
    for R in _rotations(400):
        tu_ref = features._theta_u_reference(R)
        # |θu| by scalars against the reference's np.linalg.norm (BLAS's dot).
        assert_within_ulps(features.theta_u(R), tu_ref, np.linalg.norm(tu_ref))
        L_ref = _L_omega_reference(R)
        assert_within_ulps(features.L_omega(R), L_ref, np.abs(L_ref).max())
        tu = features.theta_u_from_rows(R.tolist())
        np.testing.assert_array_equal(
            features._L_omega_row3(tu), features._L_omega(tu)[2]
        )


def test_theta_u_of_a_degenerate_matrix_is_numpys():
    """Not a rotation: a division by zero gives numpy's values, no error
    (for a finite matrix Shepperd's divisor is at least 1/2)."""
    m = np.diag([-np.inf, -np.inf, -np.inf])  # w = 0
    with np.errstate(divide="ignore", invalid="ignore"):
        ref = features._theta_u_reference(m)
    np.testing.assert_array_equal(features.theta_u(m), ref)


def test_interaction_matrix_and_inverse_are_the_reference():
    for R in _rotations(300):
        x, y = RNG.uniform(-0.6, 0.6, 2)
        Z = RNG.uniform(0.1, 1.0)
        L = features.interaction_matrix(R, x, y, Z)
        L_ref = _interaction_matrix_reference(R, x, y, Z)
        np.testing.assert_array_equal(L[0:5], L_ref[0:5])
        # Row 6 is L_ω's, whose θ the reference takes from BLAS's dot product.
        assert_within_ulps(L[5], L_ref[5], np.abs(L_ref[5]).max())
        L_inv = features.interaction_matrix_inverse(R, x, y, Z)
        L_inv_ref = _interaction_matrix_inverse_reference(R, x, y, Z)
        np.testing.assert_array_equal(L_inv[0:3], L_inv_ref[0:3])
        # That row's ulps, through C⁻¹: times C's condition number.
        kappa = np.linalg.cond(L_ref[3:6, 3:6])
        assert_within_ulps(L_inv, L_inv_ref, kappa * np.abs(L_inv_ref).max())


def test_features_from_pose_is_the_reference():
    for X_CT, X_CdT in zip(_poses(200), _poses(200), strict=True):
        s, Z, tu = features.features_from_pose(X_CT, X_CdT)
        X_CdC = X_CdT @ X_CT.inverse()
        p_CT = X_CT.translation()
        tu_ref = features._theta_u_reference(X_CdC.rotation().matrix())
        s_ref = np.concatenate(
            [X_CdC.translation(), [p_CT[0] / p_CT[2], p_CT[1] / p_CT[2], tu_ref[2]]]
        )
        np.testing.assert_array_equal(s[0:5], s_ref[0:5])
        # θu: |q_v| by scalars against np.linalg.norm (BLAS's dot).
        theta = np.linalg.norm(tu_ref)
        assert_within_ulps(s[5], s_ref[5], theta)
        assert_within_ulps(tu, tu_ref, theta)
        assert Z == float(p_CT[2])


def test_rotation_from_theta_u_and_se3_exp_are_the_reference_bit_for_bit():
    for R in _rotations(200):
        tu = features.theta_u(R)
        np.testing.assert_array_equal(
            control.rotation_from_theta_u(tu), _rotation_from_theta_u_reference(tu)
        )
        V = RNG.normal(size=6) * 10.0 ** RNG.uniform(-7, 1)
        q, p = control.se3_exp(V, 0.04)
        q_ref, p_ref = _se3_exp_reference(V, 0.04)
        np.testing.assert_array_equal(q, q_ref)
        np.testing.assert_array_equal(p, p_ref)


def test_geometric_camera_is_tag_in_view_and_project_tag_corners(monkeypatch):
    """One projection in the camera's Python update, the same pixels and the
    same visibility as the two public functions (the camera's old update).
    The compiled core's frame is held to this one in
    tests/systems/test_control_core.py."""
    monkeypatch.setenv(PURE_PYTHON_ENV, "1")
    config = CameraConfig()
    camera = GeometricCamera(config)
    context = camera.CreateDefaultContext()
    noisy = GeometricCamera(CameraConfig(pixel_noise_std_px=0.5, seed=3))
    noisy_context = noisy.CreateDefaultContext()
    noisy_context.SetTime(0.4)  # frame k = 10
    K, k = config.K(), config.intrinsics
    X_WT, X_PC = config.X_WT_transform(), config.X_PC_transform()
    # Poses around the one that sees the tag at X_CdT, some out of view.
    X_WP_star = X_WT @ config.X_CdT_transform().inverse() @ X_PC.inverse()
    seen = 0
    for i in range(300):
        dX = RigidTransform(
            RollPitchYaw(*RNG.normal(0.0, 0.3, 3)), RNG.normal(0.0, 0.1, 3)
        )
        X_WP = X_WP_star @ dX
        camera.X_WP_input.FixValue(context, X_WP)
        state = context.get_mutable_state()
        context.SetDiscreteState(np.full(9, -7.0))
        camera._update(context, state)
        x = context.get_discrete_state_vector().CopyToVector()
        X_CT = camera.X_CT(X_WP)
        visible = tag_in_view(X_CT, K, k.width, k.height, config.tag_size_m)
        assert x[8] == (1.0 if visible else 0.0), i
        if visible:
            seen += 1
            uv, _ = project_tag_corners(X_CT, K, config.tag_size_m)
            np.testing.assert_array_equal(x[:8], uv.reshape(-1))
            noisy.X_WP_input.FixValue(noisy_context, X_WP)
            noisy._update(noisy_context, noisy_context.get_mutable_state())
            noise = np.random.default_rng([3, 10]).normal(0.0, 0.5, uv.shape)
            np.testing.assert_array_equal(
                noisy_context.get_discrete_state_vector().CopyToVector()[:8],
                (uv + noise).reshape(-1),
            )
        else:
            np.testing.assert_array_equal(x[:8], -7.0)  # held
    assert 50 < seen < 300


def test_tension_sensor_range_clip_is_np_clip():
    from cdpr_drake.systems.sensors import TensionSensors

    sensors = TensionSensors(8, 0.04, -25.0, 75.0, 0.24, 0.01, seed=3)
    context = sensors.CreateDefaultContext()
    tau = np.array([-100.0, -25.0, -24.9, 0.0, 74.99, 75.0, 80.0, np.nan])
    sensors.tension_true_input.FixValue(context, tau)
    state = context.get_discrete_state().Clone()
    sensors._sample(context, state)
    k = 0
    noise = np.random.default_rng(np.random.SeedSequence(3, spawn_key=(1, k))).normal(
        0.0, 0.01, 8
    )
    ref = np.clip(tau + sensors.bias + noise, -25.0, 75.0)
    np.testing.assert_array_equal(state.get_vector(0).CopyToVector(), ref)


# --- the StabilityMonitor's own forms: to ~1e-15 --------------------------------


def test_scalar_jacobian_matches_jacobian(robot):
    for X in _poses(200):
        np.testing.assert_allclose(
            kinematics.jacobian_scalar(robot, X),
            kinematics.jacobian(robot, X),
            rtol=0,
            atol=1e-14,
        )


def test_scalar_interaction_matrices_match_the_numpy_forms():
    for R in _rotations(300):
        x, y = RNG.uniform(-0.6, 0.6, 2)
        Z = RNG.uniform(0.1, 1.0)
        rows = R.tolist()
        tu = features.theta_u_from_rows(rows)
        np.testing.assert_allclose(
            features._L_omega_row3_scalar(*tu),
            features._L_omega(tu)[2],
            rtol=0,
            atol=1e-14,
        )
        np.testing.assert_allclose(
            features.interaction_matrix_scalar(rows, tu, x, y, Z),
            features.interaction_matrix(R, x, y, Z),
            rtol=0,
            atol=1e-14,
        )
        L_inv = features.interaction_matrix_inverse(R, x, y, Z)
        np.testing.assert_allclose(
            features.interaction_matrix_inverse_scalar(rows, tu, x, y, Z),
            L_inv,
            rtol=0,
            atol=1e-12 * np.abs(L_inv).max(),
        )


def test_scalar_rotation_from_theta_u_matches():
    for R in _rotations(200):
        tu = features.theta_u(R)
        # Scalars against BLAS's [θu]×²: ulps of the largest term,
        # 1 + |sin θ| + (1 − cos θ) ≤ 1 + θ + θ²/2.
        theta = np.linalg.norm(tu)
        assert_within_ulps(
            control.rotation_rows_from_theta_u(*tu.tolist()),
            control.rotation_from_theta_u(tu),
            1.0 + theta + 0.5 * theta * theta,
        )


def test_pinv_and_min_eig_match_numpy():
    for i in range(300):
        a = RNG.normal(size=(int(RNG.integers(1, 9)), 6))
        if i % 3 == 0:
            a[:, 5] = 2.0 * a[:, 4]  # rank-deficient
        ref = np.linalg.pinv(a)
        # Two LAPACK builds (scipy's and numpy's): ulps of the SVD, times κ.
        assert_within_ulps(
            stability.pinv(a), ref, pinv_condition(a) * np.abs(ref).max(), ulps=64
        )
        M = RNG.normal(size=(6, 6))
        assert stability.stability_min_eig(M) == pytest.approx(
            float(np.linalg.eigvalsh(0.5 * (M + M.T))[0]), abs=1e-13
        )
    assert stability.pinv(np.zeros((0, 6))).shape == (6, 0)
    np.testing.assert_array_equal(stability.pinv(np.zeros((8, 6))), np.zeros((6, 8)))
    with pytest.raises(np.linalg.LinAlgError):
        stability.pinv(np.full((8, 6), np.nan))
    with pytest.raises(np.linalg.LinAlgError):
        stability.stability_min_eig(np.full((6, 6), np.nan))


def test_stability_monitor_matches_the_straightforward_criterion(
    e4_scenario, e4_models
):
    """criterion() against eq. 10 from the public functions, as the monitor
    computed it before the speed work, on poses and estimates near the run's."""
    scenario, models = e4_scenario, e4_models
    monitor = StabilityMonitor(models, scenario)
    X_WT = scenario.camera.X_WT_transform()
    X_CdT = scenario.camera.X_CdT_transform()
    X_WP0 = scenario.initial_pose.to_rigid_transform()
    A_d = control.adjoint_matrix(models.true_X_PC)
    A_d_hat = control.adjoint_matrix(models.nominal_X_PC)
    tau_t = scenario.tca.tau_threshold_N
    for i in range(40):
        X_WP = X_WP0 @ RigidTransform(
            RollPitchYaw(*RNG.normal(0.0, 0.05, 3)), RNG.normal(0.0, 0.03, 3)
        )
        X_WP_hat = X_WP @ RigidTransform(
            RollPitchYaw(*RNG.normal(0.0, 0.01, 3)), RNG.normal(0.0, 0.005, 3)
        )
        # Measured features: those of a slightly different camera pose.
        X_CT_meas = (X_WP_hat @ models.nominal_X_PC).inverse() @ X_WT
        s, Z, tu = features.features_from_pose(X_CT_meas, X_CdT)
        tau_m = np.full(8, 5.0)
        tau_m[RNG.choice(8, size=i % 4, replace=False)] = 0.2  # 0-3 slack
        min_eig, n_taut = monitor.criterion(X_WP, X_WP_hat, s, Z, tu, tau_m)

        X_CT = models.true_X_PC.inverse() @ X_WP.inverse() @ X_WT
        s_true, Z_true, tu_true = features.features_from_pose(X_CT, X_CdT)
        L_s = features.interaction_matrix(
            control.rotation_from_theta_u(tu_true), s_true[3], s_true[4], Z_true
        )
        L_s_hat = features.interaction_matrix(
            control.rotation_from_theta_u(tu), s[3], s[4], Z
        )
        taut = tau_m >= tau_t
        swap = control.TWIST_SWAP
        A = kinematics.jacobian(models.true_robot, X_WP)[taut] @ swap
        A_hat = kinematics.jacobian(models.nominal_robot, X_WP_hat)[taut] @ swap
        Pi = (
            L_s
            @ np.linalg.inv(A_d)
            @ np.linalg.pinv(A)
            @ A_hat
            @ A_d_hat
            @ np.linalg.inv(L_s_hat)
        )
        ref = float(np.linalg.eigvalsh(0.5 * (Pi + Pi.T))[0])
        assert n_taut == int(taut.sum())
        # Scalar forms and scipy's LAPACK against numpy's: ulps of Π, times
        # κ(A), which A⁺ multiplies them by.
        kappa = pinv_condition(A)
        assert_within_ulps(min_eig, ref, kappa * np.linalg.norm(Pi, 2), ulps=64)
        assert_within_ulps(
            stability.stability_matrix(
                L_s,
                A_d,
                kinematics.jacobian(models.true_robot, X_WP),
                kinematics.jacobian(models.nominal_robot, X_WP_hat),
                A_d_hat,
                L_s_hat,
                taut,
            ),
            Pi,
            kappa * np.abs(Pi).max(),
            ulps=64,
        )
