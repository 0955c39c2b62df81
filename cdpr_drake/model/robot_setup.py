"""A camera, a tag, a goal and an E4-like experiment for any robot.

A robot file (or a CASPR model) has no camera, no tag and no goal; the
paper's experiments have all three. `SetupRule` makes them from the robot
alone, the same way for every robot, so that one closed-loop experiment can
be run on every robot and the results compared:

- Start: the robot's initial_pose X_WP0.
- Camera: on the platform, under the middle of the anchors' bounding box, at
  its lowest face (the platform's underside), optical axis straight down
  (rxyz [180, 0, 0] in P); the default intrinsics (640 × 480 px, f = 400 px).
- Tag: on the floor (z = 0, or the lowest exit point if lower), face up,
  straight under the camera at the start; its side is 0.2 times the camera's
  height above the floor, so that it is 80 px wide (an eighth of the image)
  at the start.
- Goal: X_WP0 moved by a fraction `move_fraction` (0.1) of the frame's size
  (the largest side of the exit points' bounding box) along a horizontal
  diagonal, and turned by `yaw_deg` (10°) about its vertical axis. The first
  of the four diagonals (−x −y, +x +y, −x +y, +x −y) whose straight path
  stays in the static feasible workspace above τ_t, with the tag in view
  `margin_px` (40 px) inside the image all along, is the goal; if none does,
  the move and the turn are halved, down to a sixteenth; then the same
  without the turn; then the robot is refused.
- E4-like loop: the 2½D law with the TCA and slack on C1 and C2, the
  paper's gain λ = 0.6, 25 Hz, E4's model errors. τ_t is the largest of 3 %
  of the platform's weight (the paper's 1 N of 34 N), four tension-sensor
  accuracies (the paper's 1 N over 0.24 N) and the cables' smallest force
  where the robot has one (CASPR's force_min). The platform is pretensioned
  by the TDA to the tensions closest to τ_t + m g / m_cables each (a
  fully-constrained robot is not driven to τ_max). The TCA's largest
  correction speed k_c τ_t is the speed at which one TCA period of winding
  in past taut adds max(m g / 4, τ_t) to a cable of the mean stiffness
  k̄ = mean EA_i / l_i at the start, k_c τ_t = max(m g / 4, τ_t) / (k̄ T):
  faster, and a slack cable going taut yanks the platform (E4 on the default
  robot: 0.04 m/s). The slack is what that speed winds in in one second
  (E4: 4 cm). The speed that counts as unstable scales with the frame,
  1 m/s · frame / 1.2 m.
"""

import dataclasses

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.camera import (
    CameraConfig,
    PoseConfig,
    pose_config,
    tag_in_view,
)
from cdpr_drake.model.kinematics import GRAVITY_W, cable_lengths
from cdpr_drake.model.robot import Robot, load_robot
from cdpr_drake.model.scenario import Scenario
from cdpr_drake.model.workspace import (
    is_static_feasible,
    max_min_tension,
    straight_path,
)

# The default robot's frame, which the size-dependent choices are scaled from.
REFERENCE_FRAME_M = 1.2
DIAGONALS = ((-1.0, -1.0), (1.0, 1.0), (-1.0, 1.0), (1.0, -1.0))


@dataclasses.dataclass
class SetupRule:
    """The numbers of the rule in the module's docstring."""

    move_fraction: float = 0.1
    yaw_deg: float = 10.0
    tag_side_per_height: float = 0.2
    margin_px: float = 40.0
    halvings: int = 4
    path_points: int = 21
    tau_t_weight_fraction: float = 0.03
    tau_t_sensor_accuracies: float = 4.0
    yank_weight_fraction: float = 0.25
    slack_recovery_s: float = 1.0
    max_speed_m_per_s: float = 1.0
    duration_s: float = 15.0


def frame_size(robot: Robot) -> float:
    """The largest side of the exit points' bounding box, m."""
    return float(np.max(np.ptp(robot.p_WA, axis=0)))


def floor_height(robot: Robot) -> float:
    """z of the floor: 0, or the lowest exit point if it is lower."""
    return min(0.0, float(robot.p_WA[:, 2].min()))


def initial_pose(robot: Robot) -> RigidTransform:
    """The robot's initial_pose, or a one-line refusal if it has none."""
    pose = robot.initial_pose
    if pose is None:
        raise ConfigError(
            f"robot.initial_pose: {robot.name} gives none; expected one, to place "
            "the camera and the tag"
        )
    return pose.to_rigid_transform("robot.initial_pose")


def camera_for(robot: Robot, X_WP0: RigidTransform, rule: SetupRule) -> CameraConfig:
    """The rule's camera mount and tag (X_CdT left unset: it follows from the
    goal)."""
    lo, hi = robot.p_PB.min(axis=0), robot.p_PB.max(axis=0)
    p_PC = [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]]
    X_PC = RigidTransform(RotationMatrix.MakeXRotation(np.pi), p_PC)
    p_WC = (X_WP0 @ X_PC).translation()
    floor = floor_height(robot)
    height = p_WC[2] - floor
    if height <= 0:
        raise ConfigError(
            f"robot.initial_pose: the camera would be {-height:.3g} m under the "
            "floor; expected the platform above it"
        )
    camera = CameraConfig()
    camera.X_PC = pose_config(X_PC)
    camera.X_WT = PoseConfig(
        xyz=[float(p_WC[0]), float(p_WC[1]), floor], rxyz_deg=[0.0, 0.0, 0.0]
    )
    camera.tag_size_m = round(rule.tag_side_per_height * height, 3) or 0.001
    camera.X_CdT = None
    return camera


