"""Tests of cdpr_drake.workspace: SFW/WFW membership, grid tracing, volume,
and the choice of τ_t along a path."""

from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.kinematics import pose_from_xyz_rxyz_deg, static_tensions
from cdpr_drake.model.robot import Robot, RobotConfig, load_robot
from cdpr_drake.model.statics import GEOMETRICO_STATIC, hold_platform
from cdpr_drake.model.workspace import (
    default_bounds,
    is_static_feasible,
    is_wrench_feasible,
    largest_feasible_tau_lb,
    max_min_tension,
    straight_path,
    trace_workspace,
    wrench_box,
)

G = 9.81
H = 1.0  # height of the exit points, m


def point_mass(p_WA, mass=2.0, max_tension=1e6) -> Robot:
    """A point mass hanging from len(p_WA) cables: every anchor at P's
    origin, CoM there too, so the torque rows of W and of w_g are zero and
    only the force balance Σ τ_i u_i = m g ẑ is left. Built directly, with
    an identity inertia and no robot file (Robot.from_config takes this
    geometry too: any number of cables, shared anchor points)."""
    p_WA = np.asarray(p_WA, float)
    m = len(p_WA)
    return Robot(
        name="point_mass",
        p_WA=p_WA,
        p_PB=np.zeros((m, 3)),
        mass=mass,
        p_PScm=np.zeros(3),
        I_Scm_P=np.eye(3),
        EA=np.full(m, 1e4),
        damping=np.zeros(m),
        max_tension=max_tension,
        platform_size=np.full(3, 0.01),
        winch=RobotConfig().winch,
        tension_sensor=RobotConfig().tension_sensor,
        config=RobotConfig(),
    )


def test_sfw_volume_of_a_suspended_point_mass_by_hand():
    """Four cables from the corners of a diamond |x| + |y| ≤ a at height H
    hold a point mass with tensions ≥ 0 (τ_max out of reach) exactly where
    the upward vertical lies in the cone of the cable directions, i.e. where
    the vertical line through the point meets the diamond above it: the SFW
    is the prism diamond × [0, H), volume 2 a² H.

    The grid is chosen so that no cell centre lies on the prism's boundary:
    over [−a, a]² with n = 2K + 1 cells per axis the centres are at
    (j₁, j₂) · 2a/n for integers |j| ≤ K, inside iff |j₁| + |j₂| ≤ K, which
    counts 2K² + 2K + 1 per layer; z over [0, 1.5 H] in 3 cells puts two
    layers below H and one above, where cables cannot hold a weight. So the
    count is exact, and the volume tends to 2 a² H as 1/K."""
    a = 0.8
    robot = point_mass([[a, 0, H], [0, a, H], [-a, 0, H], [0, -a, H]])
    for K in (3, 8):
        n = 2 * K + 1
        ws = trace_workspace(
            robot,
            tau_lb=0.0,
            resolution=(n, n, 3),
            bounds=[[-a, -a, 0.0], [a, a, 1.5 * H]],
        )
        assert ws.num_feasible == 2 * (2 * K * K + 2 * K + 1)
        assert not ws.feasible[:, :, 2].any()  # above the exit points
        assert ws.cell_volume == pytest.approx((2 * a / n) ** 2 * 0.5 * H)
        exact = 2 * a * a * H
        # Each layer estimates the area 2 a² by count · (2a/n)².
        assert ws.volume == pytest.approx(
            4 * a * a * H * (2 * K * K + 2 * K + 1) / n**2
        )
    assert ws.volume == pytest.approx(exact, rel=0.02)  # K = 8


def test_max_min_tension_and_tau_max_of_a_symmetric_point_mass_by_hand():
    """Under the centre of a square (±s, ±s, H), depth h below it, symmetry
    and the one-dimensional null space (+, −, +, −) of the force matrix make
    the equal tensions τ = m g √(h² + 2 s²) / (4 h) the only max-min
    solution, and the point is feasible iff τ_lb ≤ τ ≤ τ_max."""
    s, h, mass = 0.5, 0.3, 2.0
    tau = mass * G * np.sqrt(h * h + 2 * s * s) / (4 * h)
    A = [[s, s, H], [-s, s, H], [-s, -s, H], [s, -s, H]]
    X = RigidTransform([0.0, 0.0, H - h])
    robot = point_mass(A, mass, max_tension=tau * 1.01)
    assert max_min_tension(robot, X) == pytest.approx(tau, rel=1e-9)
    assert is_static_feasible(robot, X, tau_lb=0.99 * tau)
    assert not is_static_feasible(robot, X, tau_lb=1.001 * tau)
    assert not is_static_feasible(robot, X, tau_max=0.99 * tau)
    # Off-centre, the 4 cables still hold it but unequally: a smaller max-min.
    X_off = RigidTransform([0.2, 0.1, H - h])
    assert 0 < max_min_tension(point_mass(A, mass), X_off) < tau


def test_wrench_box_vertices():
    assert wrench_box().shape == (1, 6) and not wrench_box().any()
    V = wrench_box(force_N=[1.0, 2.0, 0.0], torque_Nm=[0.0, 0.0, 0.5])
    assert V.shape == (8, 6)  # three non-zero half-widths
    np.testing.assert_array_equal(np.abs(V)[:, [2, 3, 4]], [[0.5, 1.0, 2.0]] * 8)
    assert len({tuple(v) for v in V}) == 8
    with pytest.raises(ConfigError, match="half-widths"):
        wrench_box(force_N=[-1.0, 0, 0])


