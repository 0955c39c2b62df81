"""The safe loader (cdpr_drake.common.safe_load): what it refuses before
reading or building anything, and that the files the program ships and
writes still load."""

import dataclasses
import os
import threading

import pytest
from pydrake.common.schema import Gaussian
from pydrake.common.yaml import yaml_dump_typed

from analysis.sweep import GridAxis, SweepSpec, load_spec
from cdpr_drake.common.config import load_yaml, load_yaml_file
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.common.safe_load import (
    MAX_XML_BYTES,
    MAX_YAML_DEPTH,
    MAX_YAML_NODES,
    check_yaml,
    parse_xml,
    read_bytes,
    read_text,
    schema_tags,
)
from cdpr_drake.model.robot import load_robot
from cdpr_drake.model.scenario import Scenario, load_scenario

SCENARIO_TAGS = schema_tags(Scenario)


def _returns(call, seconds=30.0):
    """Runs `call` on a thread; what it returned or raised, or a failure if
    it is still running after `seconds` (a guard against a blocking read,
    not a measure of speed)."""
    outcome = {}

    def target():
        try:
            outcome["value"] = call()
        except BaseException as e:  # handed back to the test
            outcome["error"] = e

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), "the call blocked"
    return outcome


def _refused(call) -> str:
    with pytest.raises(ConfigError) as e:
        call()
    message = str(e.value)
    assert message and "\n" not in message
    return message


# Files.


def test_reads_a_regular_file(tmp_path):
    path = tmp_path / "a.yaml"
    path.write_bytes(b"\xef\xbb\xbfduration_s: 1.0\n")
    assert read_bytes(path, "scenario") == b"\xef\xbb\xbfduration_s: 1.0\n"
    assert read_text(path, "scenario") == "duration_s: 1.0\n"  # the BOM dropped


@pytest.mark.parametrize(
    "name, reason",
    [
        ("missing.yaml", "No such file or directory"),
        ("folder", "Is a directory"),
        ("/dev/zero", "not a regular file"),
        ("/dev/null", "not a regular file"),
    ],
)
def test_refuses_what_is_not_a_regular_file(tmp_path, name, reason):
    (tmp_path / "folder").mkdir()
    path = name if name.startswith("/") else str(tmp_path / name)
    message = _refused(lambda: read_text(path, "robot"))
    assert message == f"robot: cannot read file {path} ({reason})"


def test_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "robot.yaml"
    os.mkfifo(fifo)  # no writer: opening it for reading would block
    outcome = _returns(lambda: read_text(fifo, "robot"))
    assert isinstance(outcome.get("error"), ConfigError)
    assert str(outcome["error"]).endswith("(not a regular file)")


def test_the_size_limit(tmp_path):
    path = tmp_path / "big.yaml"
    path.write_bytes(b"#" * 100)
    assert len(read_bytes(path, "scenario", limit=100)) == 100
    message = _refused(lambda: read_bytes(path, "scenario", limit=99))
    assert message.endswith("(expected at most 99 bytes, got 100)")
    big = tmp_path / "big.xml"
    big.write_bytes(b"<r>" + b" " * MAX_XML_BYTES + b"</r>")
    assert "expected at most" in _refused(lambda: parse_xml(big, "robot"))


@pytest.mark.parametrize(
    "data, reason",
    [
        (b"\xff\xfe\x00 not text", "not UTF-8 text"),
        ("duration_s: 1\n".encode("utf-16"), "not UTF-8 text"),
        (b"duration_s: 1\x00\n", "not text: a NUL character at 13"),
    ],
)
def test_refuses_what_is_not_text(tmp_path, data, reason):
    path = tmp_path / "a.yaml"
    path.write_bytes(data)
    assert _refused(lambda: read_text(path, "scenario")).endswith(f"({reason})")


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads any file")
def test_refuses_an_unreadable_file(tmp_path):
    path = tmp_path / "secret.yaml"
    path.write_text("a: 1\n")
    path.chmod(0)
    assert _refused(lambda: read_text(path, "scenario")).endswith("(Permission denied)")


# YAML.


