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
    length_profile,
    make_plant_demo_diagram,
    make_plant_only_diagram,
    plant_demo_start,
)
from cdpr_drake.model.cables import homed
from cdpr_drake.model.camera import pose_config
from cdpr_drake.model.kinematics import GRAVITY_W
from cdpr_drake.model.robot import Robot
from cdpr_drake.model.scenario import load_robot_checked
from cdpr_drake.model.statics import Statics
from cdpr_drake.simulation.harness import RunSetup, run_to_directory
from cdpr_drake.simulation.run_dir import RunDirectory
from cdpr_drake.simulation.signals import LoggedSignals
from cdpr_drake.systems.visualizer import (
    make_meshcat,
    start_recording,
    write_recording,
)


def simulate_plant_only(
    robot: Robot,
    profile: LengthProfile,
    duration: float,
    simulator_config=None,
    X_WP0=None,
):
    """Simulates the plant alone from rest at X_WP0 (None: the paper's
    initial pose, assembly.plant_demo.initial_pose()); returns the Simulator
    and the plant, for benchmarks and tests."""
    diagram, plant = make_plant_only_diagram(robot, profile)
    simulator = Simulator(diagram)
    if simulator_config is not None:
        ApplySimulatorConfig(simulator_config, simulator)
    context = simulator.get_mutable_context()
    X_WP0 = initial_pose() if X_WP0 is None else X_WP0
    plant.set_state(plant.GetMyMutableContextFromRoot(context), X_WP0)
    simulator.Initialize()
    simulator.AdvanceTo(duration)
    return simulator, plant


def setup_plant_demo(
    robot: Robot,
    config: PlantDemoConfig,
    meshcat=None,
    out_dir=None,
    start: Statics | None = None,
    profile: LengthProfile | None = None,
    signals_dir=None,
) -> RunSetup:
    """Builds the plant demo's diagram and its Simulator at rest at `start`
    (None: assembly.plant_demo.plant_demo_start), with `profile` (None:
    the config's), for the run harness. A given `meshcat` shows the run
    live, at real time; config.record writes out_dir/recording.html (in a
    Meshcat of its own if none is given). With `signals_dir`, the signals
    are streamed there in chunks as the run goes (signals.LoggedSignals)."""
    start = start or plant_demo_start(robot, config)
    live = meshcat is not None
    if config.record and meshcat is None:
        meshcat = make_meshcat()
    diagram, h = make_plant_demo_diagram(
        robot, config, meshcat, start=start, profile=profile
    )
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
    h["plant"].set_state(h["plant"].GetMyMutableContextFromRoot(context), start.X_WP)
    return RunSetup(
        simulator,
        config.duration_s,
        "plant-demo",
        sink=LoggedSignals(h["loggers"], folder=signals_dir),
        on_exit=on_exit,
    )


def start_meta(start: Statics, requested) -> dict:
    """The `start` block of a plant demo's meta.json: how the platform was
    held (statics.MAXMIN or GEOMETRICO_STATIC), where, how far from the
    requested pose, and the tensions."""
    distance, angle = start.offset_from(requested)
    return {
        "method": start.method,
        "pose": dataclasses.asdict(pose_config(start.X_WP)),
        "requested_pose": dataclasses.asdict(pose_config(requested)),
        "distance_from_requested_m": distance,
        "angle_from_requested_deg": angle,
        "tensions_N": start.tensions.tolist(),
    }


def run(config: PlantDemoConfig, out, meshcat=None) -> RunDirectory:
    """Builds, simulates and logs the plant demo into the run directory out
    (harness.run_to_directory). A given `meshcat` shows the run live, at
    real time; config.record writes out/recording.html (in a Meshcat of its
    own if none is given). Bad input, a start the cables cannot give
    included, is refused (ConfigError) before the directory is made."""
    robot = load_robot_checked(config.robot)
    config.validate(robot)
    start = plant_demo_start(robot.nominal(), config)
    if not robot.is_ideal:  # the robot as built, homed at the demo's start
        robot = homed(robot, start.X_WP, start.tensions, start.lengths)
    profile = length_profile(robot, start, config.profile_config(robot))
    meta = start_meta(start, config.requested_pose(robot))

    def prepare(run_dir: RunDirectory) -> RunSetup:
        run_dir.meta.update(
            robot=robot.to_meta(), gravity=GRAVITY_W.tolist(), start=meta
        )
        run_dir.write_meta()
        return setup_plant_demo(
            robot,
            config,
            meshcat,
            out_dir=run_dir.path,
            start=start,
            profile=profile,
            signals_dir=run_dir.signals_dir,
        )

    return run_to_directory(
        out, "plant-demo", dataclasses.asdict(config), config.seed, prepare
    )
