"""The physics check of a run (simulation/check_physics.py and
`cdpr-drake check-physics`): a real run passes; runs made to break each
check fail it, with the command's exit status 1."""

import dataclasses
import json
import shutil

import numpy as np
import pytest

from cdpr_drake import cli
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.kinematics import pretensioned_lengths
from cdpr_drake.model.pose import pose_from_xyz_rxyz_deg
from cdpr_drake.simulation.check_physics import (
    check_balance,
    check_energy,
    check_physics,
    check_pushing,
)
from cdpr_drake.simulation.run_dir import read_run
from cdpr_drake.systems.plant import CablePlant, make_state


def _copy_run(short_e4_run, tmp_path, change=None):
    """The short E4 run copied, its signals changed by change(signals)."""
    path = tmp_path / "run"
    shutil.copytree(short_e4_run.path, path)
    if change is not None:
        _, signals = read_run(path)
        signals = {k: np.array(v) for k, v in signals.items()}
        change(signals)
        for f in path.glob("signals*"):
            if f.is_dir():
                shutil.rmtree(f)
            else:
                f.unlink()
        np.savez(path / "signals.npz", **signals)
    return path


def test_a_run_passes_every_check(short_e4_run):
    report = check_physics(short_e4_run.path)
    assert report.passed, report.lines()
    names = [c.name for c in report.checks]
    assert names == ["no cable pushes", "static balance at rest", "no energy created"]
    assert json.loads(json.dumps(report.to_dict()))["passed"] is True


def test_a_pushing_cable_fails(short_e4_run, tmp_path):
    def push(signals):
        signals["tension_true"][5, 2] = -3.0

    report = check_physics(_copy_run(short_e4_run, tmp_path, push))
    assert not report.passed
    (failed,) = [c for c in report.checks if not c.passed]
    assert failed.name == "no cable pushes" and failed.value == -3.0


def _at_rest(robot, lengths, X_WP, n=5):
    t = np.linspace(0.0, 0.4, n)
    x = np.tile(make_state(X_WP), (n, 1))
    return t, x, np.tile(lengths, (n, 1))


def test_cables_that_do_not_hold_the_platform_fail_the_balance(robot):
    X = pose_from_xyz_rxyz_deg([0.202, 0.118, 0.268], [-18.0, 10.0, 4.0])
    lengths, _ = pretensioned_lengths(robot, X, tau_min=1.0)
    plant = CablePlant(robot, as_built=True)
    assert check_balance(plant, *_at_rest(robot, lengths, X)).passed
    # 5 mm longer cables: the logged rest is not a balance.
    failed = check_balance(plant, *_at_rest(robot, lengths + 0.005, X))
    assert not failed.passed and failed.value > 0.1


def test_rest_needs_still_neighbours_and_balance_ignores_the_dampers(robot):
    """A sample two before one that moves is not at rest, though still
    itself (a mode faster than the log shows in no single sample): its
    lengths, which do not hold the platform, are not checked. At rest,
    the balance is of the static forces: a slow platform on stiff dampers
    still balances."""
    X = pose_from_xyz_rxyz_deg([0.202, 0.118, 0.268], [-18.0, 10.0, 4.0])
    lengths, _ = pretensioned_lengths(robot, X, tau_min=1.0)
    plant = CablePlant(robot, as_built=True)
    t, x, l = _at_rest(robot, lengths, X, n=13)
    l[2] += 0.005
    x[4, 10] = 2e-3
    check = check_balance(plant, t, x, l)
    assert check.passed and check.value < 1e-6, check.detail
    x[4, 10] = 0.0
    assert not check_balance(plant, t, x, l).passed
    damped = CablePlant(robot.with_changes(cable_damping_Ns_per_m=[2000.0]))
    t, x, l = _at_rest(robot, lengths, X, n=5)
    x[:, 10] = 5e-4  # 1 N of damping per cable, far above 1 % of m g
    assert check_balance(damped, t, x, l).passed


def test_a_plant_that_makes_energy_fails(robot):
    """Negative damping (which no robot file may give) pumps energy into a
    swinging platform: the energy's rate at fixed lengths is positive."""
    X = pose_from_xyz_rxyz_deg([0.202, 0.118, 0.268], [-18.0, 10.0, 4.0])
    lengths, _ = pretensioned_lengths(robot, X, tau_min=1.0)
    t = np.array([0.0, 0.1])
    x = np.array([make_state(X, [0.0, 0.0, 0.0, 0.05, -0.03, 0.02])] * 2)
    l = np.array([lengths] * 2)
    good = check_energy(CablePlant(robot), t, x, l)
    assert good.passed and good.value <= 0.0
    pumping = dataclasses.replace(robot, damping=-robot.damping)
    bad = check_energy(CablePlant(pumping), t, x, l)
    assert not bad.passed and bad.value > bad.limit > 0
    # The same on the robot-as-built law.
    assert not check_energy(CablePlant(pumping, as_built=True), t, x, l).passed


def test_pushing_check_reads_the_winch_end_too():
    signals = {
        "tension_true": np.array([[1.0, 2.0]]),
        "tension_winch": np.array([[1.0, -0.5]]),
    }
    check = check_pushing(signals)
    assert not check.passed and check.value == -0.5


def test_the_command_exits_0_1_and_2(short_e4_run, tmp_path, capsys):
    assert cli.main(["check-physics", str(short_e4_run.path)]) == 0
    assert "ok   no energy created" in capsys.readouterr().out

    def push(signals):
        signals["tension_true"][3, 0] = -1.0

    bad = _copy_run(short_e4_run, tmp_path, push)
    assert cli.main(["check-physics", str(bad), "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["passed"] is False
    assert cli.main(["check-physics", str(tmp_path / "nothing")]) == 2
    assert "not a run directory" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="not a run directory"):
        check_physics(tmp_path)
