"""analysis/as_built.py: the README's table of the robot as built."""

from analysis.as_built import PLAN, ROWS, table
from cdpr_drake.model.scenario import load_scenario


def test_every_run_of_the_plan_is_a_valid_scenario_with_its_truth():
    for scenario, overrides in PLAN.values():
        s = load_scenario(scenario, list(overrides))
        if overrides:
            assert s.robot_overrides, scenario


def test_the_table_has_a_row_per_comparison_in_millimetres_and_newtons():
    summaries = {
        name: {
            "goal_error_m": 0.001 * k,
            "estimate_error_m": 0.002,
            "peak_tension_N": 10.0 + k,
            "recovery_s": {"C1": 1.2} if k % 2 else {},
        }
        for k, name in enumerate(PLAN)
    }
    lines = table(summaries).splitlines()
    assert len(lines) == 2 + len(ROWS)
    assert lines[2].startswith(
        "| E1 paper model / as built | 0.00 / 1.00 mm | 2.0 / 2.0 mm"
    )
    assert "none / C1 1.20 s" in lines[2]
