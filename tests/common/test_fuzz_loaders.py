"""A hypothesis fuzz of every loader of the program's input files: the
scenario, the robot, the fault list (a scenario's `faults`), the sweep spec
and CASPR XML. The documents are small and built from the format's own
parts: YAML anchors, aliases (undefined, recursive, and nested past the
node limit), merge keys, tags (the schema's own and others), duplicate keys
and deep nesting; XML DOCTYPEs, entity declarations and references, CDATA,
comments and declared encodings; then byte order marks, NUL and bytes that
are not UTF-8, or a cut. A loader returns its value or raises ConfigError
with one line, and nothing else; an example that has not ended after
HANG_S seconds fails the test (a guard against a hang, not a measure of
speed: the documents take milliseconds)."""

import contextlib
import dataclasses
import functools
import signal
import typing
import xml.etree.ElementTree as ElementTree
from importlib import resources

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from analysis.sweep import SweepSpec, load_spec
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.common.safe_load import parse_xml
from cdpr_drake.model.faults import KINDS, FaultConfig
from cdpr_drake.model.robot import Robot, RobotConfig, load_robot
from cdpr_drake.model.scenario import Scenario, load_scenario

HANG_S = 20
FUZZ = settings(
    max_examples=500,
    deadline=5000,  # ms: generous, the hang guard is HANG_S
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


class Hang(Exception):
    """An example that did not end within HANG_S."""


@contextlib.contextmanager
def _hang_guard():
    def on_alarm(signum, frame):
        raise Hang(f"no result after {HANG_S} s")

    previous = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, HANG_S)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _returns_or_refuses(load, kind):
    with _hang_guard():
        try:
            value = load()
        except ConfigError as e:
            message = str(e)
            assert message.strip() and "\n" not in message, message
            return
    assert isinstance(value, kind), value


def _field_names(schema, seen=None) -> set[str]:
    """The field names of a dataclass schema and of every one nested in it."""
    seen = set() if seen is None else seen
    names = set()
    todo = [schema]
    while todo:
        t = todo.pop()
        if t in seen:
            continue
        seen.add(t)
        if dataclasses.is_dataclass(t):
            hints = typing.get_type_hints(t)
            names.update(hints)
            todo.extend(hints.values())
        todo.extend(typing.get_args(t))
    return names


# YAML.


def _keys(schema) -> tuple[str, ...]:
    return tuple(sorted(f.name for f in dataclasses.fields(schema)))


SCENARIO_KEYS = _keys(Scenario)
ROBOT_KEYS = _keys(RobotConfig)
FAULT_KEYS = _keys(FaultConfig)
SWEEP_KEYS = _keys(SweepSpec)
NESTED_KEYS = tuple(
    sorted(_field_names(Scenario) | _field_names(RobotConfig) | _field_names(SweepSpec))
) + ("mean", "stddev", "min", "max", "values", "value", "bogus", "<<", "_x")

PLAIN = [
    "0",
    "1",
    "-1",
    "2.5",
    "1e6",
    "1.0e+6",
    "0x1F",
    "0o17",
    "1_000",
    ".nan",
    ".inf",
    "-.inf",
    "~",
    "null",
    "true",
    "yes",
    "off",
    "E4",
    "acrobot",
    "cube_E4",
    "geometric",
    "rendered",
    "tca",
    "/dev/zero",
    "robots/none.yaml",
    "2001-12-14",
    "''",
    '"\\0\\x00\\u2028"',
    "'it''s'",
    "|\n  block\n",
    *KINDS,
]
TAGS = [
    "!Gaussian",
    "!Uniform",
    "!UniformDiscrete",
    "!Deterministic",
    "!GaussianVector",
    "!Foo",
    "!",
    "!!int",
    "!!str",
    "!!float",
    "!!bool",
    "!!null",
    "!!binary",
    "!!set",
    "!!omap",
    "!!timestamp",
    "!!python/object:os.system",
    "!!python/name:builtins.eval",
    "!<tag:yaml.org,2002:map>",
]
DISTRIBUTIONS = [
    "!Gaussian {mean: 1.0, stddev: 0.05}",
    "!Uniform {min: 0.9, max: 1.1}",
    "!UniformDiscrete {values: [1, 2]}",
    "!Deterministic {value: 1.0}",
    "!Gaussian {mean: 0, stddev: -1}",
    "!Uniform {min: 2, max: 1}",
    "!Gaussian [1, 2]",
    "!Gaussian 1.0",
]


@functools.cache
def _integers(low: int, high: int):
    return st.integers(low, high)


@functools.cache
def _sampled(options: tuple):
    return st.sampled_from(options)