def _laughs(levels: int, width: int = 10) -> str:
    """A scenario whose last field expands to width**levels nodes."""
    lines = [f"_l0: &l0 [{', '.join(['lol'] * width)}]"]
    for i in range(1, levels):
        lines.append(f"_l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * width)}]")
    lines.append(f"slack_cables: *l{levels - 1}")
    return "\n".join(lines) + "\n"


def test_billion_laughs_is_refused_naming_the_anchor(tmp_path):
    path = tmp_path / "laughs.yaml"
    path.write_text(_laughs(9))  # 10**9 nodes once expanded
    message = _refused(lambda: load_scenario(str(path)))
    assert message.startswith("scenario._l4[0]: alias *l3 (anchor &l3) expands")
    assert message.endswith(f"(in {path})")


def test_the_node_limit_counts_aliases_at_every_use():
    # 4 + width + 10 * width nodes (the mapping, two keys, two lists, the
    # items): a limit that the text alone never reaches.
    width = (MAX_YAML_NODES - 4) // 11
    below = f"a: &a [{', '.join(['0'] * (width - 1))}]\nb: [{', '.join(['*a'] * 10)}]\n"
    check_yaml(below, "doc")
    above = below.replace("&a [", "&a [0, ")
    assert "alias *a (anchor &a)" in _refused(lambda: check_yaml(above, "doc"))
    plain = "a: [" + ", ".join(["0"] * MAX_YAML_NODES) + "]\n"
    assert f"at most {MAX_YAML_NODES} nodes" in _refused(
        lambda: check_yaml(plain, "doc")
    )


def test_nesting_is_bounded_aliases_included():
    deep = MAX_YAML_DEPTH - 1
    check_yaml("a: " + "[" * deep + "]" * deep + "\n", "doc")
    message = _refused(
        lambda: check_yaml("a: " + "[" * (deep + 1) + "]" * (deep + 1), "doc")
    )
    assert f"at most {MAX_YAML_DEPTH} levels" in message
    half = MAX_YAML_DEPTH // 2 + 1
    text = f"a: &a {'[' * half}{']' * half}\nb: {'[' * half}*a{']' * half}\n"
    assert "(alias *a of anchor &a)" in _refused(lambda: check_yaml(text, "doc"))


@pytest.mark.parametrize(
    "text, message",
    [
        ("a: &a [*a]\n", "doc.a[0]: alias *a inside its own anchor &a"),
        ("a: &a {b: *a}\n", "doc.a.b: alias *a inside its own anchor &a"),
        ("a: *b\n", "doc.a: alias *b before any anchor &b"),
        ("a: &x 1\nb: &x 2\n", "doc.b: anchor &x twice"),
        ("a: 1\nb: 2\na: 3\n", "doc.a: duplicate key"),
        ("t: {c: 1, 'c': 2}\n", "doc.t.c: duplicate key"),
        ("f: [{kind: x, kind: y}]\n", "doc.f[0].kind: duplicate key"),
        ("? [a]\n: 1\n", "doc: expected a key that is a plain value, got a list"),
        ("{a: 1}: 1\n", "doc: expected a key that is a plain value, got a mapping"),
        ("a: [1, 2\n", "doc: not valid YAML"),
        ("a: \x00\n", "doc: not valid YAML"),
        ("a: \udcff\n", "doc: not valid YAML"),  # from bytes of argv not UTF-8
        ("x: !Foo {a: 1}\n", "doc.x: tag !Foo is not allowed; expected one of"),
        ("x: !!python/object:os.system ls\n", "tag !!python/object:os.system"),
        ("x: !!binary aGk=\n", "doc.x: tag !!binary is not allowed"),
        ("x: !!set {a}\n", "doc.x: tag !!set is not allowed"),
        ("x: ! a\n", "doc.x: tag ! is not allowed"),
        ("x: !!int 3\n", "doc.x: tag !!int is not allowed"),
    ],
)
def test_check_yaml_refuses(text, message):
    assert message in _refused(lambda: check_yaml(text, "doc", SCENARIO_TAGS))


