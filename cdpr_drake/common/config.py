"""Typed YAML loading with one-line error messages.

`yaml_load_typed` (Drake) does the loading; when it refuses the input, its
message does not always name the field, so `load_yaml` walks the raw YAML
against the dataclass schema to say which field is wrong and what it expected.

Before either, `safe_load.check_yaml` reads the parser's events to refuse a
document that would expand past a bound (aliases), nest too deep, carry a tag
that is not the schema's own or repeat a key; files are read by
`safe_load.read_text` (regular files only, a size limit). `load_yaml_file`
is the one way the program loads a YAML file.

A number written as YAML 1.2 writes it, `2.0e5` or `2e5`, is a number
wherever the schema expects a float (`plain_floats`): YAML 1.1, which
PyYAML and so Drake's loader follow, would read it as a string.

Loading checks the form of a document: YAML syntax, known keys, the type of
each value, and that no number is .nan or .inf (no field of any schema takes
them; refused here so that the message carries the YAML path). What the values
mean (ranges, bounds, one field against another) is the `validate(where)` of
each config dataclass, called after loading and by the systems that take a
config: that is where a bound belongs.
"""

import copy
import dataclasses
import functools
import math
import os
import re
import types
import typing

import numpy as np
import yaml
from pydrake.common.yaml import yaml_load, yaml_load_typed

from cdpr_drake.common.errors import ConfigError, is_real
from cdpr_drake.common.safe_load import check_yaml, read_text, schema_tags


def load_yaml_file(schema, path, where: str, defaults=None):
    """Loads the YAML file `path` into the dataclass `schema` (over
    `defaults`, if given), read with safe_load.read_text; bad input raises
    ConfigError whose message starts with the field name and ends with the
    file's."""
    return load_yaml(schema, read_text(path, where), where, defaults, source=path)


def load_yaml(schema, text: str, where: str, defaults=None, source=None):
    """Loads `text` into the dataclass `schema` (over `defaults`, if given);
    bad input raises ConfigError whose message starts with the field name
    (and ends with "(in SOURCE)", when `source`, the file, is given)."""
    try:
        return _load_yaml(schema, text, where, defaults)
    except ConfigError as e:
        if source is None:
            raise
        raise ConfigError(f"{e} (in {os.fspath(source)})") from None


def _load_yaml(schema, text: str, where: str, defaults):
    if defaults is None:
        # A run reads its robot file several times (truth, nominal model,
        # checks): the same text gives the same config, parsed once.
        return copy.deepcopy(_load_yaml_cached(schema, text, where))
    return _parse_yaml(schema, text, where, defaults)


@functools.lru_cache(maxsize=64)
def _load_yaml_cached(schema, text: str, where: str):
    return _parse_yaml(schema, text, where, None)


def _parse_yaml(schema, text: str, where: str, defaults):
    check_yaml(text, where, schema_tags(schema))
    text = plain_floats(schema, text)
    try:
        # Drake's yaml_load takes an empty `data` for no data at all.
        raw = yaml_load(data=text) if text.strip() else None
    except Exception as e:
        raise ConfigError(f"{where}: not valid YAML ({_one_line(e)})") from None
    if raw is None:  # empty, or comments only: an empty mapping, the defaults
        raw, text = {}, "{}"
    problem = diagnose(schema, raw, where)
    if problem:
        raise ConfigError(problem)
    try:
        if defaults is None:
            return yaml_load_typed(schema=schema, data=text)
        return yaml_load_typed(schema=schema, data=text, defaults=defaults)
    except Exception as e:  # Drake raises RuntimeError with its own wording.
        raise ConfigError(f"{where}: {_one_line(e)}") from None


def _one_line(e: Exception) -> str:
    return " ".join(str(e).split())


# A number as YAML 1.2 writes it (`2e5`, `2.0e5`, `-1E-3`, `.5`): PyYAML, and
# so Drake's loader, follows YAML 1.1, which reads an exponent without a dot
# in the mantissa or a sign as a string.
_YAML12_FLOAT = re.compile(r"[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?")