def test_wfw_vertices_suffice_and_wfw_is_inside_sfw():
    """Balancing the box's vertices means balancing every wrench inside it
    (the balanceable set is convex): check random interior forces at a
    WFW-feasible pose, by static_tensions with a shifted gravity."""
    robot = load_robot("acrobot")
    X = pose_from_xyz_rxyz_deg([0.0, 0.0, 0.5], [0, 0, 0])
    box = wrench_box(force_N=[3.0, 3.0, 3.0], torque_Nm=[0.2, 0.2, 0.2])
    assert is_wrench_feasible(robot, X, box, tau_lb=1.0)
    rng = np.random.default_rng(0)
    for _ in range(10):
        # A force through the CoM (P's origin) folds into gravity.
        f_e = rng.uniform(-3.0, 3.0, 3)
        g_eff = np.array([0, 0, -G]) + f_e / robot.mass
        assert static_tensions(robot, X, tau_min=1.0, gravity_W=g_eff) is not None
    big = wrench_box(force_N=[200.0, 0, 0])
    assert not is_wrench_feasible(robot, X, big)
    kw = dict(resolution=5, tau_lb=1.0)
    sfw = trace_workspace(robot, **kw)
    wfw = trace_workspace(robot, wrenches=box, **kw)
    assert wfw.kind == "WFW" and sfw.kind == "SFW"
    assert wfw.num_feasible < sfw.num_feasible
    assert np.all(sfw.feasible[wfw.feasible])


def test_orientation_set_is_the_intersection():
    robot = load_robot("acrobot")
    R0 = pose_from_xyz_rxyz_deg([0, 0, 0], [-18, 10, 4]).rotation()
    R1 = pose_from_xyz_rxyz_deg([0, 0, 0], [13, -20, 33]).rotation()
    kw = dict(resolution=4, tau_lb=1.0)
    a = trace_workspace(robot, R0, **kw)
    b = trace_workspace(robot, [R1], **kw)
    both = trace_workspace(robot, [R0, R1], **kw)
    np.testing.assert_array_equal(both.feasible, a.feasible & b.feasible)
    assert both.volume <= min(a.volume, b.volume)
    assert len(both.points()) == both.num_feasible


def test_tau_lb_shrinks_the_workspace():
    robot = load_robot("acrobot")
    volumes = [trace_workspace(robot, tau_lb=t, resolution=4).volume for t in (0, 5)]
    assert volumes[0] > volumes[1] > 0


def test_largest_feasible_tau_lb_on_the_papers_path():
    """Along the straight E1-E6 path of the paper (initial to desired pose),
    the largest τ_lb that keeps every pose in the SFW of ACROBOT: about
    3.2 N, reached at the desired pose. The paper's τ_t = 1 N is below it."""
    robot = load_robot("acrobot")
    X0 = pose_from_xyz_rxyz_deg([0.202, 0.118, 0.268], [-18, 10, 4])
    X1 = pose_from_xyz_rxyz_deg([-0.11, -0.20, 0.366], [13, -20, 33])
    path = straight_path(X0, X1, 11)
    assert path[0].IsNearlyEqualTo(X0, 1e-12)
    assert path[-1].IsNearlyEqualTo(X1, 1e-12)
    tau_t = largest_feasible_tau_lb(robot, path)
    assert tau_t == pytest.approx(3.22, abs=0.01)
    assert tau_t > 1.0
    assert all(is_static_feasible(robot, X, tau_lb=tau_t - 1e-6) for X in path)
    assert not all(is_static_feasible(robot, X, tau_lb=tau_t + 1e-3) for X in path)


def test_infeasible_pose_and_bad_input():
    robot = load_robot("acrobot")
    above = RigidTransform([0.0, 0.0, 1.5])  # above the exit points
    assert not is_static_feasible(robot, above)
    assert max_min_tension(robot, above) == -np.inf
    with pytest.raises(ConfigError, match="tau_lb"):
        is_static_feasible(robot, above, tau_lb=-1.0)
    with pytest.raises(ConfigError, match="tau_max"):
        is_static_feasible(robot, above, tau_lb=5.0, tau_max=2.0)
    with pytest.raises(ConfigError, match="resolution"):
        trace_workspace(robot, resolution=0)
    with pytest.raises(ConfigError, match="bounds"):
        trace_workspace(robot, bounds=[[0, 0, 0], [0, 1, 1]])
    with pytest.raises(ConfigError, match="orientations"):
        trace_workspace(robot, [])


def test_any_number_of_cables():
    """A RoboCrane-type robot (six cables, two per exit point) has a static
    feasible workspace; one hanging on three cables holds the platform at
    its geometrico-static start only (a pose of measure zero, not a cell
    centre of the grid); one cable's footprint is widened to trace at all."""
    robots = Path(__file__).parents[1] / "data" / "robots"
    crane = load_robot(str(robots / "robocrane.yaml"))
    assert trace_workspace(crane, tau_lb=1.0, resolution=6).num_feasible > 0
    three = load_robot(str(robots / "three_cables.yaml"))
    start = hold_platform(three, three.initial_pose.to_rigid_transform())
    assert start.method == GEOMETRICO_STATIC
    assert is_static_feasible(three, start.X_WP, tau_lb=1.0 - 1e-6)
    assert not is_static_feasible(
        three, three.initial_pose.to_rigid_transform(), tau_lb=1.0
    )
    assert trace_workspace(three, tau_lb=1.0, resolution=4).num_feasible == 0
    one = load_robot(str(robots / "one_cable.yaml"))
    (lo, hi) = default_bounds(one)
    assert np.all(hi - lo > 0.4)