# Strategies are made once: making them in every draw costs more than the
# loaders take.
def _number(draw, low: int, high: int) -> int:
    return draw(_integers(low, high))


def _pick(draw, options):
    return options[_number(draw, 0, len(options) - 1)]


SCALARS = st.one_of(
    st.sampled_from(PLAIN),
    st.floats(allow_nan=False).map(repr),
    st.integers(-(2**40), 2**40).map(str),
    st.text(max_size=6).map(lambda s: '"' + s.replace('"', "").replace("\\", "") + '"'),
)


def _yaml_value(draw, keys, anchors, depth=0) -> str:
    """A flow-style YAML value (a scalar, list, mapping or alias), perhaps
    anchored or tagged. `anchors` holds the names defined so far, those of
    the nodes still open included (their aliases are recursive)."""
    prefix = ""
    if _number(draw, 0, 5) == 0:
        name = f"a{len(anchors)}"
        anchors.append(name)
        prefix += f"&{name} "
    if _number(draw, 0, 7) == 0:
        prefix += _pick(draw, TAGS) + " "
    kind = _number(draw, 0, 9) if depth < 4 else 0
    if kind <= 3:
        return prefix + draw(SCALARS)
    if kind <= 5:
        items = [
            _yaml_value(draw, keys, anchors, depth + 1)
            for _ in range(_number(draw, 0, 4))
        ]
        return prefix + "[" + ", ".join(items) + "]"
    if kind <= 7:
        pairs = [
            f"{_pick(draw, keys)}: {_yaml_value(draw, keys, anchors, depth + 1)}"
            for _ in range(_number(draw, 0, 4))
        ]
        return prefix + "{" + ", ".join(pairs) + "}"
    if kind == 8:
        if anchors and _number(draw, 0, 4):
            return "*" + _pick(draw, anchors)
        return "*undefined"
    return prefix + _pick(draw, DISTRIBUTIONS)


def _laughs(levels: int, width: int) -> str:
    lines = [f"_l0: &l0 [{', '.join(['lol'] * width)}]"]
    for i in range(1, levels):
        lines.append(f"_l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * width)}]")
    return "\n".join(lines) + "\n"


@st.composite
def yaml_documents(draw, top_keys, keys):
    """A block-style mapping of `top_keys`, each a flow value (or a nested
    block mapping), with merge keys, duplicate keys, nested aliases (a
    billion laughs) and deep nesting now and then."""
    anchors: list[str] = []
    lines = []
    if _number(draw, 0, 9) == 0:
        levels, width = _number(draw, 2, 9), _number(draw, 2, 12)
        lines.append(_laughs(levels, width).rstrip())
        anchors += [f"l{i}" for i in range(levels)]
    top_keys = top_keys + ("<<", "_private", "bogus")
    used = set()
    for _ in range(_number(draw, 0, 6)):
        key = _pick(draw, top_keys)
        form = _number(draw, 0, 9)
        if key in used and form != 2:
            continue  # a key twice only now and then
        used.add(key)
        if form == 0:  # a nested block mapping, perhaps with a merge key
            lines.append(f"{key}:")
            for _ in range(_number(draw, 1, 3)):
                value = _yaml_value(draw, keys, anchors, 1)
                lines.append(f"  {_pick(draw, keys)}: {value}")
            if anchors and _number(draw, 0, 1):
                lines.append(f"  <<: *{_pick(draw, anchors)}")
        elif form == 1:  # deep nesting
            depth = _number(draw, 1, 60)
            lines.append(f"{key}: " + "[" * depth + "]" * depth)
        elif form == 2 and lines:  # a key again
            lines.append(lines[-1])
        else:
            lines.append(f"{key}: {_yaml_value(draw, keys, anchors)}")
    return "\n".join(lines) + "\n"


def _blocks(text: str) -> list[list[str]]:
    """The top-level entries of a block mapping, each with its lines."""
    blocks = []
    for line in text.splitlines():
        if line[:1] not in ("", " ", "#", "-"):
            blocks.append([line])
        elif blocks:
            blocks[-1].append(line)
    return blocks


@st.composite
def near_documents(draw, text, keys):
    """A shipped file with a few of its entries given another value (often
    an alias, a tag or a deep nesting), dropped or written twice, so that
    many documents reach the checks after parsing."""
    anchors: list[str] = []
    lines = []
    for block in _blocks(text):
        key = block[0].split(":", 1)[0]
        change = _number(draw, 0, 19)
        if change == 0:
            lines.append(f"{key}: {_yaml_value(draw, keys, anchors)}")
        elif change == 1:
            continue
        elif change == 2:
            lines += block + block
        else:
            anchor = f"k{len(anchors)}"
            if block[0].endswith(":") and _number(draw, 0, 7) == 0:
                anchors.append(anchor)  # its aliases may come later
                block = [f"{block[0]} &{anchor}"] + block[1:]
            lines += block
    if anchors and _number(draw, 0, 1):
        lines.append(f"_again: *{_pick(draw, anchors)}")
    return "\n".join(lines) + "\n"