def _yaml11_float(value: float) -> str:
    """`value` as YAML 1.1 reads the same float: repr, with a dot in the
    mantissa ("1e-05" → "1.0e-05"), .inf for an overflow."""
    if math.isinf(value):
        return ".inf" if value > 0 else "-.inf"
    mantissa, e, exponent = repr(value).partition("e")
    if e and "." not in mantissa:
        mantissa += ".0"
    return mantissa + e + exponent


def _expects_float(schema) -> bool:
    if schema is float or schema is np.ndarray:
        return True
    origin = typing.get_origin(schema)
    return origin in (typing.Union, types.UnionType) and float in typing.get_args(
        schema
    )


def _member_for(schema, node):
    """The schema a YAML node is read with: a union's member by the node's
    tag (!Gaussian), else by its kind (Drake reads an untagged mapping or
    list as the union's first member of that kind)."""
    origin = typing.get_origin(schema)
    if origin not in (typing.Union, types.UnionType):
        return schema
    args = [a for a in typing.get_args(schema) if a is not type(None)]
    tag = node.tag or ""
    for arg in args:
        if isinstance(arg, type) and tag == f"!{arg.__name__}":
            return arg
    if isinstance(node, yaml.ScalarNode):
        return float if float in args else schema
    return args[0] if args else schema


def _fields(schema) -> dict | None:
    if dataclasses.is_dataclass(schema):
        return typing.get_type_hints(schema)
    drake_fields = getattr(schema, "__fields__", None)
    if isinstance(schema, type) and drake_fields is not None:
        return {f.name: f.type for f in drake_fields}
    return None


def _float_scalars(schema, node, found: dict) -> None:
    """Adds to `found` (start index → (end index, text)) each plain scalar
    under `node` that YAML 1.1 reads as a string where `schema` expects a
    number and that YAML 1.2 reads as one."""
    schema = _member_for(schema, node)
    if isinstance(node, yaml.ScalarNode):
        if (
            _expects_float(schema)
            and node.style is None
            and node.tag == "tag:yaml.org,2002:str"
            and _YAML12_FLOAT.fullmatch(node.value)
        ):
            # The scalar's own characters end its node (an anchor may lead).
            end = node.end_mark.index
            found[end - len(node.value)] = (end, _yaml11_float(float(node.value)))
        return
    origin, args = typing.get_origin(schema), typing.get_args(schema)
    if isinstance(node, yaml.SequenceNode):
        item = np.ndarray if schema is np.ndarray else (args[0] if args else None)
        if origin is list or schema is np.ndarray:
            for child in node.value:
                _float_scalars(item, child, found)
        return
    if not isinstance(node, yaml.MappingNode):
        return
    fields = _fields(schema)
    for key, value in node.value:
        if key.tag == "tag:yaml.org,2002:merge":
            merged = value.value if isinstance(value, yaml.SequenceNode) else [value]
            for mapping in merged:
                _float_scalars(schema, mapping, found)
        elif fields is not None and key.value in fields:
            _float_scalars(fields[key.value], value, found)
        elif origin is dict and args:
            _float_scalars(args[1], value, found)


def plain_floats(schema, text: str) -> str:
    """`text` with each number that YAML 1.1 reads as a string (`2.0e5`,
    `2e5`) written as one it reads as a number, wherever `schema` expects a
    float; a quoted value stays a string. Call after check_yaml (it composes
    the document, which check_yaml has bounded)."""
    try:
        # The pure-Python composer: its marks index the characters of `text`.
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError:
        return text  # yaml_load says what is wrong
    if root is None:
        return text
    found = {}
    _float_scalars(schema, root, found)
    for start in sorted(found, reverse=True):
        end, number = found[start]
        if _YAML12_FLOAT.fullmatch(text[start:end]):
            text = text[:start] + number + text[end:]
    return text