@pytest.mark.parametrize(
    "text",
    [
        "base: &b {x: 1, y: 2}\nm:\n  <<: *b\n  x: 3\n",  # a merge key overridden
        "m: {<<: [{x: 1}, {y: 2}], <<: {z: 3}}\n",
        "k: &k name\n*k : 2\n",  # an alias of a plain value as a key
        "x: !Gaussian {mean: 1, stddev: 0.1}\ny: !UniformDiscrete {values: [1]}\n",
        "a: &a 1\n---\nb: &a 2\n",  # anchors are per document
        "",
    ],
)
def test_check_yaml_accepts(text):
    check_yaml(text, "doc", SCENARIO_TAGS)


def test_the_tags_are_the_schemas_own():
    distributions = {"!Deterministic", "!Gaussian", "!Uniform", "!UniformDiscrete"}
    assert SCENARIO_TAGS == distributions
    # Drake's dumper tags a grid value that is not the union's first member.
    core = {f"tag:yaml.org,2002:{t}" for t in ("bool", "int", "str")}
    assert schema_tags(SweepSpec) == distributions | core


def test_what_drake_writes_loads_again(tmp_path):
    scenario = load_scenario("E4")
    scenario.model_errors.cable_EA_scale = Gaussian(mean=1.0, stddev=0.05)
    text = yaml_dump_typed(scenario)
    assert "!Gaussian" in text
    again = load_yaml(Scenario, text, "scenario")
    assert again.model_errors.cable_EA_scale.stddev == 0.05
    spec = SweepSpec(grid=[GridAxis(key="seed", values=[0.5, 3, "x"])])
    path = tmp_path / "spec.yaml"
    path.write_text(yaml_dump_typed(spec))
    assert "!!int" in path.read_text() and "!!str" in path.read_text()
    assert load_spec(path).grid == spec.grid


