"""--tension-management tca|tda|none: the scenario field,
its wiring in make_diagram, the TDA mode on E4, pretension "tda", the CLI
mapping and the report's side-by-side table."""

import numpy as np
import pytest

from cdpr_drake.assembly.closed_loop import initial_lengths, make_diagram
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.kinematics import cable_lengths
from cdpr_drake.model.scenario import (
    load_scenario,
    make_models,
    tension_management_overrides,
)
from cdpr_drake.model.tda import tension_distribution
from cdpr_drake.simulation.closed_loop import simulate


def _scenario(name="E4", *overrides):
    return load_scenario(name, ["record=false", *overrides])


@pytest.mark.parametrize(
    "override, field",
    [
        ("tension_management=tdx", "tension_management"),
        ("pretension=lp", "pretension"),
        ("tda.rate_hz=1000", "tda.rate_hz"),
        ("tda.k=-1", "tda.k"),
        ("tda.deadband_N=-0.1", "tda.deadband_N"),
    ],
)
def test_bad_tension_management_fields_are_refused(override, field):
    with pytest.raises(ConfigError, match=f"^{field}:"):
        _scenario("E4", override)


def test_tda_checks_against_the_robot():
    # ACROBOT's taut cables at 25 Hz: k below l / (EA T) ≈ 5e-3 m/(N s).
    with pytest.raises(ConfigError, match="^tda.k:"):
        _scenario("E4", "tension_management=tda", "tda.k=0.01")
    with pytest.raises(ConfigError, match="^tda.tau_ref_N:"):
        _scenario("E4", "tension_management=tda", "tda.tau_ref_N=100")
    with pytest.raises(ConfigError, match="^tda.tau_lb_N:"):
        _scenario("E4", "tension_management=tda", "tda.tau_lb_N=80")
    # The TDA's settings are not checked when it is not used.
    _scenario("E4", "tda.k=0.01")


def test_512_hz_tension_loop_fits_the_default_latency():
    s = _scenario("E4", "tca.rate_hz=512")
    assert s.latency_s / 2 < s.tension_period


def test_diagram_per_mode():
    names = {}
    for mode in ("tca", "tda", "none"):
        diagram, h = make_diagram(_scenario("E4", f"tension_management={mode}"))
        names[mode] = {s.get_name() for s in diagram.GetSystems()}
        assert (h.tda is not None) == (mode == "tda")
        assert (h.tca is None) == (mode == "tda")
        assert ("tension_desired" in h.loggers) == (mode == "tda")
    assert {"TensionDistribution", "TdaLengthCorrection"} <= names["tda"]
    assert "TensionCorrection" not in names["tda"]
    assert "TensionDistribution" not in names["tca"] | names["none"]
    _, h = make_diagram(_scenario("E4", "tension_management=none"))
    assert not h.tca.enabled


def test_none_equals_tca_disabled_bit_for_bit():
    a, _, _ = simulate(_scenario("E4", "tension_management=none", "duration_s=0.6"))
    b, _, _ = simulate(_scenario("E4", "tca.enabled=false", "duration_s=0.6"))
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    np.testing.assert_array_equal(a["cable_velocity_tca"], 0.0)


@pytest.fixture(scope="module")
def e4_tda():
    return simulate(_scenario("E4", "tension_management=tda"))


def test_tda_mode_brings_c1_c2_back_on_e4(e4_tda):
    """4 cm slack on C1/C2: the TDA asks them for a few N, the correction
    shortens them, both pass τ_t within 2 s and stay taut, the servo
    converges and the tensions end near the TDA's."""
    signals, outcome, h = e4_tda
    assert outcome["status"] == "ok" and outcome["converged"]
    t, tau = signals["t"], signals["tension_measured"]
    tau_t = 1.0
    assert np.all(tau[0, :2] < tau_t)
    for c in (0, 1):
        low = np.flatnonzero(tau[:, c] < tau_t)
        assert t[low[-1]] < 2.0, f"C{c + 1}"
    dl = signals["cable_velocity_tca"]
    assert np.any(dl[:, :2] < 0.0) and np.any(dl > 0.0)  # it acts both ways
    tau_d = signals["tension_desired"]
    assert np.all(np.isfinite(tau_d[-1]))
    np.testing.assert_allclose(tau[-1], tau_d[-1], atol=1.5)
    assert signals["tension_true"].max() < h.models.true_robot.max_tension
    assert np.all(signals["n_taut"][-25:] == 8)


