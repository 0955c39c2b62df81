"""The plant demo: the default robot driven by a scripted winch profile that
makes cables slack and taut again, with no controller in the loop.

Profile (8 s), from the paper's initial pose X_WP0 with every cable
pretensioned by the static solution of `kinematics.static_tensions`:

    0.5–1.0 s  C1, C2 paid out by 4 cm (they go slack); held until 2.0 s
    2.0–3.0 s  C1, C2 paid back in (taut again)
    3.0–5.0 s  the lengths follow a 3 cm move of the platform in x, −y, z
    5.0–5.5 s  C5, C6 paid out by 3 cm; held until 6.0 s. The platform swings
               towards them and C1, C2 go slack instead (a slack transfer)
    6.0–7.0 s  C5, C6 paid back in; C1, C2 taut again

The platform moves through the lengths it is given, not a controller's, so
this is a test bed for the cable law and the log format.
"""

import dataclasses

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.analysis import SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from cdpr_drake.assembly.parts import add_cable_robot, add_loggers, export_outputs
from cdpr_drake.model.kinematics import pose_from_xyz_rxyz_deg, pretensioned_lengths
from cdpr_drake.model.robot import Robot
from cdpr_drake.systems.plant import CablePlant
from cdpr_drake.systems.visualizer import add_visualizer

# The paper's initial pose (Sec. IV-B), ViSP Rxyz Euler angles.
X_WP0_XYZ = [0.202, 0.118, 0.268]
X_WP0_RXYZ_DEG = [-18.0, 10.0, 4.0]

DURATION_S = 8.0


@dataclasses.dataclass
class LengthProfile:
    """Piecewise-linear unstretched lengths: knots `t` (N) and `l` (N × m)."""

    t: np.ndarray
    l: np.ndarray

    def trajectory(self) -> PiecewisePolynomial:
        """The lengths as a first-order hold (its derivative: the command)."""
        return PiecewisePolynomial.FirstOrderHold(self.t, self.l.T)

    def __call__(self, t: float) -> np.ndarray:
        return np.array([np.interp(t, self.t, col) for col in self.l.T])


def _ramp(t, t0, t1, t2, t3, amount):
    """0 before t0, rising to `amount` at t1, held to t2, back to 0 at t3."""
    return np.interp(t, [t0, t1, t2, t3], [0.0, amount, amount, 0.0])


def scripted_length_profile(robot: Robot, dt: float = 0.25) -> LengthProfile:
    """The demo's lengths at knots every `dt` seconds (see the module doc)."""
    X_WP0 = pose_from_xyz_rxyz_deg(X_WP0_XYZ, X_WP0_RXYZ_DEG)
    move = np.array([0.03, -0.03, 0.03])
    t = np.arange(0.0, DURATION_S + 1e-9, dt)
    rows = []
    for ti in t:
        s = np.clip((ti - 3.0) / 2.0, 0.0, 1.0)
        X = RigidTransform(X_WP0.rotation(), X_WP0.translation() + s * move)
        l, _ = pretensioned_lengths(robot, X)
        offset = np.zeros(robot.num_cables)
        offset[[0, 1]] = _ramp(ti, 0.5, 1.0, 2.0, 3.0, 0.04)
        offset[[4, 5]] = _ramp(ti, 5.0, 5.5, 6.0, 7.0, 0.03)
        rows.append(l + offset)
    return LengthProfile(t=t, l=np.array(rows))


def initial_pose() -> RigidTransform:
    """The demo's start X_WP0: the paper's initial pose."""
    return pose_from_xyz_rxyz_deg(X_WP0_XYZ, X_WP0_RXYZ_DEG)


def make_plant_only_diagram(robot: Robot, profile: LengthProfile):
    """Lengths from the profile, fed straight into the plant (no winches)."""
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("CablePlant", CablePlant(robot))
    lengths = builder.AddNamedSystem(
        "LengthProfile", TrajectorySource(profile.trajectory())
    )
    builder.Connect(lengths.get_output_port(), plant.cable_length_input)
    diagram = builder.Build()
    return diagram, plant


def default_simulator_config() -> SimulatorConfig:
    """The demo's integrator: error-controlled RK3."""
    # RK3 with error control: 8 s of the demo in ~3.4k derivative evaluations,
    # and within 1 µm of an RK5 run at 1e-10 (benchmark and test_plant).
    return SimulatorConfig(
        integration_scheme="runge_kutta3", accuracy=1e-4, max_step_size=0.01
    )


@dataclasses.dataclass
class PlantDemoConfig:
    """The plant demo's settings (a YAML-able dataclass)."""

    robot: str = "acrobot"
    duration_s: float = DURATION_S
    log_rate_hz: float = 100.0
    sensor_rate_hz: float = 25.0
    seed: int = 0
    ideal_sensors: bool = False
    # Write DIR/recording.html, a Meshcat replay of the run.
    record: bool = True


def make_plant_demo_diagram(robot: Robot, config: PlantDemoConfig, meshcat=None):
    """LengthProfile' (velocity commands) → Winches → CablePlant →
    TensionSensors (the cable robot part of Fig. 4, add_cable_robot), with
    loggers, and a CdprVisualizer on the true pose and tensions if a Meshcat
    is given. Returns (diagram, handles): a dict of the plant, winches,
    sensors, loggers and ports (the logged signals by name, also exported
    from the diagram)."""
    profile = scripted_length_profile(robot)
    builder = DiagramBuilder()
    cdpr = add_cable_robot(
        builder,
        robot,
        profile.l[0],
        sensor_period=1.0 / config.sensor_rate_hz,
        seed=config.seed,
        ideal=config.ideal_sensors,
    )
    command = builder.AddNamedSystem(
        "WinchCommand", TrajectorySource(profile.trajectory().derivative())
    )
    builder.Connect(command.get_output_port(), cdpr.cable_velocity_command_input)
    ports = {
        "cable_length": cdpr.winches.cable_length_output,
        "cable_velocity": cdpr.winches.cable_velocity_output,
        "tension_true": cdpr.plant.tension_output,
        "tension_measured": cdpr.tension_measured_output,
        "state": cdpr.plant.state_output,
    }
    loggers = add_loggers(builder, ports, 1.0 / config.log_rate_hz)
    if meshcat is not None:
        add_visualizer(
            builder, meshcat, robot, cdpr.plant.X_WP_output, cdpr.plant.tension_output
        )
    export_outputs(builder, ports)
    diagram = builder.Build()
    diagram.set_name("plant_demo")
    return diagram, dict(
        plant=cdpr.plant,
        winches=cdpr.winches,
        sensors=cdpr.sensors,
        loggers=loggers,
        ports=ports,
    )
