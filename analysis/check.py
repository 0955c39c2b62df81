"""`cdpr-drake check FILE`: validate a file the way a run would read it,
without simulating: a scenario (E1-E6-like), a tracking scenario, a robot,
a fault list, a sweep spec (every sample's scenario) or a CASPR model. Bad
input raises the same one-line ConfigError as the run would (exit status 2).

The kind is read from the file when not given (`detect_kind`): a folder or
an .xml file is a CASPR model; a YAML list of mappings with a `kind` is a
fault list (a scenario's `faults:` on their own); a mapping with a sweep
spec's `grid` or `monte_carlo` is a sweep; one with the robot's
`exit_points_W` is a robot; one with a tracking scenario's own fields
(`track`, `laps`, ...) is a tracking scenario; anything else is a scenario
(and refused as the run would refuse it).
"""

import dataclasses
from pathlib import Path

import yaml

from cdpr_drake.common.config import load_yaml
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.common.safe_load import read_text
from cdpr_drake.model.faults import FaultConfig, validate_faults
from cdpr_drake.model.scenario import Scenario

KINDS = ("scenario", "tracking", "robot", "faults", "sweep", "caspr")

# How each kind is named in a message.
KIND_NAMES = {
    "scenario": "scenario",
    "tracking": "tracking scenario",
    "robot": "robot",
    "faults": "fault list",
    "sweep": "sweep spec",
    "caspr": "CASPR model",
}


@dataclasses.dataclass
class FaultList:
    """A fault list file: `faults:` and the scenario's list of faults."""

    faults: list[FaultConfig] = dataclasses.field(default_factory=list)


def _tracking_only_fields() -> set:
    from cdpr_drake.model.tracking import TrackingScenario

    scenario = {f.name for f in dataclasses.fields(Scenario)}
    return {f.name for f in dataclasses.fields(TrackingScenario)} - scenario


def detect_kind(path: Path) -> str:
    """What `path` holds (module docstring), from its content."""
    if path.is_dir() or path.suffix.lower() == ".xml":
        return "caspr"
    text = read_text(path, "FILE")
    try:
        # The node tree only: no tag is constructed, no alias expanded.
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError:
        return "scenario"  # whose loader refuses it, as the run would
    if (
        isinstance(node, yaml.SequenceNode)
        and node.value
        and all(
            isinstance(item, yaml.MappingNode)
            and any(k.value == "kind" for k, _ in item.value)
            for item in node.value
        )
    ):
        return "faults"
    if not isinstance(node, yaml.MappingNode):
        return "scenario"
    keys = {k.value for k, _ in node.value if isinstance(k, yaml.ScalarNode)}
    if keys & {"grid", "monte_carlo"}:
        return "sweep"
    if "exit_points_W" in keys:
        return "robot"
    if keys & _tracking_only_fields():
        return "tracking"
    return "scenario"


def check_file(path, kind: str | None = None) -> tuple[str, str]:
    """(kind, summary) of a valid file; bad input raises ConfigError, one
    line naming the field. Nothing is simulated: a sweep's samples are made
    (each its scenario, validated) but not run."""
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"FILE: no such file: {path}")
    kind = detect_kind(path) if kind is None else kind
    if kind not in KINDS:
        raise ConfigError(f"--kind: expected one of {list(KINDS)}, got {kind!r}")
    if kind == "scenario":
        from cdpr_drake.model.scenario import load_scenario

        s = load_scenario(str(path))
        return kind, (
            f"{s.experiment}: robot {s.robot}, {s.duration_s:g} s, "
            f"{len(s.faults)} faults"
        )
    if kind == "tracking":
        from cdpr_drake.model.tracking import load_tracking_scenario

        s = load_tracking_scenario(str(path))
        laps = "no lap limit" if s.laps is None else f"{s.laps} laps"
        return kind, f"{s.experiment}: robot {s.robot}, {laps}"
    if kind in ("robot", "caspr"):
        from cdpr_drake.model.caspr import CASPR_PREFIX
        from cdpr_drake.model.scenario import load_robot_checked

        spec = str(path) if kind == "robot" else CASPR_PREFIX + str(path)
        r = load_robot_checked(spec)
        return kind, f"{r.name}: {r.num_cables} cables, {r.mass:g} kg"
    if kind == "faults":
        text = read_text(path, "faults")
        if detect_kind(path) == "faults":  # a bare list: the list of `faults:`
            text = "faults:\n" + "\n".join("  " + line for line in text.splitlines())
        faults = load_yaml(FaultList, text, "faults", source=path).faults
        validate_faults(faults, None)
        return kind, f"{len(faults)} faults"
    from analysis.sweep import load_spec, make_samples

    spec = load_spec(path)
    samples = make_samples(spec)
    return kind, f"{spec.name}: {len(samples)} samples of {spec.scenario}"
