"""stability.stability_batch, the E-type runs' Π (eq. 10) computed after the
run from the logs, against the online StabilityMonitor.criterion it
replaces there, on a real run and on random and edge inputs."""

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from cdpr_drake.model import features
from cdpr_drake.model.control import rotation_rows_from_quaternion
from cdpr_drake.model.stability import pinv, pinv_masked
from cdpr_drake.simulation.closed_loop import stability_signals
from cdpr_drake.systems.stability import StabilityMonitor

RNG = np.random.default_rng(6)


def _monitor(models, scenario, signals):
    """StabilityMonitor.criterion at every sample, with the poses built as
    its input ports have them (the plant's from its state, the estimator's
    from its quaternion)."""
    monitor = StabilityMonitor(models, scenario)
    out = []
    for k in range(len(signals["p_WP"])):
        X_WP = RigidTransform(
            RotationMatrix(Quaternion(signals["quat_WP"][k])), signals["p_WP"][k]
        )
        R_hat = np.array(rotation_rows_from_quaternion(signals["quat_WP_hat"][k]))
        X_WP_hat = RigidTransform(RotationMatrix(R_hat), signals["p_WP_hat"][k])
        out.append(
            monitor.criterion(
                X_WP,
                X_WP_hat,
                signals["features"][k],
                float(signals["depth"][k]),
                signals["theta_u_CdC"][k],
                signals["tension_measured"][k],
            )
        )
    min_eig, n_taut = zip(*out, strict=True)
    return np.array(min_eig), np.array(n_taut)


def test_a_run_logs_the_criterion(short_e4_run):
    s = short_e4_run.signals
    n = len(s["t"])
    assert s["stability_min_eig"].shape == (n,)
    assert s["stability_min_eig"].dtype == np.float64
    assert s["n_taut"].shape == (n,)
    assert np.issubdtype(s["n_taut"].dtype, np.integer)
    assert np.isfinite(s["stability_min_eig"]).all()


def test_batch_matches_the_monitor_on_a_real_run(short_e4_run):
    scenario, models, s = (
        short_e4_run.scenario,
        short_e4_run.models,
        short_e4_run.signals,
    )
    ref_eig, ref_taut = _monitor(models, scenario, s)
    min_eig, n_taut = stability_signals(models, scenario, s)
    np.testing.assert_array_equal(n_taut, ref_taut)
    np.testing.assert_allclose(min_eig, ref_eig, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(s["n_taut"], ref_taut)  # what the run logged
    np.testing.assert_allclose(s["stability_min_eig"], ref_eig, rtol=0, atol=1e-9)
    # Not trivial: slack phases, and both signs of λ_min.
    assert ref_taut.min() < 8
    assert (ref_eig > 0).any() and (ref_eig <= 0).any()


def _random_samples(scenario, models, n):
    """Poses near the initial one, estimates and measured features near
    them, and readings with 0 to 8 taut cables."""
    X_WT = scenario.camera.X_WT_transform()
    X_CdT = scenario.camera.X_CdT_transform()
    X_WP0 = scenario.initial_pose.to_rigid_transform()
    tau_t = scenario.tca.tau_threshold_N
    keys = ("p_WP", "quat_WP", "p_WP_hat", "quat_WP_hat", "features", "depth")
    s = {k: [] for k in (*keys, "theta_u_CdC", "tension_measured")}
    for k in range(n):
        X_WP = X_WP0 @ RigidTransform(
            RollPitchYaw(*RNG.normal(0.0, 0.05, 3)), RNG.normal(0.0, 0.03, 3)
        )
        X_WP_hat = X_WP @ RigidTransform(
            RollPitchYaw(*RNG.normal(0.0, 0.01, 3)), RNG.normal(0.0, 0.005, 3)
        )
        X_CT = (X_WP_hat @ models.nominal_X_PC).inverse() @ X_WT
        f, Z, tu = features.features_from_pose(X_CT, X_CdT)
        tau = np.full(8, tau_t + 3.0)
        tau[RNG.choice(8, size=k % 9, replace=False)] = 0.5 * tau_t  # 0..8 slack
        for key, X in (("WP", X_WP), ("WP_hat", X_WP_hat)):
            s[f"p_{key}"].append(X.translation())
            s[f"quat_{key}"].append(X.rotation().ToQuaternion().wxyz())
        s["features"].append(f)
        s["depth"].append(Z)
        s["theta_u_CdC"].append(tu)
        s["tension_measured"].append(tau)
    s = {k: np.array(v) for k, v in s.items()}
    s["tension_measured"][3, 2] = np.nan  # a NaN reading: slack, as the monitor
    s["tension_measured"][4, :] = np.nan
    s["tension_measured"][5, 0] = tau_t  # on the threshold: taut
    return s


def test_batch_matches_the_monitor_on_random_and_edge_inputs(e4_scenario, e4_models):
    scenario, models = e4_scenario, e4_models
    s = _random_samples(scenario, models, 60)
    ref_eig, ref_taut = _monitor(models, scenario, s)
    min_eig, n_taut = stability_signals(models, scenario, s)
    np.testing.assert_array_equal(n_taut, ref_taut)
    assert set(ref_taut) == set(range(9))  # every count of taut cables
    np.testing.assert_allclose(min_eig, ref_eig, rtol=0, atol=1e-9)


def test_batch_gives_nan_where_the_monitor_cannot_compute(e4_scenario, e4_models):
    scenario, models = e4_scenario, e4_models
    s = _random_samples(scenario, models, 10)
    s["p_WP"][2] = np.nan
    s["depth"][7] = 0.0
    min_eig, n_taut = stability_signals(models, scenario, s)
    good = np.ones(10, dtype=bool)
    good[[2, 7]] = False
    assert np.isnan(min_eig[~good]).all() and np.isfinite(min_eig[good]).all()
    empty = {k: v[:0] for k, v in s.items()}
    min_eig, n_taut = stability_signals(models, scenario, empty)
    assert min_eig.shape == (0,) and n_taut.shape == (0,)


@pytest.mark.parametrize("n_taut", range(9))
def test_zeroed_rows_give_the_pseudo_inverse_of_the_removed_rows(n_taut):
    """A⁺ of A with its slack rows zeroed is A[taut]⁺ with zero columns at
    the slack cables, so Π is the same as with the rows removed, also with
    fewer than 6 taut rows (A⁺ A singular)."""
    A = RNG.normal(size=(40, 8, 6))
    A_hat = A + 1e-3 * RNG.normal(size=A.shape)
    taut = np.zeros((40, 8), dtype=bool)
    for k in range(40):
        taut[k, RNG.choice(8, size=n_taut, replace=False)] = True
    A_pinv = pinv_masked(A * taut[:, :, None], taut.sum(axis=1))
    for k in range(40):
        removed = pinv(A[k][taut[k]])
        expected = np.zeros((6, 8))
        expected[:, taut[k]] = removed
        # Round-off of two SVDs, relative to the size of A⁺ (a random A with
        # 6 rows can be ill-conditioned).
        tol = 1e-12 * max(1.0, np.abs(expected).max())
        np.testing.assert_allclose(A_pinv[k], expected, rtol=0, atol=tol)
        P = A_pinv[k] @ (A_hat[k] * taut[k][:, None])
        P_removed = removed @ A_hat[k][taut[k]]
        np.testing.assert_allclose(P, P_removed, rtol=0, atol=tol)
        if n_taut < 6:
            assert np.linalg.matrix_rank(P, tol=1e-9) <= n_taut
