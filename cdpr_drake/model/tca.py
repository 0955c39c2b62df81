"""The tension correction algorithm, eq. 11, as a function."""

import numpy as np


def tension_correction(tension_measured, tau_threshold: float, k_c: float):
    """δl̇ of eq. 11 for measured tensions τ_m (m,), as a new array:

      δl̇_i = −k_c (τ_t − τ_mi)   if τ_mi < τ_t,   else 0        (eq. 11)

    A non-finite reading (a NaN from a failed sensor, or ±inf) gives δl̇_i = 0:
    the TCA never acts on a reading it cannot trust.
    """
    tau_m = np.asarray(tension_measured, dtype=float)
    deficit = tau_threshold - tau_m
    # NaN > 0 is False, but −inf would pass and give −inf, hence isfinite.
    slack = np.isfinite(tau_m) & (deficit > 0.0)
    delta_l_dot = np.zeros_like(tau_m)
    delta_l_dot[slack] = -k_c * deficit[slack]  # eq. 11
    return delta_l_dot
