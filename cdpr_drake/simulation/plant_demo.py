"""The plant demo run: simulate the scripted profile and write its run
directory."""

import dataclasses

import numpy as np
from pydrake.systems.analysis import (
    ApplySimulatorConfig,
    Simulator,
)

from cdpr_drake.assembly.plant_demo import (
    LengthProfile,
    PlantDemoConfig,
    default_simulator_config,
    initial_pose,
    make_plant_demo_diagram,
    make_plant_only_diagram,
)
from cdpr_drake.model.kinematics import (
    GRAVITY_W,
)
from cdpr_drake.model.robot import Robot, load_robot
from cdpr_drake.simulation.harness import (
    advance,
    interrupt_reason,
    interrupt_signal,
    signals_ignored,
    sigterm_interrupts,
)
from cdpr_drake.simulation.run_dir import RunDirectory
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


def state_signals(t, x) -> dict:
    """signals.npz fields from logged plant states x (N × 13)."""
    q = x[:, 0:4] / np.linalg.norm(x[:, 0:4], axis=1, keepdims=True)
    return {
        "t": t,
        "p_WP": x[:, 4:7],
        "quat_WP": q,
        "w_WP": x[:, 7:10],
        "v_WP": x[:, 10:13],
    }


def run(config: PlantDemoConfig, out, meshcat=None) -> RunDirectory:
    """Builds, simulates and logs the plant demo into the run directory out.
    A given `meshcat` shows the run live, at real time; config.record writes
    out/recording.html (in a Meshcat of its own if none is given)."""
    robot = load_robot(config.robot)
    run_dir = RunDirectory(
        out, "plant-demo", dataclasses.asdict(config), seed=config.seed
    )
    run_dir.meta.update(robot=robot.to_meta(), gravity=GRAVITY_W.tolist())
    run_dir.write_meta()
    live = meshcat is not None
    if config.record and meshcat is None:
        meshcat = make_meshcat()
    diagram, h = make_plant_demo_diagram(robot, config, meshcat)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(default_simulator_config(), simulator)
    if live:
        simulator.set_target_realtime_rate(1.0)
    if config.record:
        start_recording(meshcat, live=live)
    context = simulator.get_mutable_context()
    h["plant"].set_state(
        h["plant"].GetMyMutableContextFromRoot(context), initial_pose()
    )
    status, failure, wall, extra = "ok", None, 0.0, {}
    # As `run`: SIGTERM is handled as Ctrl-C while the run lasts, meta says
    # which signal, and the final writes ignore both.
    try:
        with sigterm_interrupts():
            simulator.Initialize()
            wall = advance(simulator, config.duration_s, "plant-demo")
    except KeyboardInterrupt as e:
        status, extra["signal"] = "interrupted", interrupt_signal(e)
        failure = interrupt_reason(extra["signal"])
    except RuntimeError as e:
        status, failure = "failed", " ".join(str(e).split())
    finally:
        with signals_ignored():
            signals = logged_signals(h["loggers"], context)
            run_dir.write_signals(signals)
            if config.record:
                write_recording(meshcat, run_dir.path / "recording.html")
            sim_time = context.get_time()
            run_dir.finish(
                status,
                failure,
                sim_time_s=sim_time,
                wall_time_s=wall,
                real_time_factor=sim_time / wall if wall > 0 else None,
                num_derivative_evaluations=(
                    simulator.get_integrator().get_num_derivative_evaluations()
                ),
                **extra,
            )
    return run_dir


def logged_signals(loggers: dict, root_context) -> dict:
    logs = {k: v.FindLog(root_context) for k, v in loggers.items()}
    state = logs.pop("state")
    signals = state_signals(state.sample_times(), state.data().T)
    n = len(signals["t"])
    for name, log in logs.items():
        signals[name] = log.data().T[:n]
    return signals
