"""The reference of every YAML field (docs/fields.md), generated from the
schemas: `python -m analysis.field_reference` writes it, `--check` says
whether it is out of date (tests/analysis/test_field_reference.py fails
then).

For each file a user writes (a scenario, a tracking scenario, a robot, a
fault list, a sweep spec, the plant demo's settings) every field, nested
ones as dotted keys (`camera.intrinsics.fx`, `faults[].t_start`), with:

- its type and default, from the schema dataclass and its default instance;
- its unit, from the field's name (the code names units as suffixes:
  `_s`, `_m`, `_N`, `_hz`, `_deg`, `_px`, `_m_per_s`, ...; UNITS);
- its bounds, read from the validators' code: the checks each config's
  `validate` (or a function taking the config) applies to the field
  (positive_number, non_negative_number, whole_number, one_of, random_seed,
  finite_number, and model/limits.py's bounds with their numbers);
- what it is, from the comment above the field in the schema's source.
"""

import ast
import dataclasses
import functools
import importlib
import inspect
import io
import math
import operator
import sys
import tokenize
import types
import typing
from pathlib import Path

from pydrake.systems.analysis import SimulatorConfig

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "fields.md"

# The modules whose validators are read for bounds.
VALIDATOR_MODULES = (
    "cdpr_drake.model.scenario",
    "cdpr_drake.model.robot",
    "cdpr_drake.model.camera",
    "cdpr_drake.model.control",
    "cdpr_drake.model.faults",
    "cdpr_drake.model.pose",
    "cdpr_drake.model.tracking",
    "cdpr_drake.assembly.plant_demo",
    "analysis.sweep",
)

# Units by the end of a field's name, the longest first.
UNITS = (
    ("_Ns_per_m", "N·s/m"),
    ("_kg_per_m", "kg/m"),
    ("_m_per_s2", "m/s²"),
    ("_m_per_s", "m/s"),
    ("_rad_per_s", "rad/s"),
    ("_deg", "deg"),
    ("_hz", "Hz"),
    ("_kg", "kg"),
    ("_px", "px"),
    ("_N", "N"),
    ("_m", "m"),
    ("_s", "s"),
)

# Units of fields whose names carry none.
NAMED_UNITS = {
    "fx": "px",
    "fy": "px",
    "cx": "px",
    "cy": "px",
    "width": "px",
    "height": "px",
    "xyz": "m",
    "exit_points_W": "m",
    "anchor_points_P": "m",
    "com_P": "m",
    "inertia_P_about_com": "kg·m²",
    "pulley_axis_W": "(unit vector)",
    "pulley_fixed_point_W": "m",
    "fixed_location_W": "m",
    "cable_entry_vector_W": "(unit vector)",
    "center_xy": "m",
    "max_step_size": "s",
    "start_time": "s",
    "t_start": "s",
    "t_end": "s",
    "value": "N",
    "k_c": "m/(N·s)",
}

# Drake's SimulatorConfig is a C++ struct: what its fields are.
SIMULATOR_FIELDS = {
    "integration_scheme": "the integrator (Drake's names: runge_kutta3, ...)",
    "max_step_size": "the largest step the integrator takes",
    "accuracy": "the error control's target accuracy",
    "use_error_control": "error-controlled steps (false: fixed steps)",
    "start_time": "the simulation's start time",
    "target_realtime_rate": "pace the run at this multiple of real time (0: "
    "as fast as it goes)",
}


@dataclasses.dataclass
class Field:
    key: str
    type: str
    unit: str
    default: str
    bounds: str
    about: str


# --- schema walk --------------------------------------------------------------


def _fields_of(schema):
    """[(name, type)] of a dataclass or a Drake struct bound with __fields__."""
    if dataclasses.is_dataclass(schema):
        hints = typing.get_type_hints(schema)
        return [(f.name, hints.get(f.name, f.type)) for f in dataclasses.fields(schema)]
    return [(f.name, f.type) for f in schema.__fields__]


def _is_schema(t) -> bool:
    return isinstance(t, type) and (
        dataclasses.is_dataclass(t) or hasattr(t, "__fields__")
    )


def _unwrap(t):
    """(inner type, optional, in a list)."""
    optional = False
    args = typing.get_args(t)
    if typing.get_origin(t) in (typing.Union, types.UnionType) and type(None) in args:
        rest = [a for a in args if a is not type(None)]
        optional = True
        t = rest[0] if len(rest) == 1 else functools.reduce(operator.or_, rest)
    if typing.get_origin(t) is list and _is_schema(typing.get_args(t)[0]):
        return typing.get_args(t)[0], optional, True
    return t, optional, False


