"""The stability criterion of a closed-loop run, recomputed offline from its
run directory (meta.json + signals.npz) as the paper computed its stability
analysis (Sec. IV-C): nothing here reruns the simulation.

`stability_offline` is Π of eq. 10 with the slack rows removed
(docs/notes.md, section 3) in two variants: "monitor", the online
StabilityMonitor recomputed from the logs (the one in a run's metrics.json,
cdpr_drake.simulation.metrics), and "paper", the quantities Sec. IV-C lists.
It also reads logs older than the logged depth and θu, which it recovers
from the feature vector (`measured_depth_theta_u`).

The metrics of metrics.json themselves are the library's
(cdpr_drake.simulation.metrics), so that a run can write them.
"""

import numpy as np
from pydrake.math import RigidTransform

from cdpr_drake.model.control import adjoint_matrix, rotation_from_theta_u
from cdpr_drake.model.features import features_from_pose, interaction_matrix, theta_u
from cdpr_drake.model.kinematics import jacobian
from cdpr_drake.model.stability import stability_matrix, stability_min_eig, taut_cables
from cdpr_drake.simulation.metrics import (
    camera_mounts,
    pose_from_meta,
    poses,
    robot_from_meta,
    stability_from_logs,
)


def measured_depth_theta_u(s, X_CdT: RigidTransform, R_CdC_near) -> tuple:
    """(Z, θu(R_CdC)) of a measured feature vector s = [p_CdC, x, y, θu_z].

    FeatureExtraction feeds the monitor Z and the full θu, which the logs do
    not hold (only s); they follow from s. With d = p_CdT − p_CdC (in Cd),
    p_CT = R_CdCᵀ d has norm |d| and direction [x, y, 1], which gives Z; that
    fixes R_CdC up to a rotation φ about d, and θu_z fixes φ. Of the roots,
    the one nearest R_CdC_near (the true R_CdC at the same instant, a frame
    away) is the one the camera saw.
    """
    s = np.asarray(s, dtype=float)
    d = X_CdT.translation() - s[0:3]
    ray = np.array([s[3], s[4], 1.0])
    p_CT = np.linalg.norm(d) * ray / np.linalg.norm(ray)
    Z = float(p_CT[2])
    # R0: the smallest rotation taking the direction of p_CT onto that of d.
    a, b = p_CT / np.linalg.norm(p_CT), d / np.linalg.norm(d)
    axis = np.cross(a, b)
    n = np.linalg.norm(axis)
    R0 = (
        rotation_from_theta_u(np.arctan2(n, a @ b) * axis / n)
        if n > 1e-12
        else np.eye(3)
    )
    # φ0 maximises tr(Rot(b, φ)ᵀ M), M = R_near R0ᵀ: the nearest start.
    M = np.asarray(R_CdC_near) @ R0.T
    w = np.array([M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]])
    phi = np.arctan2(b @ w, np.trace(M) - b @ M @ b)

    def residual(angle):
        return theta_u(rotation_from_theta_u(angle * b) @ R0)[2] - s[5]

    # Secant iterations from φ0: the measured frame is one period away from
    # the true one, so the root is close and θu_z is monotonic near it.
    h = 1e-4
    for _ in range(30):
        f = residual(phi)
        slope = (residual(phi + h) - f) / h
        if abs(slope) < 1e-9:
            break
        step = -f / slope
        phi += np.clip(step, -0.2, 0.2)
        if abs(step) < 1e-13:
            break
    return Z, theta_u(rotation_from_theta_u(phi * b) @ R0)


def stability_offline(meta: dict, signals: dict, variant: str = "monitor"):
    """The smallest eigenvalue of the symmetric part of Π (eq. 10) at every
    log sample, and the number of taut cables, as arrays (N,), (N,).

    variant "monitor" (default) is the online StabilityMonitor's Π: L_s, A_d,
    A from the truth (true pose, true mount, true robot), L̂_s from the
    measured features, Â_d from the nominal mount, Â from the nominal robot
    at the estimated pose. Variant "paper" is what Sec. IV-C lists: s, L_s,
    A_i, B_i, X_PC and A_d the same for model and estimate (the measured
    features, the nominal robot and mount), only the pose differing (true
    X_WP in A, estimated X̂_WP in Â).

    Rows of cables whose measured tension is below τ_t are removed from A
    and Â (Sec. III).

    Variant "monitor" on logs that hold depth and theta_u_CdC is the
    library's cdpr_drake.simulation.metrics.stability_from_logs, the one a
    run's metrics.json uses. On older logs without them the depth and θu
    come from the feature vector (measured_depth_theta_u).
    """
    if variant not in ("monitor", "paper"):
        raise ValueError(f"variant: expected 'monitor' or 'paper', got {variant!r}")
    if variant == "monitor" and "depth" in signals and "theta_u_CdC" in signals:
        return stability_from_logs(meta, signals)
    scenario = meta["scenario"]
    tau_t = float(scenario["tca"]["tau_threshold_N"])
    X_WT = pose_from_meta(scenario["camera"]["X_WT"])
    X_CdT = pose_from_meta(scenario["camera"]["X_CdT"])
    nominal_X_PC, true_X_PC = camera_mounts(meta)
    true_robot = robot_from_meta(meta["robot"])
    nominal_robot = robot_from_meta(meta["nominal_robot"])
    logged_Z_tu = "depth" in signals and "theta_u_CdC" in signals
    taut = taut_cables(signals["tension_measured"], tau_t)
    if variant == "paper":
        true_robot, true_X_PC = nominal_robot, nominal_X_PC
    A_d = adjoint_matrix(true_X_PC)
    A_d_hat = adjoint_matrix(nominal_X_PC)
    X_WP = poses(signals["p_WP"], signals["quat_WP"])
    X_WP_hat = poses(signals["p_WP_hat"], signals["quat_WP_hat"])
    s_meas = np.asarray(signals["features"])
    min_eig = np.empty(len(X_WP))
    for k in range(len(X_WP)):
        X_CT = true_X_PC.inverse() @ X_WP[k].inverse() @ X_WT
        s_true, Z_true, tu_true = features_from_pose(X_CT, X_CdT)
        R_CdC_true = rotation_from_theta_u(tu_true)
        if logged_Z_tu:
            Z, tu = float(np.ravel(signals["depth"][k])[0]), signals["theta_u_CdC"][k]
        else:
            Z, tu = measured_depth_theta_u(s_meas[k], X_CdT, R_CdC_true)
        s = s_meas[k]
        L_s_hat = interaction_matrix(rotation_from_theta_u(tu), s[3], s[4], Z)
        if variant == "paper":
            L_s = L_s_hat
        else:
            L_s = interaction_matrix(R_CdC_true, s_true[3], s_true[4], Z_true)
        A = jacobian(true_robot, X_WP[k])
        A_hat = jacobian(nominal_robot, X_WP_hat[k])
        Pi = stability_matrix(L_s, A_d, A, A_hat, A_d_hat, L_s_hat, taut[k])
        min_eig[k] = stability_min_eig(Pi)
    return min_eig, taut.sum(axis=1)