def tau_threshold(robot: Robot, rule: SetupRule, force_min_N: float = 0.0) -> float:
    """τ_t: a fraction of the weight, a few sensor accuracies, or the cables'
    smallest force, whichever is largest."""
    return float(
        max(
            force_min_N,
            round(rule.tau_t_weight_fraction * _weight(robot), 3),
            rule.tau_t_sensor_accuracies * robot.tension_sensor.accuracy_N,
        )
    )


def _weight(robot: Robot) -> float:
    return robot.mass * float(np.linalg.norm(GRAVITY_W))


def correction_speed(
    robot: Robot, X_WP0: RigidTransform, tau_t: float, period_s: float, rule
) -> float:
    """k_c τ_t, m/s: one period of winding in past taut adds max(m g / 4,
    τ_t) to a cable of the mean stiffness at X_WP0."""
    k_mean = float(np.mean(robot.EA / cable_lengths(robot, X_WP0)))
    yank = max(rule.yank_weight_fraction * _weight(robot), tau_t)
    return yank / (k_mean * period_s)


def _path_ok(robot, camera, X0, X1, tau_t, rule) -> bool:
    X_PC, X_WT, K = camera.X_PC_transform(), camera.X_WT_transform(), camera.K()
    k = camera.intrinsics
    for X in straight_path(X0, X1, rule.path_points):
        X_CT = (X @ X_PC).inverse() @ X_WT
        if not tag_in_view(
            X_CT, K, k.width, k.height, camera.tag_size_m, rule.margin_px
        ):
            return False
        if not is_static_feasible(robot, X, tau_lb=tau_t):
            return False
    return True


def goal_for(
    robot: Robot,
    X_WP0: RigidTransform,
    camera: CameraConfig,
    tau_t: float,
    rule: SetupRule,
) -> RigidTransform:
    """The rule's goal X_WP*: the first move whose straight path is feasible
    above τ_t with the tag in view, or a one-line refusal."""
    if not is_static_feasible(robot, X_WP0, tau_lb=tau_t):
        best = max_min_tension(robot, X_WP0)
        held = (
            f"the largest smallest tension there is {best:.4g} N"
            if np.isfinite(best)
            else "no tensions in range hold it"
        )
        raise ConfigError(
            f"robot.initial_pose: {robot.name}'s cables cannot hold its initial "
            f"pose with every tension ≥ τ_t = {tau_t:g} N ({held})"
        )
    for yaw_deg in (rule.yaw_deg, 0.0):
        step = rule.move_fraction * frame_size(robot) / np.sqrt(2.0)
        for _ in range(rule.halvings + 1):
            R = X_WP0.rotation() @ RotationMatrix.MakeZRotation(np.radians(yaw_deg))
            for dx, dy in DIAGONALS:
                p = X_WP0.translation() + step * np.array([dx, dy, 0.0])
                X1 = RigidTransform(R, p)
                if _path_ok(robot, camera, X_WP0, X1, tau_t, rule):
                    return X1
            step, yaw_deg = step / 2, yaw_deg / 2
    raise ConfigError(
        f"robot: {robot.name}: no goal near its initial pose whose straight path "
        f"stays feasible above τ_t = {tau_t:g} N with the tag in view"
    )


def e4_like_scenario(
    robot_spec: str,
    rule: SetupRule | None = None,
    force_min_N: float = 0.0,
    experiment: str | None = None,
) -> Scenario:
    """The E4-like experiment on the robot `robot_spec` (a built-in name, a
    YAML file or caspr:PATH) by the rule, validated."""
    rule = rule or SetupRule()
    robot = load_robot(robot_spec)
    X_WP0 = initial_pose(robot)
    camera = camera_for(robot, X_WP0, rule)
    tau_t = tau_threshold(robot, rule, force_min_N)
    X_WPd = goal_for(robot, X_WP0, camera, tau_t, rule)
    scale = frame_size(robot) / REFERENCE_FRAME_M
    period = Scenario().tca_period
    v_c = correction_speed(robot, X_WP0, tau_t, period, rule)
    scenario = Scenario(
        experiment=experiment or f"{robot.name}_E4",
        description=f"E4-like on {robot.name}, camera, tag and goal by the rule",
        robot=robot_spec,
        duration_s=rule.duration_s,
        camera=camera,
        initial_pose=pose_config(X_WP0),
        desired_pose=pose_config(X_WPd),
        slack_cables=[1, 2],
        slack_m=float(f"{v_c * rule.slack_recovery_s:.3g}"),
        pretension_min_N=tau_t,
        pretension="tda",
        record=False,
    )
    scenario.tda.tau_ref_N = tau_t + _weight(robot) / robot.num_cables
    scenario.tca.enabled = True
    scenario.tca.tau_threshold_N = tau_t
    scenario.tca.k_c = v_c / tau_t
    scenario.end.max_speed_m_per_s = rule.max_speed_m_per_s * scale
    scenario.validate()  # which derives camera.X_CdT from desired_pose
    return scenario
