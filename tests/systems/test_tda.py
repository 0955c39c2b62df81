"""Tests of the TDA (cdpr_drake.model.tda, cdpr_drake.systems.tda): the
tension distribution QP, its LeafSystem, and the Kraus-style length
correction."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.solvers import ClarabelSolver, MathematicalProgram
from pydrake.systems.analysis import Simulator

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.kinematics import (
    gravity_wrench,
    pose_from_xyz_rxyz_deg,
    wrench_matrix,
)
from cdpr_drake.model.robot import Robot, RobotConfig, load_robot
from cdpr_drake.model.tda import (
    distribute_tensions,
    length_correction,
    tension_distribution,
)
from cdpr_drake.systems.tda import TdaLengthCorrection, TensionDistribution

ACROBOT = load_robot("acrobot")
X_WP0 = pose_from_xyz_rxyz_deg([0.202, 0.118, 0.268], [-18, 10, 4])
X_WP1 = pose_from_xyz_rxyz_deg([-0.11, -0.20, 0.366], [13, -20, 33])


def test_one_row_by_hand():
    """τ1 + τ2 + τ3 = 3, 0 ≤ τ ≤ 1.5, nearest to (2, 0, 0). Without bounds:
    (2, 0, 0) + (1/3)(1, 1, 1), so τ1 = 7/3 > 1.5. With τ1 fixed at 1.5,
    τ2 + τ3 = 1.5 nearest to (0, 0): (0.75, 0.75). KKT: ν = 0.75, and the
    multiplier of τ1 ≤ 1.5 is 2 − 1.5 + 0.75 = 1.25 ≥ 0."""
    tau = distribute_tensions([[1.0, 1.0, 1.0]], [-3.0], 0.0, 1.5, [2.0, 0.0, 0.0])
    np.testing.assert_allclose(tau, [1.5, 0.75, 0.75], atol=1e-12)
    # No bound active: the closed form τ_ref + W⁺(b − W τ_ref).
    tau = distribute_tensions([[1.0, 1.0, 1.0]], [-3.0], 0.0, 5.0, [2.0, 0.0, 0.0])
    np.testing.assert_allclose(tau, [7 / 3, 1 / 3, 1 / 3], atol=1e-12)


def test_symmetric_point_mass_by_hand():
    """A point mass under the centre of a square of 4 exit points, depth h:
    by symmetry every tension is m g √(h² + 2 s²) / (4 h) for any equal
    τ_ref. W has rank 3 here (no torque rows), which the SVD handles."""
    s, h, mass, H = 0.5, 0.3, 2.0, 1.0
    p_WA = np.array([[s, s, H], [-s, s, H], [-s, -s, H], [s, -s, H]])
    robot = Robot(
        name="point_mass",
        p_WA=p_WA,
        p_PB=np.zeros((4, 3)),
        mass=mass,
        p_PScm=np.zeros(3),
        I_Scm_P=np.eye(3),
        EA=np.full(4, 1e4),
        damping=np.zeros(4),
        max_tension=100.0,
        platform_size=np.full(3, 0.01),
        winch=RobotConfig().winch,
        tension_sensor=RobotConfig().tension_sensor,
        config=RobotConfig(),
    )
    X = RigidTransform([0.0, 0.0, H - h])
    expected = mass * 9.81 * np.sqrt(h * h + 2 * s * s) / (4 * h)
    for ref in (None, 0.0, 50.0):
        tau = tension_distribution(robot, X, 0.0, tau_ref=ref)
        np.testing.assert_allclose(tau, expected, rtol=1e-12)
    # The only solution is the symmetric one, so a bound below it fails.
    assert tension_distribution(robot, X, 0.0, tau_max=expected - 0.01) is None


def _clarabel(W, w, lb, ub, ref):
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(W.shape[1])
    prog.AddQuadraticCost(2 * np.eye(W.shape[1]), -2 * ref, x)
    prog.AddLinearEqualityConstraint(W, -w, x)
    prog.AddBoundingBoxConstraint(lb, ub, x)
    result = ClarabelSolver().Solve(prog)
    return result.GetSolution(x) if result.is_success() else None


def test_equilibrium_bounds_and_optimality_against_clarabel():
    """On random ACROBOT poses and references: W τ = −w_g to 1e-9, bounds
    exact, and a cost no larger than Clarabel's (an interior-point method,
    which stops a little inside the bounds), within 1e-3 N of its τ."""
    rng = np.random.default_rng(0)
    lb, ub = 1.0, 75.0
    checked = 0
    for _ in range(25):
        X = pose_from_xyz_rxyz_deg(
            rng.uniform([-0.3, -0.3, 0.2], [0.3, 0.3, 0.7]), rng.uniform(-20, 20, 3)
        )
        W, w = wrench_matrix(ACROBOT, X), gravity_wrench(ACROBOT, X)
        ref = rng.uniform(0.0, 40.0, 8)
        tau = distribute_tensions(W, w, lb, ub, ref)
        other = _clarabel(W, w, np.full(8, lb), np.full(8, ub), ref)
        assert (tau is None) == (other is None)
        if tau is None:
            continue
        checked += 1
        assert np.abs(W @ tau + w).max() < 1e-9
        assert tau.min() >= lb and tau.max() <= ub
        cost = np.sum((tau - ref) ** 2)
        assert cost <= np.sum((other - ref) ** 2) + 1e-9
        np.testing.assert_allclose(tau, other, atol=1e-3)
    assert checked >= 20


def test_the_reference_matters_only_inside_the_null_space():
    """A suspended robot's null space (2-D for 8 cables) mixes signs, so it
    cannot raise every tension: the middle reference (38 N) gives tensions
    close to those of τ_ref = τ_lb at the paper's poses, each optimal for
    its own reference."""
    for X in (X_WP0, X_WP1):
        low = tension_distribution(ACROBOT, X, 1.0, tau_ref=1.0)
        mid = tension_distribution(ACROBOT, X, 1.0)
        assert low.min() >= 1.0 and low.max() < 10.0 and mid.max() < 10.0
        assert np.sum((low - 1.0) ** 2) <= np.sum((mid - 1.0) ** 2)
        assert np.sum((mid - 38.0) ** 2) <= np.sum((low - 38.0) ** 2)
        assert 0.0 < np.abs(mid - low).max() < 1.0


def test_infeasible_gives_none():
    above = RigidTransform([0.0, 0.0, 1.5])  # above the exit points
    assert tension_distribution(ACROBOT, above, 0.0) is None
    # The path's end needs at most ≈ 3.2 N on its weakest cable (test_workspace).
    assert tension_distribution(ACROBOT, X_WP1, 5.0) is None
    assert tension_distribution(ACROBOT, X_WP1, 3.0) is not None
    with pytest.raises(ConfigError, match="tau_max"):
        distribute_tensions(np.eye(2), [1.0, 1.0], 2.0, 1.0)


def _update(system, context):
    context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))


def test_tension_distribution_system_alone():
    tda = TensionDistribution(ACROBOT, 0.04, 1.0, tau_ref=1.0)
    assert not tda.HasAnyDirectFeedthrough()
    context = tda.CreateDefaultContext()
    tda.X_WP_hat_input.FixValue(context, X_WP0)
    assert np.all(np.isnan(tda.tension_desired_output.Eval(context)))  # no update
    assert tda.feasible_output.Eval(context)[0] == 0.0
    _update(tda, context)
    np.testing.assert_allclose(
        tda.tension_desired_output.Eval(context),
        tension_distribution(ACROBOT, X_WP0, 1.0, tau_ref=1.0),
        atol=1e-12,
    )
    assert tda.feasible_output.Eval(context)[0] == 1.0
    tda.X_WP_hat_input.FixValue(context, RigidTransform([0.0, 0.0, 1.5]))
    _update(tda, context)
    assert np.all(np.isnan(tda.tension_desired_output.Eval(context)))
    assert tda.feasible_output.Eval(context)[0] == 0.0
    assert tda.GetUniquePeriodicDiscreteUpdateAttribute().period_sec() == 0.04


# δl̇ = −k (τ_d − τ_m) by hand, k = 0.01: below τ_d shortens, above
# lengthens, a NaN on either side gives 0.
TAU_D = [5.0, 5.0, 5.0, 5.0, np.nan, 5.0, 5.0, 5.0]
TAU_M = [3.0, 5.0, 8.0, 5.05, 2.0, np.nan, 0.0, -1.0]
DELTA = [-0.02, 0.0, 0.03, 0.0005, 0.0, 0.0, -0.05, -0.06]


def test_length_correction_by_hand():
    np.testing.assert_allclose(length_correction(TAU_M, TAU_D, 0.01), DELTA)
    with_deadband = length_correction(TAU_M, TAU_D, 0.01, deadband=0.1)
    np.testing.assert_allclose(with_deadband, [*DELTA[:3], 0.0, *DELTA[4:]])
    clipped = length_correction(TAU_M, TAU_D, 0.01, max_correction=0.025)
    np.testing.assert_allclose(clipped, np.clip(DELTA, -0.025, 0.025))


def test_length_correction_system_alone_is_held():
    period = 1 / 100
    system = TdaLengthCorrection(period, ACROBOT, 0.01)
    assert not system.HasAnyDirectFeedthrough()
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    system.tension_measured_input.FixValue(context, TAU_M)
    system.tension_desired_input.FixValue(context, TAU_D)
    out = system.cable_velocity_correction_output
    np.testing.assert_array_equal(out.Eval(context), np.zeros(8))  # initial
    simulator.AdvanceTo(0.5 * period)
    np.testing.assert_allclose(out.Eval(context), DELTA, atol=1e-15)
    system.tension_measured_input.FixValue(context, TAU_D)  # on target
    simulator.AdvanceTo(0.9 * period)
    np.testing.assert_allclose(out.Eval(context), DELTA, atol=1e-15)  # held
    simulator.AdvanceTo(1.1 * period)
    np.testing.assert_array_equal(out.Eval(context), np.zeros(8))


def test_length_correction_default_clip_and_disabled():
    system = TdaLengthCorrection(0.04, ACROBOT, 1.0)  # large gain: clipped
    context = system.CreateDefaultContext()
    system.tension_measured_input.FixValue(context, np.zeros(8))
    system.tension_desired_input.FixValue(context, np.full(8, 10.0))
    _update(system, context)
    v_max = ACROBOT.winch.max_velocity_m_per_s
    np.testing.assert_allclose(
        system.cable_velocity_correction_output.Eval(context), -v_max
    )
    off = TdaLengthCorrection(0.04, ACROBOT, 1.0, enabled=False)
    assert not off.enabled
    simulator = Simulator(off)
    off.tension_measured_input.FixValue(simulator.get_mutable_context(), TAU_M)
    off.tension_desired_input.FixValue(simulator.get_mutable_context(), TAU_D)
    simulator.AdvanceTo(0.2)
    np.testing.assert_array_equal(
        off.cable_velocity_correction_output.Eval(simulator.get_context()), 0.0
    )


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: TdaLengthCorrection(0.0, ACROBOT, 0.01), "period"),
        (lambda: TdaLengthCorrection(np.inf, ACROBOT, 0.01), "period"),
        (lambda: TdaLengthCorrection(0.04, ACROBOT, -1.0), "k"),
        (lambda: TdaLengthCorrection(0.04, ACROBOT, 0.01, deadband=-1), "deadband"),
        (
            lambda: TdaLengthCorrection(0.04, ACROBOT, 0.01, max_correction=0),
            "max_correction",
        ),
        (lambda: TdaLengthCorrection(0.04, ACROBOT, 0.01, offset=-1), "offset"),
        (lambda: TensionDistribution(ACROBOT, -0.04, 1.0), "period"),
        (lambda: TensionDistribution(ACROBOT, 0.04, -1.0), "tau_lb"),
        (lambda: TensionDistribution(ACROBOT, 0.04, 10.0, 5.0), "tau_max"),
    ],
)
def test_bad_parameters_name_the_field(make, field):
    with pytest.raises(ConfigError, match=field):
        make()