def _shipped(package: str, name: str) -> str:
    return (resources.files(package) / name).read_text()


CUBE_E4 = _shipped("cdpr_drake", "scenarios/cube_E4.yaml")
ACROBOT = _shipped("cdpr_drake", "robots/acrobot.yaml")
SWEEP = _shipped("analysis", "sweeps/e4_kc_slack.yaml")
FAULT_VALUES = ("0", "1", "2", "9", "0.5", "-1", ".nan", "~")


@st.composite
def fault_lists(draw):
    """A scenario whose `faults` is a list of fault mappings, mostly of the
    right kinds and fields, block or flow style."""
    anchors: list[str] = []
    faults = []
    for _ in range(_number(draw, 0, 4)):
        fields = {"kind": _pick(draw, (*KINDS, "meteor"))}
        for _ in range(_number(draw, 0, 4)):
            key = _pick(draw, FAULT_KEYS + ("bogus",))
            if _number(draw, 0, 1):
                fields[key] = _pick(draw, FAULT_VALUES)
            else:
                fields[key] = _yaml_value(draw, FAULT_KEYS, anchors, 2)
        anchor = f" &f{len(faults)}" if _number(draw, 0, 1) else ""
        body = ", ".join(f"{k}: {v}" for k, v in fields.items())
        faults.append(f"  -{anchor} {{{body}}}")
    if faults and _number(draw, 0, 1):  # a fault again, through its alias
        faults.append(f"  - *f{_number(draw, 0, len(faults))}")
    if faults and _number(draw, 0, 3) == 0:
        faults.append("  - {<<: *f0, cable: 2}")
    if not faults:
        return _pick(draw, ("faults: []\n", "faults: ~\n", "faults: 3\n"))
    return "duration_s: 1.0\nfaults:\n" + "\n".join(faults) + "\n"


BOM = b"\xef\xbb\xbf"
NOT_UTF8 = (b"\xff", b"\xfe\xff", b"\xc3\x28", b"\xed\xa0\x80", b"\x80", b"\xf8\x88")


def _mangled(draw, data: bytes, text: str | None = None) -> bytes:
    """The document's bytes, perhaps with a byte order mark, NUL, bytes that
    are not UTF-8, in UTF-16 or UTF-32 (`text`, when given), or cut short."""
    how = _number(draw, 0, 9)
    if how == 0:
        return BOM + data
    if how == 1:
        at = _number(draw, 0, len(data))
        return data[:at] + b"\x00" + data[at:]
    if how == 2:
        at = _number(draw, 0, len(data))
        return data[:at] + _pick(draw, NOT_UTF8) + data[at:]
    if how == 3 and text is not None:
        return text.encode(_pick(draw, ("utf-16", "utf-16-le", "utf-32")))
    if how == 4:
        return data[: _number(draw, 0, len(data))]
    return data


@st.composite
def files(draw, documents):
    text = draw(documents)
    return _mangled(draw, text.encode(), text)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


def _write(folder, name, data: bytes):
    path = folder / name
    path.write_bytes(data)
    return str(path)


@FUZZ
@given(
    data=files(
        st.one_of(
            yaml_documents(SCENARIO_KEYS, NESTED_KEYS),
            near_documents(CUBE_E4, NESTED_KEYS),
        )
    )
)
def test_scenario_loader(folder, data):
    path = _write(folder, "scenario.yaml", data)
    _returns_or_refuses(lambda: load_scenario(path), Scenario)


@FUZZ
@given(data=files(fault_lists()))
def test_fault_list_loader(folder, data):
    path = _write(folder, "faults.yaml", data)
    _returns_or_refuses(lambda: load_scenario(path), Scenario)


@FUZZ
@given(
    data=files(
        st.one_of(
            yaml_documents(ROBOT_KEYS, NESTED_KEYS),
            near_documents(ACROBOT, NESTED_KEYS),
        )
    )
)
def test_robot_loader(folder, data):
    path = _write(folder, "robot.yaml", data)
    _returns_or_refuses(lambda: load_robot(path), Robot)


SWEEP_NESTED = NESTED_KEYS + ("key", "samples", "seed", "distribution")


@FUZZ
@given(
    data=files(
        st.one_of(
            yaml_documents(SWEEP_KEYS, SWEEP_NESTED),
            near_documents(SWEEP, SWEEP_NESTED),
        )
    )
)
def test_sweep_spec_loader(folder, data):
    path = _write(folder, "spec.yaml", data)
    _returns_or_refuses(lambda: load_spec(path), SweepSpec)


