"""The Lyapunov stability criterion of paper eq. 10, as plain functions.

Twist orders. The matrices come from three modules, each in its own order:

- L_s, L̂_s (6×6): features.interaction_matrix, for the camera twist in the
  paper's order [v; ω].
- A_d, Â_d (6×6): control.adjoint_matrix, eq. 4 as printed, paper order
  [v; ω] on both sides.
- A, Â (m×6): kinematics.jacobian, for the platform twist in Drake's order
  [ω; v].

`stability_matrix` converts A and Â to the paper's order once, with
control.TWIST_SWAP: A_paper = A @ TWIST_SWAP, and then writes eq. 10 as
printed. `stability_batch` does the same for all the samples of a run at
once, from the batch forms of features, control and kinematics.

The other servo laws (SERVO_LAWS). PBVS has a square L (features.
pbvs_interaction_matrix), so its Π is eq. 10 with that L. IBVS has 8
features and 6 twist components: L L̂⁺ (8×8) has rank 6 at most and is never
positive definite, so its criterion is that of the 6 combinations e' = L̂⁺ e
(Chaumette & Hutchinson 2006, Part I, "Stability analysis"), whose dynamics
are ė' = −λ Π e' with the 6×6

    Π_ibvs = L̂⁺ L A_d⁻¹ A⁺ Â Â_d

which is L̂⁺ L when the robot's model is exact; Π > 0 is then local.
"""

import math

import numpy as np
from scipy.linalg.lapack import dgesdd as _dgesdd
from scipy.linalg.lapack import dsyevd as _dsyevd

from cdpr_drake.model.control import (
    TWIST_SWAP,
    TWIST_SWAP_INDEX,
    adjoint_matrix,
    rotation_from_quaternion_batch,
    rotation_from_theta_u_batch,
)
from cdpr_drake.model.features import (
    IBVS_INTERACTIONS,
    SERVO_LAWS,
    corner_features,
    ibvs_interaction_matrix_batch,
    interaction_matrix_batch,
    pbvs_interaction_matrix_batch,
    theta_u_batch,
)
from cdpr_drake.model.kinematics import jacobian_batch


def taut_cables(tension_measured, tau_threshold: float) -> np.ndarray:
    """The taut mask (m,) of Sec. III: τ_mi ≥ τ_t. A non-finite reading
    counts as not taut, since nothing says that cable pulls."""
    tau_m = np.asarray(tension_measured, dtype=float)
    return np.isfinite(tau_m) & (tau_m >= tau_threshold)


def stability_matrix(L_s, A_d, A, A_hat, A_d_hat, L_s_hat, taut=None) -> np.ndarray:
    """Π = L_s A_d⁻¹ A⁺ Â Â_d L̂_s⁻¹ (eq. 10), 6×6.

    L_s, A_d, A are the true quantities (plant: true pose, true X_PC), the
    hatted ones the controller's (estimated pose, nominal X_PC, measured
    features). Orders as in the module docstring: A and Â in Drake's [ω; v]
    (kinematics.jacobian), the others in the paper's [v; ω].

    taut (m, bool), if given, removes the rows of the cables that are not
    taut from both A and Â (Sec. III, last paragraph): a slack cable is
    treated as absent. With fewer than 6 independent rows left, A⁺ A is
    singular and so is Π.
    """
    return stability_matrix_from_inverses(
        L_s,
        np.linalg.inv(A_d),
        A,
        A_hat,
        A_d_hat,
        np.linalg.inv(L_s_hat),
        taut,
    )


def stability_matrix_from_inverses(
    L_s, A_d_inv, A, A_hat, A_d_hat, L_s_hat_inv, taut=None
) -> np.ndarray:
    """stability_matrix with A_d⁻¹ and L̂_s⁻¹ given instead of A_d and L̂_s,
    for a caller that has them already (the StabilityMonitor: A_d is
    constant, L̂_s⁻¹ has a closed form, features.interaction_matrix_inverse),
    which saves two 6×6 inversions per evaluation."""
    A = np.asarray(A, dtype=float)
    A_hat = np.asarray(A_hat, dtype=float)
    if taut is not None:
        taut = np.asarray(taut, dtype=bool)
        A, A_hat = A[taut], A_hat[taut]
    A_paper = A @ TWIST_SWAP  # [ω; v] columns → [v; ω]
    A_hat_paper = A_hat @ TWIST_SWAP
    return (
        np.asarray(L_s)
        @ np.asarray(A_d_inv)
        @ pinv(A_paper)
        @ A_hat_paper
        @ np.asarray(A_d_hat)
        @ np.asarray(L_s_hat_inv)
    )  # eq. 10


