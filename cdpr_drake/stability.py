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
printed.
"""

import math

import numpy as np
from scipy.linalg.lapack import dgesdd as _dgesdd
from scipy.linalg.lapack import dsyevd as _dsyevd

from cdpr_drake.control import TWIST_SWAP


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
        @ _pinv(A_paper)
        @ A_hat_paper
        @ np.asarray(A_d_hat)
        @ np.asarray(L_s_hat_inv)
    )  # eq. 10


def _pinv(a: np.ndarray) -> np.ndarray:
    """np.linalg.pinv(a) of a real 2-D array, with its default cut-off: the
    thin SVD (LAPACK's dgesdd, as numpy's), the singular values ≤ 1e-15 σ_max
    dropped. Speed (issue 6): LAPACK is called directly, since numpy's
    wrappers cost more than the 8×6 SVD itself (~100 µs against ~20 µs).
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
    # LAPACK's dsyevd directly (numpy's eigvalsh, without its ~10 µs of
    # wrapper; issue 6); numpy for whatever LAPACK cannot do.
    w, _, info = _dsyevd(sym, compute_v=0, lower=1)
    if info != 0 or not np.isfinite(w).all():
        return float(np.linalg.eigvalsh(sym)[0])
    return float(w[0])
