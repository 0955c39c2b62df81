"""Metrics of a closed-loop run, computed offline from its run directory
(meta.json + signals.npz), as the paper computed its stability analysis
(Sec. IV-C): nothing here reruns the simulation.

- `stability_offline`: Π of eq. 10 with the slack rows removed
  (docs/design.md, section 3), from the logged true pose, estimated pose,
  measured features and measured tensions, with the true and nominal robots
  and camera mounts rebuilt from meta.json. It is the online
  `StabilityMonitor` recomputed from the logs, so the two agree
  (tests/analysis/test_metrics.py).
- `compute_metrics(run_dir)` → the fields of metrics.json;
  `write_metrics(run_dir)` writes it.

Time conventions. Every signal is sampled at the log times t_k and is taken
as held until t_{k+1} (the controller's zero-order hold), so a boolean run of
samples i..j is the interval [t_i, t_{j+1}), and the last sample lasts one
log period.
"""

from pathlib import Path

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from cdpr_drake.common.files import write_json
from cdpr_drake.model.control import adjoint_matrix, rotation_from_theta_u
from cdpr_drake.model.features import features_from_pose, interaction_matrix, theta_u
from cdpr_drake.model.kinematics import jacobian, pose_from_xyz_rxyz_deg
from cdpr_drake.model.robot import Robot, RobotConfig, TensionSensorConfig, WinchConfig
from cdpr_drake.model.stability import (
    stability_batch,
    stability_matrix,
    stability_min_eig,
    taut_cables,
)
from cdpr_drake.simulation.run_dir import read_run

METRICS_FILE = "metrics.json"


# --- the models of a run, rebuilt from meta.json ---------------------------------


def robot_from_meta(block: dict) -> Robot:
    """A Robot from a `robot` / `nominal_robot` block of meta.json."""
    fields = dict(block)
    fields["winch"] = WinchConfig(**fields.get("winch", {}))
    fields["tension_sensor"] = TensionSensorConfig(**fields.get("tension_sensor", {}))
    return Robot.from_config(RobotConfig(**fields), where="meta.json robot")


def _pose(block: dict) -> RigidTransform:
    return pose_from_xyz_rxyz_deg(block["xyz"], block["rxyz_deg"])


def camera_mounts(meta: dict) -> tuple[RigidTransform, RigidTransform]:
    """(nominal X_PC, true X_PC). The true mount is the nominal one times the
    sampled mount error, composed as scenario.make_models does; a meta.json
    that stores `true_X_PC` (4×4) directly is used as is."""
    X_PC = _pose(meta["scenario"]["camera"]["X_PC"])
    if "true_X_PC" in meta:
        return X_PC, RigidTransform(np.asarray(meta["true_X_PC"], dtype=float))
    samples = meta.get("model_error_samples") or {}
    if not samples:  # an ideal run: truth = nominal
        return X_PC, X_PC
    drpy = np.asarray(samples["camera_mount_rotation_error_rad"], dtype=float)
    dp = np.asarray(samples["camera_mount_translation_error_m"], dtype=float)
    return X_PC, X_PC.multiply(RigidTransform(RollPitchYaw(drpy), dp))