def test_a_load_error_names_field_and_file(tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text("mass_kg: 1.0\nmass_kg: 2.0\n")
    message = _refused(lambda: load_robot(str(path)))
    assert message == f"robot.mass_kg: duplicate key; expected it once (in {path})"
    spec = tmp_path / "spec.yaml"
    spec.write_text("grid: [{key: a, values: &v [1, *v]}]\n")
    assert _refused(lambda: load_spec(spec)).startswith(
        "sweep.grid[0].values[1]: alias *v inside its own anchor &v"
    )


@dataclasses.dataclass
class _Doc:
    a: int = 0


def test_load_yaml_file_reads_through_the_guards(tmp_path):
    fifo = tmp_path / "doc.yaml"
    os.mkfifo(fifo)
    outcome = _returns(lambda: load_yaml_file(_Doc, fifo, "doc"))
    assert str(outcome["error"]) == f"doc: cannot read file {fifo} (not a regular file)"


# XML.

CASPR_LIKE = """<?xml version="1.0" encoding="{encoding}"?>
<!DOCTYPE cables SYSTEM "{dtd}">
<cables default_cable_set="basic">
  <cable_set id="basic">
    <cable_ideal name="cable é" attachment_reference="com">
      <properties><force_min>0</force_min><force_max>1000</force_max></properties>
    </cable_ideal>
  </cable_set>
</cables>
"""


@pytest.mark.parametrize(
    "encoding, codec",
    [
        ("UTF-8", "utf-8"),
        ("UTF-8", "utf-8-sig"),
        ("UTF-16", "utf-16"),
        ("UTF-16", "utf-16-be"),  # with a big-endian mark, below
        ("ISO-8859-1", "latin-1"),
        ("windows-1252", "cp1252"),
    ],
)
def test_xml_in_its_declared_encoding(tmp_path, encoding, codec):
    data = CASPR_LIKE.format(encoding=encoding, dtd="cables.dtd").encode(codec)
    if codec == "utf-16-be":
        data = b"\xfe\xff" + data
    path = tmp_path / "cables.xml"
    path.write_bytes(data)
    root = parse_xml(path, "caspr")
    assert root.tag == "cables"
    assert root.find("cable_set/cable_ideal").get("name") == "cable é"


def test_the_doctype_is_never_loaded(tmp_path):
    # Its DTD is a FIFO with no writer: reading it would block, and its
    # entity, were it loaded, would resolve.
    os.mkfifo(tmp_path / "cables.dtd")
    path = tmp_path / "cables.xml"
    text = CASPR_LIKE.format(encoding="UTF-8", dtd="cables.dtd")
    path.write_text(text)
    assert _returns(lambda: parse_xml(path, "caspr"))["value"].tag == "cables"
    path.write_text(text.replace("<cables ", "<cables note='&outside;' "))
    # Expat drops such a reference in an attribute when the DTD is unread.
    outcome = _returns(lambda: parse_xml(path, "caspr"))
    assert str(outcome["error"]).endswith("found &outside;")


LAUGHS = (
    '<!DOCTYPE lolz [<!ENTITY lol "lol">'
    + "".join(
        f'<!ENTITY lol{i} "{("&lol" + str(i - 1 or "") + ";") * 10}">'
        for i in range(1, 10)
    )
    + "]><lolz>&lol9;</lolz>"
)


@pytest.mark.parametrize(
    "text, message",
    [
        (LAUGHS, "expected XML without entity declarations, found entity 'lol'"),
        (
            '<!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]><r>&x;</r>',
            "found entity 'x'",
        ),
        ('<!DOCTYPE r [<!ENTITY % p "x">]><r/>', "found entity 'p'"),
        (
            '<!DOCTYPE r [<!ENTITY u SYSTEM "x" NDATA gif>]><r/>',
            "expected XML without",
        ),
        ("<r>&amp;&undefined;</r>", "not well-formed XML (undefined entity"),
        ("<r><a></r>", "not well-formed XML (mismatched tag: line 1, column 8)"),
        ("", "not well-formed XML (no element found"),
        ("<r>\x00</r>", "not well-formed XML"),
        ('<?xml version="1.0" encoding="bogus"?><r/>', "not readable XML"),
        ('<?xml version="1.0" encoding="shift_jis"?><r/>', "not readable XML"),
    ],
)
def test_xml_refuses(tmp_path, text, message):
    path = tmp_path / "bad.xml"
    path.write_bytes(text.encode())
    refused = _refused(lambda: parse_xml(path, "caspr"))
    assert refused.startswith(f"caspr: {path}: ")
    assert message in refused


def test_only_the_predefined_entities_are_read(tmp_path):
    path = tmp_path / "cables.xml"
    path.write_text(
        '<!DOCTYPE r SYSTEM "r.dtd"><r a="&amp;&#233;&#xe9;&lt;">'
        "<!-- &c; --><![CDATA[&d;]]><?pi &e; ?>&quot;&apos;&gt;</r>"
    )
    root = parse_xml(path, "caspr")
    assert root.get("a") == "&éé<" and root.text == "&d;\"'>"
    path.write_text('<!DOCTYPE r SYSTEM "r.dtd"><r><c a="x&b;"/></r>')
    assert _refused(lambda: parse_xml(path, "caspr")).endswith("found &b;")


@pytest.mark.parametrize(
    "override, message",
    [
        (
            "model_errors.cable_EA_scale=!Gaussian {mean: 1, std: 2}",
            "scenario.model_errors.cable_EA_scale.std: unknown key",
        ),
        (
            "model_errors.cable_EA_scale=!UniformDiscrete {values: [1, x]}",
            "scenario.model_errors.cable_EA_scale.values[1]: expected a number",
        ),
        (
            "model_errors.cable_EA_scale={mean: 1, stddev: 2}",
            "scenario.model_errors.cable_EA_scale: expected one of ['a number', "
            "'!Deterministic', '!Gaussian', '!Uniform', '!UniformDiscrete'], got",
        ),
        ("tca=!Gaussian {mean: 1}", "scenario.tca: tag !Gaussian is not allowed"),
        ("simulator.max_step_size=x", "scenario.simulator.max_step_size: expected"),
        ("simulator.bogus=1", "scenario.simulator.bogus: unknown key"),
        ("adaptive={bogus: 1}", "scenario.adaptive.bogus: unknown key"),
        ("faults=[{kind: cable_break, cable: x}]", "['a whole number', 'null'], got"),
    ],
)
def test_a_tagged_value_is_checked_against_its_own_schema(override, message):
    assert message in _refused(lambda: load_scenario("E4", [override]))
