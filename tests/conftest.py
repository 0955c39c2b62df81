"""Fixtures used across the suite: the default robot, the E4 scenario and its
models, and one short E4 run shared by the whole session.

The robot is frozen and shared; a scenario is a mutable dataclass, so each
test gets its own. The short run is simulated once, on first use, and read
back from its run directory; a test must not change what it returns.
"""

import dataclasses
from pathlib import Path

import pytest

from cdpr_drake.model.robot import Robot, load_robot
from cdpr_drake.model.scenario import Models, Scenario, load_scenario, make_models
from cdpr_drake.simulation.closed_loop import run
from cdpr_drake.simulation.run_dir import read_run

# Long enough for C1/C2 to start slack, for Π > 0 to be lost and regained
# and for C1/C2 to be pulled taut again by TCA; short enough to run in ~1 s.
SHORT_E4_OVERRIDES = ("duration_s=1.5", "record=false")


@dataclasses.dataclass(frozen=True)
class ShortRun:
    """A finished run: its directory, the scenario it ran, its models (the
    true and nominal ones) and what read_run gives back."""

    path: Path
    scenario: Scenario
    models: Models
    meta: dict
    signals: dict


@pytest.fixture(scope="session")
def robot() -> Robot:
    """The default robot (ACROBOT)."""
    return load_robot()


@pytest.fixture
def e4_scenario() -> Scenario:
    """The E4 scenario as shipped (TCA, 4 cm slack on C1/C2), fresh per test."""
    return load_scenario("E4")


@pytest.fixture
def e4_models(e4_scenario) -> Models:
    """The true and nominal models of E4 (its seeded model errors)."""
    return make_models(e4_scenario)


@pytest.fixture(scope="session")
def short_e4_run(tmp_path_factory) -> ShortRun:
    """E4 for 1.5 s, run into a run directory once per session."""
    scenario = load_scenario("E4", list(SHORT_E4_OVERRIDES))
    path = tmp_path_factory.mktemp("short_e4") / "E4"
    run(scenario, path)
    meta, signals = read_run(path)
    return ShortRun(path, scenario, make_models(scenario), meta, signals)