# XML.

XML_NAMES = [
    "cables",
    "cable_set",
    "cable_ideal",
    "properties",
    "force_min",
    "force_max",
    "attachments",
    "attachment",
    "frame",
    "location",
    "links",
    "link_rigid",
    "com_location",
    "mass",
    "inertia",
]
DOCTYPES = [
    "",
    '<!DOCTYPE cables SYSTEM "../../templates/cables.dtd">',
    '<!DOCTYPE links PUBLIC "-//caspr//links" "http://example.com/links.dtd">',
    "<!DOCTYPE cables [<!ELEMENT cables ANY><!ATTLIST cables a CDATA 'x'>]>",
    '<!DOCTYPE cables [<!ENTITY e "text">]>',
    '<!DOCTYPE cables [<!ENTITY e SYSTEM "file:///etc/passwd">]>',
    '<!DOCTYPE cables [<!ENTITY % p "x"> %p;]>',
    '<!DOCTYPE cables [<!ENTITY e SYSTEM "x.gif" NDATA gif>]>',
    '<!DOCTYPE cables SYSTEM "/dev/zero">',
    "<!DOCTYPE cables [<!ENTITY e '&#60;b/>'>]>",
]
REFERENCES = [
    "&amp;",
    "&lt;",
    "&quot;",
    "&#65;",
    "&#x3b1;",
    "&#0;",
    "&#xD800;",
    "&e;",
    "&lol9;",
    "&undefined;",
    "&",
    "%p;",
]
ENCODINGS = [
    (None, "utf-8"),
    ("UTF-8", "utf-8"),
    ("UTF-8", "utf-8-sig"),
    ("UTF-16", "utf-16"),
    ("UTF-16", "utf-8"),  # declared but not so
    ("ISO-8859-1", "latin-1"),
    ("latin-1", "latin-1"),
    ("windows-1252", "cp1252"),
    ("US-ASCII", "ascii"),
    ("shift_jis", "shift_jis"),
    ("bogus", "utf-8"),
]


def _xml_laughs(levels: int, width: int) -> str:
    entities = ['<!ENTITY lol0 "lol">']
    for i in range(1, levels):
        entities.append(f'<!ENTITY lol{i} "{f"&lol{i - 1};" * width}">')
    return f"<!DOCTYPE cables [{''.join(entities)}]>"


# Text that is mostly well-formed: a stray "<" or "&" is the references' job.
XML_TEXT = st.text(st.characters(exclude_characters="<&", codec="utf-8"), max_size=6)
XML_ATTRIBUTE_TEXT = st.one_of(XML_TEXT, XML_TEXT, st.sampled_from(REFERENCES))
XML_LITERALS = ("<![CDATA[&e; <x>]]>", "<!-- &e; -->", "<?pi &e; ?>")


def _xml_element(draw, depth=0) -> str:
    name = _pick(draw, XML_NAMES)
    attributes = ""
    for key in ("name", "id", "a")[: _number(draw, 0, 2)]:
        value = draw(XML_ATTRIBUTE_TEXT).replace('"', "")
        attributes += f' {key}="{value}"'
    parts = []
    for _ in range(_number(draw, 0, 3 if depth < 4 else 0)):
        form = _number(draw, 0, 7)
        if form == 0:
            parts.append(_pick(draw, REFERENCES))
        elif form == 1:
            parts.append(_pick(draw, XML_LITERALS))
        elif form == 2:
            parts.append(draw(XML_TEXT))
        else:
            parts.append(_xml_element(draw, depth + 1))
    if not parts and _number(draw, 0, 1):
        return f"<{name}{attributes}/>"
    closing = name if _number(draw, 0, 49) else "other"  # now and then, bad
    return f"<{name}{attributes}>{''.join(parts)}</{closing}>"


@st.composite
def xml_documents(draw):
    declared, codec = _pick(draw, ENCODINGS)
    head = ""
    if declared is not None or _number(draw, 0, 1):
        encoding = f' encoding="{declared}"' if declared else ""
        head = f'<?xml version="1.0"{encoding}?>\n'
    if _number(draw, 0, 9) == 0:
        doctype = _xml_laughs(_number(draw, 2, 9), _number(draw, 2, 10))
    else:
        doctype = _pick(draw, DOCTYPES)
    text = head + doctype + "\n" + _xml_element(draw)
    return _mangled(draw, text.encode(codec, errors="replace"))


@FUZZ
@given(data=xml_documents())
def test_xml_loader(folder, data):
    path = _write(folder, "model.xml", data)
    _returns_or_refuses(lambda: parse_xml(path, "caspr"), ElementTree.Element)