def _describe(schema) -> str:
    origin = typing.get_origin(schema)
    if schema is float:
        return "a number"
    if schema is int:
        return "a whole number"
    if schema is bool:
        return "true or false"
    if schema is str:
        return "a string"
    if origin is list or schema is np.ndarray:
        return "a list"
    if dataclasses.is_dataclass(schema) or origin is dict:
        return "a mapping"
    if schema is type(None):
        return "null"
    if isinstance(schema, type):  # a Drake class in a union: a tagged mapping
        return f"!{schema.__name__}"
    return str(schema)


def _describe_value(value) -> str:
    return "a mapping" if isinstance(value, dict) else "a list"


def diagnose(schema, value, where: str) -> str | None:
    """The first thing wrong with `value` against `schema`, or None."""
    origin = typing.get_origin(schema)
    args = typing.get_args(schema)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        expected = [_describe(a) for a in args]
        tag = value.get("_tag") if isinstance(value, dict) else None
        if tag is not None:  # a tagged mapping: the member of that name
            for arg in args:
                if isinstance(arg, type) and tag == f"!{arg.__name__}":
                    return diagnose(arg, value, where)
            tags = [d for d in expected if d.startswith("!")]
            return f"{where}: tag {tag} is not allowed here; expected one of {tags}"
        if isinstance(value, dict | list):
            # Drake reads an untagged mapping or list as the first member.
            first = next(a for a in args if a is not type(None))
            problem = diagnose(first, value, where)
            if problem is None or _describe(first) == _describe_value(value):
                return problem
            return f"{where}: expected one of {expected}, got {value!r}"
        for arg in args:
            if arg is not type(None) and diagnose(arg, value, where) is None:
                return None
        return f"{where}: expected one of {expected}, got {value!r}"
    # A dataclass, or a Drake class bound with DefAttributesUsingSerialize.
    drake_fields = getattr(schema, "__fields__", None)
    if dataclasses.is_dataclass(schema) or (
        isinstance(schema, type) and drake_fields is not None
    ):
        if not isinstance(value, dict):
            return f"{where}: expected a mapping, got {value!r}"
        tag = value.get("_tag", f"!{schema.__name__}")
        if tag != f"!{schema.__name__}":
            return f"{where}: tag {tag} is not allowed here; expected a mapping"
        if dataclasses.is_dataclass(schema):
            fields = typing.get_type_hints(schema)
        else:
            fields = {f.name: f.type for f in drake_fields}
        for key, item in value.items():
            if key == "_tag":  # the union's member, chosen by its tag
                continue
            if key not in fields:
                return f"{where}.{key}: unknown key; expected one of {sorted(fields)}"
            problem = diagnose(fields[key], item, f"{where}.{key}")
            if problem:
                return problem
        return None
    if schema is float:
        if not is_real(value):
            return f"{where}: expected a number, got {value!r}"
        if not math.isfinite(value):
            return f"{where}: expected a finite number, got {value!r}"
        return None
    if schema is int:
        if isinstance(value, bool) or not isinstance(value, int):
            return f"{where}: expected a whole number, got {value!r}"
        return None
    if schema is bool:
        if not isinstance(value, bool):
            return f"{where}: expected true or false, got {value!r}"
        return None
    if schema is str:
        if not isinstance(value, str):
            return f"{where}: expected a string, got {value!r}"
        return None
    if origin is list:
        if not isinstance(value, list):
            return f"{where}: expected a list, got {value!r}"
        for i, item in enumerate(value):
            problem = diagnose(args[0], item, f"{where}[{i}]")
            if problem:
                return problem
        return None
    if origin is dict:
        if not isinstance(value, dict):
            return f"{where}: expected a mapping, got {value!r}"
        for k, item in value.items():
            problem = diagnose(args[1], item, f"{where}.{k}")
            if problem:
                return problem
        return None
    return None  # Schemas we do not check here are left to Drake's loader.