def test_pretension_tda_takes_the_tdas_tensions():
    s = _scenario("cube_E4", "pretension=tda", "tda.tau_ref_N=60", "slack_m=0")
    robot = make_models(s).true_robot
    X = s.initial_pose.to_rigid_transform()
    l = initial_lengths(s, robot)
    tau = robot.EA * (cable_lengths(robot, X) - l) / l
    expected = tension_distribution(robot, X, s.pretension_min_N, tau_ref=60.0)
    np.testing.assert_allclose(tau, expected, rtol=1e-9)
    # The max-min LP instead drives a cable to the 200 N limit.
    s.pretension = "maxmin"
    l = initial_lengths(s, robot)
    tau = robot.EA * (cable_lengths(robot, X) - l) / l
    assert tau.max() == pytest.approx(robot.max_tension, rel=1e-6)


def test_cube_with_tda_pretension_stays_taut_at_its_default_reference():
    """What pretension "tda" does on the cube with 4 cm of slack (see the
    README): at the default reference (the middle of [10, 200] N)
    the platform takes up the slack by sagging and C1/C2 stay above τ_t,
    and the TCA run converges within the limits."""
    signals, outcome, h = simulate(_scenario("cube_E4", "pretension=tda"))
    assert outcome["status"] == "ok" and outcome["converged"]
    tau = signals["tension_true"]
    assert tau[0, :2].min() > 10.0
    assert tau.max() < h.models.true_robot.max_tension


def test_cli_mapping():
    assert tension_management_overrides(None) == []
    assert tension_management_overrides("tca") == [
        "tension_management=tca",
        "tca.enabled=true",
    ]
    assert tension_management_overrides("tda") == ["tension_management=tda"]
    # --tension-management tca switches the TCA of E3 on: E3 becomes E4.
    s = _scenario("E3", *tension_management_overrides("tca"))
    assert s.tca_active
    assert not _scenario("E4", *tension_management_overrides("none")).tca_active


def test_cli_run_with_tda(tmp_path):
    from cdpr_drake.cli import main

    out = tmp_path / "run"
    args = ["run", "E4", "--tension-management", "tda", "--duration", "0.5"]
    assert main([*args, "--no-record", "--out", str(out)]) == 0
    from cdpr_drake.simulation.run_dir import read_run

    meta, s = read_run(out)
    assert meta["scenario"]["tension_management"] == "tda"
    assert "tension_desired" in s
    with pytest.raises(SystemExit) as e:  # argparse's choices
        main(["run", "E4", "--tension-management", "tdx"])
    assert e.value.code == 2


def test_comparison_table_from_runs(tmp_path):
    """The side-by-side section is built from the run directories: 1 s runs
    of E4 and E6 under each mode."""
    from analysis.tension_management import (
        MODES,
        comparison_metrics,
        comparison_section,
        run_comparison,
    )

    metas = run_comparison(tmp_path, ["record=false", "duration_s=1.0"], jobs=2)
    assert set(metas) == set(MODES)
    table = comparison_metrics(tmp_path)
    assert set(table) == set(MODES)
    text = comparison_section(tmp_path)
    assert "| metric | 4 cm: none (= E3) | 4 cm: tca | 4 cm: tda |" in text
    # Recovery is computed, never written in: E4 with TCA recovers, none not.
    e4 = {mode: table[mode]["E4"] for mode in MODES}
    assert e4["none"]["slack_recovery_time_s"]["C1"] is None
    assert e4["tca"]["slack_recovery_time_s"]["C2"] is not None
    assert (tmp_path / "tension_management" / "summary.json").exists()