def poses(p, quat_wxyz) -> list[RigidTransform]:
    """RigidTransforms from logged positions (N, 3) and quaternions (N, 4)."""
    out = []
    for p_k, q_k in zip(np.asarray(p), np.asarray(quat_wxyz), strict=True):
        q = Quaternion(q_k / np.linalg.norm(q_k))
        out.append(RigidTransform(RotationMatrix(q), p_k))
    return out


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

    Variant "monitor" on logs that hold depth and theta_u_CdC is
    stability.stability_batch, which is what closed_loop.logged_signals
    logs (with taut_cables' mask here: an infinite reading is not taut).
    """
    if variant not in ("monitor", "paper"):
        raise ValueError(f"variant: expected 'monitor' or 'paper', got {variant!r}")
    scenario = meta["scenario"]
    tau_t = float(scenario["tca"]["tau_threshold_N"])
    X_WT = _pose(scenario["camera"]["X_WT"])
    X_CdT = _pose(scenario["camera"]["X_CdT"])
    nominal_X_PC, true_X_PC = camera_mounts(meta)
    true_robot = robot_from_meta(meta["robot"])
    nominal_robot = robot_from_meta(meta["nominal_robot"])
    logged_Z_tu = "depth" in signals and "theta_u_CdC" in signals
    taut = taut_cables(signals["tension_measured"], tau_t)
    if variant == "monitor" and logged_Z_tu:
        return stability_batch(
            true_robot,
            nominal_robot,
            true_X_PC,
            nominal_X_PC,
            X_WT,
            X_CdT,
            tau_t,
            signals,
            taut=taut,
        )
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


def taut_count(tension_measured, tau_threshold: float) -> np.ndarray:
    """The number of cables with measured tension ≥ τ_t at each sample."""
    return taut_cables(tension_measured, tau_threshold).sum(axis=1)


# --- metrics on plain signals (tested on synthetic data) -------------------------


def _end_times(t) -> np.ndarray:
    """t_{k+1} for every sample: the last sample lasts one log period."""
    t = np.asarray(t, dtype=float)
    dt = t[-1] - t[-2] if len(t) > 1 else 0.0
    return np.append(t[1:], t[-1] + dt)


def _time(value) -> float:
    """A log time for a report: to the µs, without the float noise of k·T."""
    return round(float(value), 6)


def intervals(t, mask) -> list[list[float]]:
    """[start, end] of every run of True samples in `mask`, end exclusive
    (the next sample's time; module docstring)."""
    t = np.asarray(t, dtype=float)
    mask = np.asarray(mask, dtype=bool)
    ends = _end_times(t)
    out = []
    k = 0
    while k < len(mask):
        if mask[k]:
            j = k
            while j + 1 < len(mask) and mask[j + 1]:
                j += 1
            out.append([_time(t[k]), _time(ends[j])])
            k = j + 1
        else:
            k += 1
    return out


def recovery_time(t, tension, tau_threshold: float) -> float | None:
    """The time from which `tension` is ≥ τ_t until the end (it "reaches τ_t
    and stays there"); None if it is below τ_t at the last sample."""
    low = ~(np.asarray(tension, dtype=float) >= tau_threshold)  # NaN is low
    if low[-1]:
        return None
    below = np.nonzero(low)[0]
    return _time(t[0] if len(below) == 0 else t[below[-1] + 1])


def segment_distance(points, a, b) -> np.ndarray:
    """The distance of each point (N, 2) to the segment a→b."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    ab = b - a
    denom = float(ab @ ab)
    u = np.zeros(len(points)) if denom == 0 else (points - a) @ ab / denom
    closest = a + np.clip(u, 0.0, 1.0)[:, None] * ab
    return np.linalg.norm(points - closest, axis=1)


def pose_errors(p, quat, p_hat, quat_hat) -> tuple[float, float]:
    """(|p̂ − p| in m, angle θ of R̂ᵀR in degrees), as Fig. 8 defines it."""
    X, X_hat = poses([p], [quat])[0], poses([p_hat], [quat_hat])[0]
    R = X_hat.rotation().inverse() @ X.rotation()
    angle = np.linalg.norm(theta_u(R))
    return float(np.linalg.norm(X_hat.translation() - X.translation())), float(
        np.degrees(angle)
    )


def convergence(t, e_norm, visible, tolerance: float, hold_s: float):
    """(converged, time): the error stays below `tolerance` with the target in
    view from `time` to the end, for at least hold_s (the rule of
    closed_loop's ending monitor, applied to the logs)."""
    t = np.asarray(t, dtype=float)
    ok = (np.asarray(e_norm) < tolerance) & np.asarray(visible, dtype=bool)
    if not ok[-1]:
        return False, None
    bad = np.nonzero(~ok)[0]
    k = 0 if len(bad) == 0 else bad[-1] + 1
    if _end_times(t)[-1] - t[k] < hold_s:
        return False, None
    return True, _time(t[k])


# --- one run ------------------------------------------------------------------------


# The fields of a run's metrics.json (the reproduction's list, plus the peak tension).
METRIC_FIELDS = frozenset(
    {
        "slack_recovery_time_s",
        "peak_tension_N",
        "peak_tension_cable",
        "final_pose_error_m",
        "final_pose_error_deg",
        "image_path_max_deviation",
        "final_feature_error",
        "min_taut_cables",
        "max_slack_cables",
        "stable_fraction",
        "unstable_intervals",
        "converged",
        "time_to_converge_s",
    }
)


def compute_metrics(run_dir, stability=None) -> dict:
    """The metrics.json fields of a run directory. `stability`, if
    given, is a precomputed (min_eig, n_taut) pair from stability_offline."""
    meta, s = read_run(run_dir)
    return metrics_from_signals(meta, s, stability)


def metrics_from_signals(meta: dict, s: dict, stability=None) -> dict:
    scenario = meta["scenario"]
    tau_t = float(scenario["tca"]["tau_threshold_N"])
    t = np.asarray(s["t"], dtype=float)
    tau_m = np.asarray(s["tension_measured"], dtype=float)
    m = tau_m.shape[1]
    min_eig, n_taut = stability if stability is not None else stability_offline(meta, s)
    stable = np.asarray(min_eig) > 0.0

    # Cables slack at the start: measured tension below τ_t at t = 0.
    slack0 = np.nonzero(~taut_cables(tau_m[0], tau_t))[0]
    recovery = {f"C{i + 1}": recovery_time(t, tau_m[:, i], tau_t) for i in slack0}

    err_m, err_deg = pose_errors(
        s["p_WP"][-1], s["quat_WP"][-1], s["p_WP_hat"][-1], s["quat_WP_hat"][-1]
    )

    visible = np.asarray(s["target_visible"], dtype=bool)
    o = np.asarray(s["image_point"], dtype=float)
    s_star = np.asarray(s["features_desired"], dtype=float)
    if visible.any():
        o0 = o[np.argmax(visible)]  # the first detection
        deviation = float(segment_distance(o[visible], o0, s_star[3:5]).max())
    else:
        deviation = None
    e_norm = np.linalg.norm(np.asarray(s["features"]) - s_star, axis=1)
    end = scenario.get("end", {})
    converged, t_conv = convergence(
        t,
        e_norm,
        visible,
        end.get("converged_tolerance", 0.01),
        end.get("converged_hold_s", 0.5),
    )
    ends = _end_times(t)
    tau_true = np.asarray(s.get("tension_true", tau_m), dtype=float)
    peak = np.unravel_index(np.nanargmax(tau_true), tau_true.shape)
    return {
        "slack_recovery_time_s": recovery,
        "peak_tension_N": float(tau_true[peak]),
        "peak_tension_cable": int(peak[1] + 1),
        "final_pose_error_m": err_m,
        "final_pose_error_deg": err_deg,
        "image_path_max_deviation": deviation,
        "final_feature_error": float(e_norm[-1]),
        "min_taut_cables": int(np.min(n_taut)),
        "max_slack_cables": int(m - np.min(n_taut)),
        "stable_fraction": float(np.sum((ends - t)[stable]) / (ends[-1] - t[0])),
        "unstable_intervals": intervals(t, ~stable),
        "converged": bool(converged),
        "time_to_converge_s": t_conv,
    }


def write_metrics(run_dir, stability=None) -> Path:
    """Writes run_dir/metrics.json; returns its path."""
    path = Path(run_dir) / METRICS_FILE
    write_json(path, compute_metrics(run_dir, stability))
    return path
