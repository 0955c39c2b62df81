"""The metrics of a closed-loop run, the fields of its metrics.json, computed
from the run's meta.json and logged signals alone (nothing here reruns the
simulation), as the paper computed its stability analysis from recorded
variables (Sec. IV-C).

- `stability_from_logs(meta, signals)`: the smallest eigenvalue of the
  symmetric part of Π (eq. 10, slack rows removed) and the number of taut
  cables at every log sample, by model.stability.stability_batch with the
  true and nominal robots and camera mounts rebuilt from meta.json
  (`robot_from_meta`, `camera_mounts`).
- `metrics_from_signals(meta, signals)` → the fields of metrics.json
  (METRIC_FIELDS); `compute_metrics(run_dir)` reads a run directory and
  `write_metrics(run_dir)` writes its metrics.json.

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
from cdpr_drake.model.features import theta_u
from cdpr_drake.model.kinematics import pose_from_xyz_rxyz_deg
from cdpr_drake.model.robot import Robot, RobotConfig, TensionSensorConfig, WinchConfig
from cdpr_drake.model.stability import stability_batch, taut_cables
from cdpr_drake.model.tag import tag_corners_T
from cdpr_drake.simulation.run_dir import read_run

METRICS_FILE = "metrics.json"


# --- the models of a run, rebuilt from meta.json ---------------------------------


def robot_from_meta(block: dict) -> Robot:
    """A Robot from a `robot` / `nominal_robot` block of meta.json."""
    fields = dict(block)
    fields["winch"] = WinchConfig(**fields.get("winch", {}))
    fields["tension_sensor"] = TensionSensorConfig(**fields.get("tension_sensor", {}))
    return Robot.from_config(RobotConfig(**fields), where="meta.json robot")


def pose_from_meta(block: dict) -> RigidTransform:
    """A pose from an {xyz, rxyz_deg} block of meta.json (ViSP's Rxyz angles)."""
    return pose_from_xyz_rxyz_deg(block["xyz"], block["rxyz_deg"])


def camera_mounts(meta: dict) -> tuple[RigidTransform, RigidTransform]:
    """(nominal X_PC, true X_PC). The true mount is the nominal one times the
    sampled mount error, composed as scenario.make_models does; a meta.json
    that stores `true_X_PC` (4×4) directly is used as is."""
    X_PC = pose_from_meta(meta["scenario"]["camera"]["X_PC"])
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


# --- the stability criterion, from the logs ----------------------------------------


def stability_from_logs(meta: dict, signals: dict) -> tuple[np.ndarray, np.ndarray]:
    """(min_eig (N,), n_taut (N,)): the online StabilityMonitor's Π (eq. 10)
    recomputed at every log sample, L_s, A_d, A from the truth (true pose,
    true mount, true robot), L̂_s from the measured features, depth and θu,
    Â_d from the nominal mount and Â from the nominal robot at the estimated
    pose. Rows of cables whose measured tension is below τ_t, or not finite,
    are removed from A and Â (Sec. III; taut_cables).

    The signals must hold depth and theta_u_CdC, which every run logs. The
    criterion is the scenario's servo law's (servo.law; "2.5d" where
    meta.json has none): for IBVS the 6×6 L̂⁺ L A_d⁻¹ A⁺ Â Â_d from the
    logged features_ibvs and corner_depths."""
    missing = [k for k in ("depth", "theta_u_CdC") if k not in signals]
    if missing:
        raise ValueError(
            f"signals: {', '.join(missing)} not logged, so Π cannot be "
            "recomputed as the monitor computed it"
        )
    scenario = meta["scenario"]
    tau_t = float(scenario["tca"]["tau_threshold_N"])
    nominal_X_PC, true_X_PC = camera_mounts(meta)
    servo = scenario.get("servo", {})
    law = servo.get("law", "2.5d")
    kw = {}
    if law != "2.5d":
        size = float(scenario["camera"]["tag_size_m"])
        interaction = servo.get("ibvs_interaction", "desired")
        kw = dict(law=law, p_TQ=tag_corners_T(size), ibvs_interaction=interaction)
    return stability_batch(
        robot_from_meta(meta["robot"]),
        robot_from_meta(meta["nominal_robot"]),
        true_X_PC,
        nominal_X_PC,
        pose_from_meta(scenario["camera"]["X_WT"]),
        pose_from_meta(scenario["camera"]["X_CdT"]),
        tau_t,
        signals,
        taut=taut_cables(signals["tension_measured"], tau_t),
        **kw,
    )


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
    """The metrics.json fields of a run directory. `stability`, if given, is
    a precomputed (min_eig, n_taut) pair (stability_from_logs's)."""
    meta, s = read_run(run_dir)
    return metrics_from_signals(meta, s, stability)


def metrics_from_signals(meta: dict, s: dict, stability=None) -> dict:
    """The fields of metrics.json (METRIC_FIELDS) from a run's meta.json and
    signals. `stability`, if given, is a (min_eig, n_taut) pair; otherwise
    stability_from_logs's."""
    scenario = meta["scenario"]
    tau_t = float(scenario["tca"]["tau_threshold_N"])
    t = np.asarray(s["t"], dtype=float)
    tau_m = np.asarray(s["tension_measured"], dtype=float)
    m = tau_m.shape[1]
    min_eig, n_taut = (
        stability if stability is not None else stability_from_logs(meta, s)
    )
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