def _type_name(t) -> str:
    origin, args = typing.get_origin(t), typing.get_args(t)
    if origin in (typing.Union, types.UnionType):
        names = [_type_name(a) for a in args]
        if "null" in names:
            names = [n for n in names if n != "null"] + ["null"]
        if len(names) > 3:
            return "number or distribution"
        return " or ".join(names)
    if origin is list:
        return f"list of {_type_name(args[0])}" if args else "list"
    if t is type(None):
        return "null"
    if t is float:
        return "number"
    if t is int:
        return "whole number"
    if t is bool:
        return "true/false"
    if t is str:
        return "text"
    if _is_schema(t):
        return f"!{t.__name__}" if t.__module__.startswith("pydrake") else "mapping"
    return getattr(t, "__name__", str(t))


def _yaml(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "inf" if math.isinf(value) else _num(value)
    if isinstance(value, int | str):
        return repr(value) if isinstance(value, str) else str(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_yaml(v) for v in value) + "]"
    if hasattr(value, "__fields__"):  # a Drake schema value (a distribution)
        inner = ", ".join(
            f"{f.name}: {_yaml(getattr(value, f.name))}" for f in value.__fields__
        )
        return f"!{type(value).__name__} {{{inner}}}"
    if hasattr(value, "tolist"):
        return _yaml(value.tolist())
    return str(value)


def _unit(name: str) -> str:
    if name in NAMED_UNITS:
        return NAMED_UNITS[name]
    for suffix, unit in UNITS:
        if name.endswith(suffix):
            return unit
    return ""


def walk(schema, prefix="", default=None, comments=None, bounds=None):
    """The fields of `schema` (Field rows), nested schemas flattened."""
    comments = comments if comments is not None else field_comments()
    bounds = bounds if bounds is not None else field_bounds()
    default = schema() if default is None else default
    rows = []
    for name, t in _fields_of(schema):
        inner, optional, listed = _unwrap(t)
        key = prefix + name
        value = getattr(default, name, None)
        about = comments.get((schema.__name__, name), "")
        if schema is SimulatorConfig:
            about = SIMULATOR_FIELDS.get(name, "")
        bound = "; ".join(bounds.get((schema.__name__, name), []))
        if _is_schema(inner) and not inner.__module__.startswith("pydrake.common"):
            shown = "list of mappings" if listed else "mapping"
            if optional:
                shown += " or null"
            rows.append(
                Field(key, shown, "", _yaml(value) if value is None else "", "", about)
            )
            if listed:
                nested = inner()
                rows += walk(inner, f"{key}[].", nested, comments, bounds)
            else:
                nested = value if value is not None else inner()
                rows += walk(inner, f"{key}.", nested, comments, bounds)
            continue
        rows.append(Field(key, _type_name(t), _unit(name), _yaml(value), bound, about))
    return rows


# --- comments -----------------------------------------------------------------


def _class_comments(cls) -> dict:
    """{field: the comment lines right above it, or on its line}."""
    try:
        source = inspect.getsource(cls)
    except (OSError, TypeError):
        return {}
    lines = source.splitlines()
    comments = {}
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            comments[tok.start[0]] = tok.string.lstrip("#").strip()
    body = ast.parse(_dedent(source))
    out = {}
    for node in body.body[0].body:
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            line = node.lineno
            above = []
            k = line - 1
            while k in comments and lines[k - 1].strip().startswith("#"):
                above.insert(0, comments[k])
                k -= 1
            if line in comments and not lines[line - 1].strip().startswith("#"):
                above.append(comments[line])
            end = getattr(node, "end_lineno", line)
            if end != line and end in comments:
                above.append(comments[end])
            if above:
                out[node.target.id] = " ".join(above)
    return out


def _dedent(source: str) -> str:
    lines = source.splitlines()
    indent = len(lines[0]) - len(lines[0].lstrip())
    return "\n".join(line[indent:] for line in lines)


def field_comments() -> dict:
    """{(class name, field): comment} of every schema class of the modules."""
    out = {}
    for module in VALIDATOR_MODULES:
        m = importlib.import_module(module)
        for cls in vars(m).values():
            if inspect.isclass(cls) and dataclasses.is_dataclass(cls):
                if cls.__module__ == module:
                    for name, text in _class_comments(cls).items():
                        out[(cls.__name__, name)] = text
    return out


# --- bounds from the validators -----------------------------------------------


def _call_name(node) -> str | None:
    f = node.func
    if isinstance(f, ast.Name):
        return f.id
    if isinstance(f, ast.Attribute):
        return f.attr
    return None


def _value(node, namespace):
    try:
        return eval(compile(ast.Expression(node), "<bound>", "eval"), namespace)
    except Exception:  # noqa: BLE001 (not a constant: no bound shown)
        return None


def _num(x) -> str:
    """A number as YAML takes it: 1e6, 0.0001, 25."""
    if not isinstance(x, float):
        return str(x)
    text = f"{x:g}"
    return text.replace("e+0", "e").replace("e+", "e").replace("e-0", "e-")


def _rules(call, namespace, limits) -> list[tuple[int, str]]:
    """[(argument index, bound text)] of one validator call."""
    name = _call_name(call)
    args = call.args
    kw = {k.arg: k.value for k in call.keywords}

    def arg(i, key=None):
        if key in kw:
            return _value(kw[key], namespace)
        return _value(args[i], namespace) if len(args) > i else None

    if name == "positive_number":
        return [(0, "> 0" + (", or .inf" if arg(2, "allow_infinity") else ""))]
    if name == "non_negative_number":
        return [(0, "≥ 0")]
    if name == "whole_number":
        low = arg(2, "minimum")
        return [(0, "whole number" + (f" ≥ {low}" if low is not None else ""))]
    if name == "finite_number":
        return [(0, "finite")]
    if name == "random_seed":
        return [(0, "whole number, 0 to 2³² − 1")]
    if name == "one_of":
        choices = arg(1)
        if choices is None:
            return []
        return [(0, "one of " + ", ".join(f"`{c}`" for c in choices))]
    if name == "at_most":
        return [(0, f"≤ {_num(arg(1))} {arg(3) or ''}".rstrip())]
    if name == "rate_at_most":
        return [(0, f"≤ {_num(arg(1))} Hz")]
    if name == "tag_id":
        return [(0, f"0 to {limits.TAG_36H11_IDS - 1} (AprilTag 36h11)")]
    if name == "image_side":
        return [(0, f"≤ {limits.MAX_IMAGE_PX}")]
    if name == "focal_length":
        lo, hi = limits.FIELD_OF_VIEW_DEG
        return [(0, f"a field of view of {lo:g} to {hi:g} deg")]
    if name == "plain_name":
        return [(0, "a plain name (no path)")]
    if name == "winch_time_constant":
        return [(0, f"0, or ≥ {1.0 / limits.MAX_MODE_RATE_PER_S:g}")]
    if name == "simulator_step":
        lo, hi = limits.ACCURACY_RANGE
        return [(0, f"≥ {limits.MIN_MAX_STEP_S:g}"), (1, f"{lo:g} to {hi:g}")]
    return []


def _compare_rule(node, namespace) -> tuple[ast.AST, str] | None:
    """(subject, text) of `if subject < LIMIT: raise ...` style checks on a
    model/limits.py constant."""
    if not (isinstance(node, ast.Compare) and len(node.ops) == 1):
        return None
    right = node.comparators[0]
    if "limits" not in ast.unparse(right):
        return None
    value = _value(right, namespace)
    if not isinstance(value, int | float):
        return None
    text = {ast.Lt: "≥", ast.LtE: ">", ast.Gt: "≤", ast.GtE: "<"}.get(type(node.ops[0]))
    return (node.left, f"{text} {_num(value)}") if text else None


def field_bounds() -> dict:
    """{(class name, field): [bound texts]} read from the validators: in a
    method of class C the subject `self.X` is C's field X; in a function,
    `p.X` where the parameter p is annotated with the class; a local set
    from a check of a field (`width = whole_number(self.width, ...)`)
    stands for that field in later checks."""
    from cdpr_drake.model import limits

    out: dict = {}
    for module in VALIDATOR_MODULES:
        m = importlib.import_module(module)
        namespace = dict(vars(m))
        tree = ast.parse(inspect.getsource(m))
        classes = {n.name: n for n in tree.body if isinstance(n, ast.ClassDef)}
        functions = [(None, n) for n in tree.body if isinstance(n, ast.FunctionDef)]
        for cname, cnode in classes.items():
            functions += [
                (cname, n) for n in cnode.body if isinstance(n, ast.FunctionDef)
            ]
        for cname, fn in functions:
            owner = {}
            if cname is not None and fn.args.args:
                owner[fn.args.args[0].arg] = cname
            for a in fn.args.args:
                if isinstance(a.annotation, ast.Name):
                    owner[a.arg] = a.annotation.id
            local = {}

            def subject(node, owner=owner, local=local):
                if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
                    if node.value.id in owner:
                        return owner[node.value.id], node.attr
                if isinstance(node, ast.Name):
                    return local.get(node.id)
                if isinstance(node, ast.Call) and node.args:
                    # A check of a check: at_most(positive_number(self.x), ...)
                    return subject(node.args[0])
                return None

            for node in ast.walk(fn):
                if isinstance(node, ast.Assign) and isinstance(node.value, ast.Call):
                    if node.value.args and len(node.targets) == 1:
                        target = node.targets[0]
                        s = subject(node.value.args[0])
                        if s is not None and isinstance(target, ast.Name):
                            local[target.id] = s
            for node in ast.walk(fn):
                found = []
                if isinstance(node, ast.Call):
                    for i, text in _rules(node, namespace, limits):
                        if len(node.args) > i:
                            found.append((subject(node.args[i]), text))
                compare = _compare_rule(node, namespace)
                if compare is not None:
                    found.append((subject(compare[0]), compare[1]))
                for s, text in found:
                    if s is not None and text not in out.setdefault(s, []):
                        out[s].append(text)
    return out


# --- the page -----------------------------------------------------------------


def files():
    """(title, how it is used, rows) of each file a user writes."""
    from analysis.check import FaultList
    from analysis.sweep import SweepSpec
    from cdpr_drake.assembly.plant_demo import PlantDemoConfig
    from cdpr_drake.model.robot import RobotConfig
    from cdpr_drake.model.scenario import Scenario
    from cdpr_drake.model.tracking import TrackingScenario

    comments, bounds = field_comments(), field_bounds()
    scenario_keys = {f.name for f in dataclasses.fields(Scenario)}
    tracking = [
        row
        for row in walk(TrackingScenario, "", None, comments, bounds)
        if row.key.split(".")[0].split("[")[0] not in scenario_keys
    ]
    return [
        (
            "Scenario",
            "A closed-loop run: `cdpr-drake run FILE`, `run E4 --set KEY=VALUE`; "
            "the built-in ones are cdpr_drake/scenarios/*.yaml.",
            walk(Scenario, "", None, comments, bounds),
        ),
        (
            "Tracking scenario",
            "`cdpr-drake tracking --scenario-file FILE`: every field of a "
            "scenario, and these.",
            tracking,
        ),
        (
            "Robot",
            "A robot file (`robot: FILE` in a scenario, `--robot FILE`); the "
            "built-in ones are cdpr_drake/robots/*.yaml.",
            walk(RobotConfig, "", None, comments, bounds),
        ),
        (
            "Fault list",
            "A scenario's `faults:` (or a file of them for `cdpr-drake check`); "
            "each kind uses some of the fields (cdpr_drake.model.faults).",
            walk(FaultList, "", None, comments, bounds),
        ),
        (
            "Sweep spec",
            "`cdpr-drake sweep FILE`; the packaged ones are analysis/sweeps/*.yaml.",
            walk(SweepSpec, "", None, comments, bounds),
        ),
        (
            "Plant demo",
            "`cdpr-drake plant-demo --set KEY=VALUE`.",
            walk(PlantDemoConfig, "", None, comments, bounds),
        ),
    ]


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def render() -> str:
    """docs/fields.md's text."""
    out = [
        "# YAML fields",
        "",
        "Every field of the files cdpr-drake reads, with its unit, its default",
        "and its bounds. Generated from the schemas and their validators by",
        "`python -m analysis.field_reference` (do not edit by hand; a test",
        "fails when it is out of date). `cdpr-drake check FILE` validates a",
        "file against these without running it. Nested fields are dotted keys,",
        "as `--set` takes them; `[]` is each item of a list. A number may be",
        "written `2.0e5` or `2e5`. Bounds not listed are checked where the",
        "fields meet (the robot against its cables, the goal in the camera's",
        "view, ...): the message names the field.",
        "",
    ]
    for title, usage, rows in files():
        out += [f"## {title}", "", usage, ""]
        out += [
            "| field | type | unit | default | bounds | what it is |",
            "|---|---|---|---|---|---|",
        ]
        for r in rows:
            cells = [f"`{r.key}`", r.type, r.unit, r.default, r.bounds, r.about]
            out.append("| " + " | ".join(_cell(c) for c in cells) + " |")
        out.append("")
    return "\n".join(out)


def all_keys() -> list[str]:
    """Every dotted key of every file (for the test)."""
    return [r.key for _, _, rows in files() for r in rows]


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    text = render()
    if "--check" in argv:
        current = OUT.read_text(encoding="utf-8") if OUT.exists() else ""
        if current != text:
            print(f"{OUT} is out of date: python -m analysis.field_reference")
            return 1
        return 0
    OUT.write_text(text, encoding="utf-8")
    print(f"field reference: {len(all_keys())} fields -> {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
