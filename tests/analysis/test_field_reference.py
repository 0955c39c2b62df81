"""docs/fields.md is the field reference generated from the schemas: it is up
to date, it has a row for every field of every file a user writes (found
here by a walk of the dataclasses of its own), and the bounds it reads from
the validators are the ones they apply."""

import dataclasses
import types
import typing

from analysis import field_reference
from analysis.sweep import SweepSpec
from cdpr_drake.assembly.plant_demo import PlantDemoConfig
from cdpr_drake.model.faults import FaultConfig
from cdpr_drake.model.robot import RobotConfig
from cdpr_drake.model.scenario import Scenario
from cdpr_drake.model.tracking import TrackingScenario


def leaf_keys(schema, prefix=""):
    """Every dotted key of a dataclass schema (lists of dataclasses as
    key[].field), nested ones included."""
    keys = []
    hints = typing.get_type_hints(schema)
    for f in dataclasses.fields(schema):
        keys.append(prefix + f.name)
        t = hints[f.name]
        union = typing.get_origin(t) in (typing.Union, types.UnionType)
        inner = [a for a in typing.get_args(t) if a is not type(None)] if union else [t]
        for a in inner:
            if typing.get_origin(a) is list and typing.get_args(a):
                a = typing.get_args(a)[0]
                if dataclasses.is_dataclass(a):
                    keys += leaf_keys(a, f"{prefix}{f.name}[].")
            elif dataclasses.is_dataclass(a):
                keys += leaf_keys(a, f"{prefix}{f.name}.")
    return keys


def test_the_reference_is_up_to_date():
    text = field_reference.OUT.read_text(encoding="utf-8")
    assert text == field_reference.render(), (
        "docs/fields.md is out of date: python -m analysis.field_reference"
    )


def test_every_field_has_a_row():
    text = field_reference.OUT.read_text(encoding="utf-8")
    rows = {
        line.split("|")[1].strip().strip("`")
        for line in text.splitlines()
        if line.startswith("| `")
    }
    keys = (
        leaf_keys(Scenario)
        + leaf_keys(TrackingScenario)
        + leaf_keys(RobotConfig)
        + leaf_keys(SweepSpec)
        + [f"faults[].{k}" for k in leaf_keys(FaultConfig)]
        + leaf_keys(PlantDemoConfig)
    )
    missing = sorted(set(keys) - rows)
    assert not missing, f"not in docs/fields.md: {missing}"
    # Drake's SimulatorConfig (not a dataclass) too.
    assert {"simulator.max_step_size", "simulator.accuracy"} <= rows


def test_bounds_are_the_validators():
    rows = {}
    for _, _, table in field_reference.files():
        for r in table:
            rows.setdefault(r.key, r)  # the scenario's first, then the robot's
    assert rows["duration_s"].bounds == "≤ 1e6 s; > 0"
    assert rows["duration_s"].unit == "s" and rows["duration_s"].default == "10"
    assert rows["camera.tag_id"].bounds == "0 to 586 (AprilTag 36h11)"
    assert rows["servo.law"].bounds == "one of `2.5d`, `ibvs`, `pbvs`"
    assert rows["camera.intrinsics.width"].bounds == "whole number ≥ 1; ≤ 4096"
    assert rows["simulator.max_step_size"].bounds == "> 0; ≥ 0.0001"
    assert rows["max_tension_N"].bounds == "> 0" and rows["max_tension_N"].unit == "N"
    assert "Slack added at the initial pose" in rows["slack_cables"].about


def test_check_says_when_it_is_out_of_date(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(field_reference, "OUT", tmp_path / "fields.md")
    assert field_reference.main(["--check"]) == 1
    assert "out of date" in capsys.readouterr().out
    assert field_reference.main([]) == 0
    assert field_reference.main(["--check"]) == 0
