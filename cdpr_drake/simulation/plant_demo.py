"""The plant demo run: simulate the scripted profile and write its run
directory, through the run harness."""

import dataclasses
from pathlib import Path

from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from cdpr_drake.assembly.plant_demo import (
    LengthProfile,
    PlantDemoConfig,
    default_simulator_config,
    initial_pose,
    make_plant_demo_diagram,
    make_plant_only_diagram,
)
from cdpr_drake.model.kinematics import GRAVITY_W
from cdpr_drake.model.robot import Robot, load_robot
from cdpr_drake.simulation.harness import RunSetup, run_to_directory
from cdpr_drake.simulation.run_dir import RunDirectory
from cdpr_drake.simulation.signals import LoggedSignals
from cdpr_drake.systems.visualizer import (
    make_meshcat,
    start_recording,
    write_recording,
)


def simulate_plant_only(
    robot: Robot, profile: LengthProfile, duration: float, simulator_config=None
):
    """Simulates the plant alone from rest at the initial pose; returns the
    Simulator and the plant, for benchmarks and tests."""
    diagram, plant = make_plant_only_diagram(robot, profile)
    simulator = Simulator(diagram)
    if simulator_config is not None:
        ApplySimulatorConfig(simulator_config, simulator)
    context = simulator.get_mutable_context()
    plant.set_state(plant.GetMyMutableContextFromRoot(context), initial_pose())
    simulator.Initialize()
    simulator.AdvanceTo(duration)
    return simulator, plant


def setup_plant_demo(
    robot: Robot, config: PlantDemoConfig, meshcat=None, out_dir=None
) -> RunSetup:
    """Builds the plant demo's diagram and its Simulator at the initial
    pose, for the run harness. A given `meshcat` shows the run live, at
    real time; config.record writes out_dir/recording.html (in a Meshcat of
    its own if none is given)."""
    live = meshcat is not None
    if config.record and meshcat is None:
        meshcat = make_meshcat()
    diagram, h = make_plant_demo_diagram(robot, config, meshcat)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(default_simulator_config(), simulator)
    if live:
        simulator.set_target_realtime_rate(1.0)
    on_exit = []
    if config.record:
        start_recording(meshcat, live=live)
        if out_dir is not None:
            path = Path(out_dir) / "recording.html"

            def finish_recording(outcome):
                write_recording(meshcat, path)

            on_exit.append(finish_recording)
    context = simulator.get_mutable_context()
    h["plant"].set_state(
        h["plant"].GetMyMutableContextFromRoot(context), initial_pose()
    )
    return RunSetup(
        simulator,
        config.duration_s,
        "plant-demo",
        sink=LoggedSignals(h["loggers"]),
        on_exit=on_exit,
    )


def run(config: PlantDemoConfig, out, meshcat=None) -> RunDirectory:
    """Builds, simulates and logs the plant demo into the run directory out
    (harness.run_to_directory). A given `meshcat` shows the run live, at
    real time; config.record writes out/recording.html (in a Meshcat of its
    own if none is given)."""
    robot = load_robot(config.robot)

    def prepare(run_dir: RunDirectory) -> RunSetup:
        run_dir.meta.update(robot=robot.to_meta(), gravity=GRAVITY_W.tolist())
        run_dir.write_meta()
        return setup_plant_demo(robot, config, meshcat, out_dir=run_dir.path)

    return run_to_directory(
        out, "plant-demo", dataclasses.asdict(config), config.seed, prepare
    )