def pinv(a: np.ndarray) -> np.ndarray:
    """np.linalg.pinv(a) of a real 2-D array, with its default cut-off: the
    thin SVD (LAPACK's dgesdd, as numpy's), the singular values ≤ 1e-15 σ_max
    dropped. Speed: LAPACK is called directly, since numpy's
    wrappers cost more than the 8×6 SVD itself.
    Whatever LAPACK cannot do (no convergence, values that are not finite)
    goes to numpy, for numpy's behaviour and errors."""
    if a.size == 0:
        return np.linalg.pinv(a)
    u, s, vt, info = _dgesdd(a, compute_uv=1, full_matrices=0)
    if info != 0 or not math.isfinite(s[0]):
        return np.linalg.pinv(a)
    large = s > 1e-15 * s[0]  # s[0] is the largest
    s_inv = np.divide(1.0, s, out=np.zeros_like(s), where=large)
    return vt.T @ (s_inv[:, np.newaxis] * u.T)


def stability_min_eig(Pi) -> float:
    """The smallest eigenvalue of the symmetric part (Π + Πᵀ)/2. "Π > 0"
    (the sufficient condition of Sec. II) holds iff it is positive."""
    Pi = np.asarray(Pi, dtype=float)
    sym = 0.5 * (Pi + Pi.T)
    # LAPACK's dsyevd directly (numpy's eigvalsh without its wrapper's
    # overhead); numpy for whatever LAPACK cannot do.
    w, _, info = _dsyevd(sym, compute_v=0, lower=1)
    if info != 0 or not np.isfinite(w).all():
        return float(np.linalg.eigvalsh(sym)[0])
    return float(w[0])


def pinv_masked(A, rank_cap) -> np.ndarray:
    """(N, 6, m) A⁺ of a stack (N, m, 6) whose slack rows are zeroed, equal
    to the pseudo-inverse of the taut rows alone with zero columns at the
    slack ones (what `pinv` gives on A[taut], with the same 1e-15 σ_max
    cut-off). Only the rank_cap[k] (the number of taut rows) largest
    singular values are kept: with fewer than 6 taut rows, the SVD of the
    zero-padded matrix has 6 − rank_cap values at round-off (~1e-17 σ_max)
    that A[taut]'s thin SVD does not have, and inverting one would be noise."""
    u, s, vt = np.linalg.svd(A, full_matrices=False)
    keep = (s > 1e-15 * s[:, :1]) & (np.arange(s.shape[1]) < rank_cap[:, None])
    s_inv = np.divide(1.0, s, out=np.zeros_like(s), where=keep)
    return vt.transpose(0, 2, 1) @ (s_inv[:, :, None] * u.transpose(0, 2, 1))


