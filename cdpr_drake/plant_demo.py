"""The plant demo: the default robot driven by a scripted winch profile that
makes cables slack and taut again, with no controller in the loop.

Profile (8 s), from the paper's initial pose X_WP0 with every cable
pretensioned by the static solution of `kinematics.static_tensions`:

    0.5–1.0 s  C1, C2 paid out by 4 cm (they go slack); held until 2.0 s
    2.0–3.0 s  C1, C2 paid back in (taut again)
    3.0–5.0 s  the lengths follow a 3 cm move of the platform in x, −y, z
    5.0–5.5 s  C5, C6 paid out by 3 cm (slack); held until 6.0 s
    6.0–7.0 s  C5, C6 paid back in

The platform moves through the lengths it is given, not a controller's, so
this is a test bed for the cable law and the log format.
"""

import dataclasses

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from cdpr_drake.kinematics import pose_from_xyz_rxyz_deg, pretensioned_lengths
from cdpr_drake.plant import CablePlant
from cdpr_drake.robot import Robot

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


def simulate_plant_only(
    robot: Robot, profile: LengthProfile, duration: float, simulator_config=None
):
    """Simulates the plant alone from rest at the initial pose; returns the
    Simulator and the plant, for benchmarks and tests."""
    from pydrake.systems.analysis import ApplySimulatorConfig

    diagram, plant = make_plant_only_diagram(robot, profile)
    simulator = Simulator(diagram)
    if simulator_config is not None:
        ApplySimulatorConfig(simulator_config, simulator)
    context = simulator.get_mutable_context()
    plant.set_state(plant.GetMyMutableContextFromRoot(context), initial_pose())
    simulator.Initialize()
    simulator.AdvanceTo(duration)
    return simulator, plant
