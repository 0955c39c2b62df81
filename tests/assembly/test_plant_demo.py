"""The plant demo's diagram from the cable robot part: its blocks, loggers
and exported signals."""

import numpy as np

from cdpr_drake.assembly.plant_demo import (
    PlantDemoConfig,
    make_plant_demo_diagram,
    scripted_length_profile,
)
from cdpr_drake.model.robot import load_robot


def test_the_plant_demo_is_the_cable_robot_driven_by_the_profile():
    robot = load_robot("acrobot")
    diagram, h = make_plant_demo_diagram(robot, PlantDemoConfig())
    names = {s.get_name() for s in diagram.GetSystems()}
    assert {"CablePlant", "Winches", "TensionSensors", "WinchCommand"} <= names
    assert set(h) == {"plant", "winches", "sensors", "loggers", "ports"}
    assert list(h["loggers"]) == list(h["ports"])
    for name in h["ports"]:
        assert diagram.HasOutputPort(name), name
    context = diagram.CreateDefaultContext()
    np.testing.assert_array_equal(
        diagram.GetOutputPort("cable_length").Eval(context),
        scripted_length_profile(robot).l[0],
    )
