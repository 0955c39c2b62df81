"""The tracking diagram from the shared parts: its blocks and signals, the
settled start, and the tension management and faults a tracking scenario
asks for (TDA, a cable break), which it once dropped without a word."""

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder

from cdpr_drake.assembly.closed_loop import FIG4_BLOCKS, settled_context
from cdpr_drake.assembly.tracking import (
    STREAMED_SIGNALS,
    TRACKING_SIGNALS,
    add_tracking_loop,
    make_tracking_diagram,
)
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.tracking import load_tracking_scenario

# A short track, the known tag in view over part of the lap.
SHORT = [
    "track.semi_axes_m=[0.05, 0.04]",
    "fixed_tag.X_WT.xyz=[0.08, 0.1172, 0.0]",
    "laps=1",
]


def scenario(*overrides):
    return load_tracking_scenario("tracking", [*SHORT, *overrides])


def names(diagram):
    return {s.get_name() for s in diagram.GetSystems()}


def run(diagram, h, duration):
    simulator = Simulator(diagram, settled_context(diagram, h))
    ApplySimulatorConfig(h.scenario.simulator, simulator)
    simulator.AdvanceTo(duration)
    return simulator.get_context()


def test_tracking_has_the_blocks_of_fig4_and_its_own(tmp_path):
    diagram, h = make_tracking_diagram(scenario(), signals_dir=tmp_path)
    assert set(FIG4_BLOCKS) <= names(diagram)
    assert {
        "MobileRobot",
        "FixedTagExtraction",
        "KnownTagCorrection",
        "StabilityMonitor",
        "StreamLogger",
    } <= names(diagram)
    for name in TRACKING_SIGNALS:
        assert diagram.HasOutputPort(name), name
    assert set(h.logger.inputs) == {k for k in STREAMED_SIGNALS if k in h.ports}
    assert h.faults == {} and h.tda is None


def test_tracking_without_the_fixed_tag():
    diagram, h = make_tracking_diagram(scenario("fixed_tag.enabled=false"))
    assert h.fixed_extraction is None and h.correction is None
    assert "KnownTagCorrection" not in names(diagram)
    assert not diagram.HasOutputPort("fixed_tag_visible")


def test_tracking_from_the_settled_start_follows_the_tag():
    diagram, h = make_tracking_diagram(scenario())
    context = run(diagram, h, 1.0)
    assert diagram.GetOutputPort("target_visible").Eval(context)[0] == 1.0
    assert diagram.GetOutputPort("stability").Eval(context)[0] > 0.0


def test_tracking_with_the_tda():
    diagram, h = make_tracking_diagram(scenario("tension_management=tda"))
    assert {"TensionDistribution", "TdaLengthCorrection", "VS+TDA"} <= names(diagram)
    assert h.tca is None and h.tda is not None
    context = run(diagram, h, 1.0)
    tau_d = diagram.GetOutputPort("tension_desired").Eval(context)
    assert np.all(np.isfinite(tau_d)) and np.all(tau_d > 0)
    assert np.all(diagram.GetOutputPort("tension_true").Eval(context) > 0)


def test_tracking_with_a_cable_break():
    diagram, h = make_tracking_diagram(
        scenario("faults=[{kind: cable_break, cable: 3, t_start: 0.5}]")
    )
    assert set(h.faults) == {"cable"} and "CableBreak" in names(diagram)
    context = run(diagram, h, 0.8)
    assert diagram.GetOutputPort("tension_true").Eval(context)[2] == 0.0


def test_tracking_with_tension_management_none_has_a_tca_that_never_acts():
    _, h = make_tracking_diagram(scenario("tension_management=none"))
    assert not h.tca.enabled


def test_tracking_refuses_the_rendered_camera_in_one_line():
    with pytest.raises(ConfigError) as info:
        scenario("camera.mode=rendered")
    assert "camera.mode" in str(info.value) and "\n" not in str(info.value)


def test_add_tracking_loop_into_a_users_builder():
    builder = DiagramBuilder()
    h = add_tracking_loop(builder, scenario())
    diagram = builder.Build()
    assert diagram.num_output_ports() == 0
    context = h.plant.GetMyContextFromRoot(settled_context(diagram, h))
    p_WP = h.plant.X_WP_output.Eval(context).translation()
    p_WP0 = h.scenario.initial_pose.to_rigid_transform().translation()
    assert np.linalg.norm(p_WP - p_WP0) < 5e-3  # settled near the start
