"""Tension sensors at the winch or near B_i (robot.tension_sensor.location):
on a heavy cable, wired to CablePlant's tension_sensed, they read the
tension at their end of the cable."""

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.cables import lengths_for_tensions
from cdpr_drake.model.kinematics import static_tensions
from cdpr_drake.model.pose import pose_from_xyz_rxyz_deg
from cdpr_drake.model.robot import TensionSensorConfig, load_robot
from cdpr_drake.systems.plant import CablePlant
from cdpr_drake.systems.sensors import TensionSensors

X0 = pose_from_xyz_rxyz_deg([0.202, 0.118, 0.268], [-18.0, 10.0, 4.0])


@pytest.mark.parametrize("location", ["anchor", "winch"])
def test_sensors_read_the_tension_at_their_end(location):
    robot = load_robot().with_changes(
        cable_mass_per_length_kg_per_m=[0.05],
        tension_sensor=TensionSensorConfig(location=location),
    )
    builder = DiagramBuilder()
    plant = builder.AddSystem(CablePlant(robot))
    sensors = builder.AddSystem(TensionSensors.from_robot(robot, 0.04, ideal=True))
    assert sensors.location == location
    builder.Connect(plant.tension_sensed_output, sensors.tension_true_input)
    builder.ExportInput(plant.cable_length_input)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    tau = static_tensions(robot.nominal(), X0, tau_min=1.0)
    diagram.get_input_port(0).FixValue(context, lengths_for_tensions(robot, X0, tau))
    plant.set_state(plant.GetMyMutableContextFromRoot(context), X0)
    diagram.ExecuteInitializationEvents(context)
    measured = sensors.tension_measured_output.Eval(
        sensors.GetMyContextFromRoot(context)
    )
    plant_context = plant.GetMyContextFromRoot(context)
    at_B = plant.tension_output.Eval(plant_context)
    at_winch = plant.tension_winch_output.Eval(plant_context)
    assert np.all(at_winch > at_B)  # the cable's weight between the ends
    np.testing.assert_allclose(measured, at_winch if location == "winch" else at_B)


def test_a_location_that_is_neither_is_refused():
    with pytest.raises(ConfigError, match="location"):
        TensionSensors(8, 0.04, -25, 75, 0.2, 0.01, location="drum")
    with pytest.raises(ConfigError, match="tension_sensor.location"):
        TensionSensorConfig(location="drum").validate()
