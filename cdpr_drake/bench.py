"""Benchmarks: the plant's real-time factor and the cost of one derivative
evaluation beside an empty Python LeafSystem in the same Drake."""

import platform
import time

import numpy as np
from pydrake.systems.framework import LeafSystem

from cdpr_drake.plant import CablePlant
from cdpr_drake.plant_demo import (
    DURATION_S,
    default_simulator_config,
    initial_pose,
    scripted_length_profile,
    simulate_plant_only,
)
from cdpr_drake.robot import load_robot
from cdpr_drake.runlog import versions


class _EmptyContinuous(LeafSystem):
    """The floor: a Python LeafSystem whose derivative does nothing."""

    def __init__(self, n):
        super().__init__()
        self.DeclareContinuousState(n)

    def DoCalcTimeDerivatives(self, context, derivatives):
        pass


def _time_per_call(system, context, n=5000) -> float:
    derivatives = system.AllocateTimeDerivatives()
    best = np.inf
    for _ in range(3):
        start = time.perf_counter()
        for _ in range(n):
            system.CalcTimeDerivatives(context, derivatives)
        best = min(best, (time.perf_counter() - start) / n)
    return best


def derivative_costs() -> dict:
    robot = load_robot()
    plant = CablePlant(robot)
    context = plant.CreateDefaultContext()
    plant.set_state(context, initial_pose(), np.full(6, 0.1))
    plant.cable_length_input.FixValue(context, scripted_length_profile(robot).l[0])
    empty = _EmptyContinuous(13)
    plant_us = 1e6 * _time_per_call(plant, context)
    empty_us = 1e6 * _time_per_call(empty, empty.CreateDefaultContext())
    return {
        "plant_derivative_us": plant_us,
        "empty_leafsystem_derivative_us": empty_us,
        "plant_over_empty": plant_us / empty_us,
    }


def empty_in_simulator_us(steps: int = 20000) -> float:
    """Wall time per derivative evaluation of the empty system inside a
    Simulator (fixed-step RK2), which includes the Simulator's own overhead."""
    from pydrake.systems.analysis import Simulator

    simulator = Simulator(_EmptyContinuous(13))
    integrator = simulator.get_mutable_integrator()
    integrator.set_fixed_step_mode(True)
    integrator.set_maximum_step_size(1e-3)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(steps * 1e-3)
    wall = time.perf_counter() - start
    return 1e6 * wall / integrator.get_num_derivative_evaluations()


def plant_real_time_factor(repeat: int = 3) -> dict:
    robot = load_robot()
    profile = scripted_length_profile(robot)
    walls, evals = [], 0
    for _ in range(repeat):
        start = time.perf_counter()
        simulator, _ = simulate_plant_only(
            robot, profile, DURATION_S, default_simulator_config()
        )
        walls.append(time.perf_counter() - start)
        evals = simulator.get_integrator().get_num_derivative_evaluations()
    wall = min(walls)
    return {
        "plant_sim_time_s": DURATION_S,
        "plant_wall_time_s": wall,
        "plant_real_time_factor": DURATION_S / wall,
        "plant_derivative_evaluations": evals,
        "integrator": "runge_kutta3, accuracy 1e-4, max step 10 ms",
    }


def run_benchmarks(repeat: int = 3, stream=print) -> dict:
    results = {
        "machine": {
            "processor": platform.processor() or platform.machine(),
            "system": platform.platform(),
        },
        "versions": versions(),
    }
    results.update(plant_real_time_factor(repeat))
    results.update(derivative_costs())
    results["empty_in_simulator_us_per_evaluation"] = empty_in_simulator_us()
    results["plant_in_simulator_us_per_evaluation"] = (
        1e6 * results["plant_wall_time_s"] / results["plant_derivative_evaluations"]
    )
    stream(f"machine: {results['machine']['system']}")
    v = results["versions"]
    stream(f"versions: python {v['python']}, drake {v['drake']}, numpy {v['numpy']}")
    stream(
        f"plant alone, {DURATION_S:.0f} s of the scripted profile: "
        f"{results['plant_wall_time_s']:.3f} s wall, "
        f"{results['plant_real_time_factor']:.1f}x real time, "
        f"{results['plant_derivative_evaluations']} derivative evaluations "
        f"({results['integrator']})"
    )
    stream(
        f"one derivative: plant {results['plant_derivative_us']:.1f} us, "
        f"empty Python LeafSystem {results['empty_leafsystem_derivative_us']:.1f} us "
        f"(ratio {results['plant_over_empty']:.1f}), direct calls"
    )
    stream(
        f"inside a Simulator, per evaluation: plant run "
        f"{results['plant_in_simulator_us_per_evaluation']:.1f} us, empty system "
        f"{results['empty_in_simulator_us_per_evaluation']:.1f} us"
    )
    return results