def stability_batch(
    true_robot,
    nominal_robot,
    true_X_PC,
    nominal_X_PC,
    X_WT,
    X_CdT,
    tau_t: float,
    signals: dict,
    taut=None,
    law: str = "2.5d",
    p_TQ=None,
    ibvs_interaction: str = "current",
) -> tuple[np.ndarray, np.ndarray]:
    """StabilityMonitor.criterion at every sample of logged signals, at once:
    (min_eig (N,), n_taut (N,) int), with min_eig the smallest eigenvalue of
    the symmetric part of Π (eq. 10) and n_taut the number of taut cables.

    signals holds the logs by their closed_loop names: p_WP, quat_WP (true
    pose), p_WP_hat, quat_WP_hat (estimate), features (N×6), depth (N,),
    theta_u_CdC (N×3) and tension_measured (N×m). X_WT is the tag's fixed
    pose, X_CdT the desired one; the models are as the monitor's (true robot
    and X_PC for L_s, A_d, A; nominal ones for Â_d, Â).

    Taut, as the monitor: τ_mi ≥ τ_t, so a NaN reading is slack. `taut`
    (N×m bool), if given, is used instead (a run's metrics pass
    taut_cables', which also counts an infinite reading as slack). Slack
    rows are zeroed in A and Â, which gives the Π of the monitor's removed
    rows (see pinv_masked). A sample whose Π is not finite (a non-finite
    pose or reading, a singular L̂_s) gives NaN, where the monitor would
    raise.

    `law` (SERVO_LAWS) picks the criterion of the module docstring: "2.5d"
    eq. 10; "pbvs" eq. 10 with PBVS's L, L̂ from θu_CdC; "ibvs" the 6×6
    L̂⁺ L A_d⁻¹ A⁺ Â Â_d with L at the true corners (p_TQ, 4×3 in T, is
    then needed) and L̂ the law's (ibvs_interaction, IBVS_INTERACTIONS): at
    the logged features_ibvs (N×8) and corner_depths (N×4), at the corners
    of X_CdT, or their mean.
    """
    p_WP = np.asarray(signals["p_WP"], dtype=float).reshape(-1, 3)
    n = len(p_WP)
    R_WP = rotation_from_quaternion_batch(signals["quat_WP"])
    R_WP_hat = rotation_from_quaternion_batch(signals["quat_WP_hat"])
    p_WP_hat = np.asarray(signals["p_WP_hat"], dtype=float).reshape(n, 3)
    s = np.asarray(signals["features"], dtype=float).reshape(n, 6)
    Z = np.asarray(signals["depth"], dtype=float).reshape(n)
    tu = np.asarray(signals["theta_u_CdC"], dtype=float).reshape(n, 3)
    tau_m = np.asarray(signals["tension_measured"], dtype=float)
    if taut is None:
        with np.errstate(invalid="ignore"):
            taut = tau_m >= tau_t
    taut = np.asarray(taut, dtype=bool).reshape(n, true_robot.num_cables)
    n_taut = taut.sum(axis=1)
    if n == 0:  # a run that logged nothing
        return np.empty(0), n_taut.astype(int)

    # The true features: X_CT = X_PC⁻¹ X_WP⁻¹ X_WT, X_CdC = X_CdT X_CT⁻¹.
    X_CP = true_X_PC.inverse()
    R_CP, p_CP = X_CP.rotation().matrix(), X_CP.translation()
    R_WT, p_WT = X_WT.rotation().matrix(), X_WT.translation()
    R_CdT = X_CdT.rotation().matrix()
    R_PW = R_WP.transpose(0, 2, 1)
    R_CT = R_CP @ R_PW @ R_WT
    p_CT = (R_CP @ (R_PW @ (p_WT - p_WP)[:, :, None]))[:, :, 0] + p_CP
    R_CdC = R_CdT @ R_CT.transpose(0, 2, 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_t, y_t = p_CT[:, 0] / p_CT[:, 2], p_CT[:, 1] / p_CT[:, 2]
    if law == "2.5d":
        L_s = interaction_matrix_batch(
            R_CdC, theta_u_batch(R_CdC), x_t, y_t, p_CT[:, 2]
        )
        # L̂_s⁻¹ from the measured features: R̂_CdC = exp([θu]×), its θu again.
        R_hat = rotation_from_theta_u_batch(tu)
        L_hat = interaction_matrix_batch(
            R_hat, theta_u_batch(R_hat), s[:, 3], s[:, 4], Z
        )
    else:
        L_s, L_hat = _law_interaction_matrices(
            law, R_CdC, R_CT, p_CT, tu, signals, p_TQ, X_CdT, ibvs_interaction
        )
    # A and Â in the paper's [v; ω] columns, slack rows zeroed.
    A = jacobian_batch(true_robot, R_WP, p_WP)[..., TWIST_SWAP_INDEX]
    A = A * taut[:, :, None]
    A_hat = jacobian_batch(nominal_robot, R_WP_hat, p_WP_hat)[..., TWIST_SWAP_INDEX]
    A_hat = A_hat * taut[:, :, None]

    ok = (
        np.isfinite(L_s).all(axis=(1, 2))
        & np.isfinite(L_hat).all(axis=(1, 2))
        & np.isfinite(A).all(axis=(1, 2))
        & np.isfinite(A_hat).all(axis=(1, 2))
    )
    if law == "ibvs":
        return _ibvs_criterion(
            L_s, L_hat, A, A_hat, n_taut, true_X_PC, nominal_X_PC, ok
        )
    ok[ok] = np.linalg.det(L_hat[ok]) != 0.0
    # The other samples get harmless stand-ins, and NaN at the end.
    bad = ~ok[:, None, None]
    L_s, A, A_hat = (np.where(bad, 0.0, M) for M in (L_s, A, A_hat))
    L_hat = np.where(bad, np.eye(6), L_hat)
    A_d_inv = np.linalg.inv(adjoint_matrix(true_X_PC))
    A_d_hat = adjoint_matrix(nominal_X_PC)
    Pi = (
        L_s @ A_d_inv @ pinv_masked(A, n_taut) @ A_hat @ A_d_hat @ np.linalg.inv(L_hat)
    )  # eq. 10
    ok &= np.isfinite(Pi).all(axis=(1, 2))
    Pi[~ok] = 0.0
    min_eig = np.linalg.eigvalsh(0.5 * (Pi + Pi.transpose(0, 2, 1)))[:, 0]
    min_eig[~ok] = np.nan
    return min_eig, n_taut.astype(int)


def _law_interaction_matrices(
    law, R_CdC, R_CT, p_CT, tu, signals, p_TQ, X_CdT, ibvs_interaction
):
    """(L, L̂) of stability_batch for law "pbvs" or "ibvs" (module docstring)."""
    if law == "pbvs":
        R_hat = rotation_from_theta_u_batch(tu)
        return (
            pbvs_interaction_matrix_batch(R_CdC, theta_u_batch(R_CdC)),
            pbvs_interaction_matrix_batch(R_hat, theta_u_batch(R_hat)),
        )
    if law != "ibvs":
        raise ValueError(f"law: expected one of {SERVO_LAWS}, got {law!r}")
    if p_TQ is None:
        raise ValueError("p_TQ: the tag's corners are needed for the IBVS Π")
    n = len(p_CT)
    p_CQ = np.einsum("nij,qj->nqi", R_CT, np.asarray(p_TQ, dtype=float))
    p_CQ = p_CQ + p_CT[:, None, :]
    Z = p_CQ[:, :, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        s_true = (p_CQ[:, :, 0:2] / Z[:, :, None]).reshape(n, -1)
    L = ibvs_interaction_matrix_batch(s_true, Z)
    if ibvs_interaction not in IBVS_INTERACTIONS:
        raise ValueError(
            f"ibvs_interaction: expected one of {IBVS_INTERACTIONS}, "
            f"got {ibvs_interaction!r}"
        )
    L_star = None
    if ibvs_interaction != "current":
        s_star, Z_star = corner_features(X_CdT, p_TQ)
        L_star = ibvs_interaction_matrix_batch(s_star[None], Z_star[None])
    if ibvs_interaction == "desired":
        return L, np.broadcast_to(L_star, L.shape)
    s_hat = np.asarray(signals["features_ibvs"], dtype=float).reshape(n, -1)
    Z_hat = np.asarray(signals["corner_depths"], dtype=float).reshape(n, -1)
    L_hat = ibvs_interaction_matrix_batch(s_hat, Z_hat)
    if ibvs_interaction == "mean":
        L_hat = 0.5 * (L_hat + L_star)
    return L, L_hat


def _ibvs_criterion(L, L_hat, A, A_hat, n_taut, true_X_PC, nominal_X_PC, ok):
    """stability_batch's (min_eig, n_taut) for IBVS: the symmetric part of the
    6×6 Π = L̂⁺ L A_d⁻¹ A⁺ Â Â_d (module docstring); NaN where not finite."""
    bad = ~ok[:, None, None]
    L, L_hat, A, A_hat = (np.where(bad, 0.0, M) for M in (L, L_hat, A, A_hat))
    A_d_inv = np.linalg.inv(adjoint_matrix(true_X_PC))
    A_d_hat = adjoint_matrix(nominal_X_PC)
    Pi = np.linalg.pinv(L_hat) @ L @ A_d_inv @ pinv_masked(A, n_taut) @ A_hat @ A_d_hat
    ok = ok & np.isfinite(Pi).all(axis=(1, 2))
    Pi[~ok] = 0.0
    min_eig = np.linalg.eigvalsh(0.5 * (Pi + Pi.transpose(0, 2, 1)))[:, 0]
    min_eig[~ok] = np.nan
    return min_eig, n_taut.astype(int)
