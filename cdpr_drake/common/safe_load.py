"""The one way the program reads an input file: scenarios, robots, fault
lists, sweep specs (YAML) and CASPR robot models (XML).

Every file is read with the same guards, so that no file can hang the
program or make it build something huge:

- regular files only, checked before anything is read (a FIFO, a device such
  as /dev/zero or a folder is refused at once), and opened non-blocking so
  that a file swapped for a FIFO after the check cannot block either;
- a size limit, checked on the open file and again while reading;
- YAML (check_yaml, which common.config.load_yaml runs first): a bound on
  the nodes once aliases are expanded and on nesting, no recursive alias,
  no tag but the schema's own, no key twice, all read from the parser's
  events before anything is built;
- XML: a DOCTYPE is allowed (CASPR's files name their DTD) but never loaded,
  and entity declarations are refused, so neither an entity expansion bomb
  nor an external entity can be written in one (defusedxml).

Bad input raises ConfigError with one line that names the field, the file
and what was expected.
"""

import codecs
import dataclasses
import errno
import functools
import os
import re
import stat
import types
import typing
import xml.etree.ElementTree as ElementTree

import defusedxml
import defusedxml.ElementTree
import yaml

from cdpr_drake.common.errors import ConfigError

# The largest YAML input file: the biggest shipped file is under 3 KiB, and
# Drake parses a file twice, in pure Python, so that a large one is slow.
MAX_YAML_BYTES = 64 * 1024

# The largest XML input file: CASPR's robot models are tens of KiB.
MAX_XML_BYTES = 4 * 1024 * 1024


def _cannot_read(field: str, path, reason: str) -> ConfigError:
    return ConfigError(f"{field}: cannot read file {os.fspath(path)} ({reason})")


def read_bytes(path, field: str, limit: int = MAX_YAML_BYTES) -> bytes:
    """The bytes of the regular file `path`, at most `limit` of them; anything
    else (missing, not a regular file, too large, unreadable) raises a
    ConfigError naming `field` and the file."""
    try:
        # stat before open: opening a FIFO for reading blocks, and a device
        # such as /dev/zero never ends.
        info = os.stat(path)
        if stat.S_ISDIR(info.st_mode):
            raise _cannot_read(field, path, os.strerror(errno.EISDIR))
        if not stat.S_ISREG(info.st_mode):
            raise _cannot_read(field, path, "not a regular file")
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as e:
        raise _cannot_read(field, path, e.strerror or str(e)) from None
    try:
        # Checked again on the open file: the path may have changed since.
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise _cannot_read(field, path, "not a regular file")
        too_large = f"expected at most {limit} bytes, got {{}}"
        if info.st_size > limit:
            raise _cannot_read(field, path, too_large.format(info.st_size))
        chunks, size = [], 0
        while True:
            # A file that grows while it is read is still bounded.
            chunk = os.read(fd, limit + 1 - size)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
            if size > limit:
                raise _cannot_read(field, path, too_large.format(f"more than {limit}"))
        return b"".join(chunks)
    except OSError as e:
        raise _cannot_read(field, path, e.strerror or str(e)) from None
    finally:
        os.close(fd)


def read_text(path, field: str, limit: int = MAX_YAML_BYTES) -> str:
    """The UTF-8 text of the regular file `path` (a byte order mark is
    dropped), with the guards of read_bytes; a file that is not UTF-8 text,
    or holds a NUL byte, raises ConfigError naming `field` and the file."""
    data = read_bytes(path, field, limit)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise _cannot_read(field, path, "not UTF-8 text") from None
    nul = text.find("\0")
    if nul >= 0:
        raise _cannot_read(field, path, f"not text: a NUL character at {nul}")
    return text


def _one_line(e: Exception) -> str:
    return " ".join(str(e).split())


def parse_xml(path, field: str) -> ElementTree.Element:
    """The root element of the XML file `path`, read with the guards of
    read_bytes (at most MAX_XML_BYTES). A DOCTYPE is accepted and never
    loaded; entity declarations and external references are refused. The
    encoding is the document's own: UTF-8 (the default), UTF-16 with a byte
    order mark, or one its XML declaration names (latin-1, ...). Bad input
    raises ConfigError naming `field` and the file."""
    data = read_bytes(path, field, MAX_XML_BYTES)
    where = f"{field}: {os.fspath(path)}"
    try:
        root = defusedxml.ElementTree.fromstring(
            data, forbid_dtd=False, forbid_entities=True, forbid_external=True
        )
    except defusedxml.EntitiesForbidden as e:
        raise ConfigError(
            f"{where}: expected XML without entity declarations, "
            f"found entity {e.name!r}"
        ) from None
    except defusedxml.DefusedXmlException as e:
        raise ConfigError(
            f"{where}: expected XML without external references, found {e}"
        ) from None
    except ElementTree.ParseError as e:
        raise ConfigError(f"{where}: not well-formed XML ({_one_line(e)})") from None
    except (LookupError, ValueError) as e:  # an unknown or wrong encoding
        raise ConfigError(f"{where}: not readable XML ({_one_line(e)})") from None
    # With an external DTD, which is never read, expat drops a reference to
    # an undeclared entity in an attribute value without a word.
    name = _undeclared_entity(data)
    if name is not None:
        raise ConfigError(
            f"{where}: expected only the entities XML predefines "
            f"(&amp; &lt; &gt; &quot; &apos;), found &{name};"
        )
    return root


_XML_LITERAL = re.compile(r"<!--.*?-->|<!\[CDATA\[.*?\]\]>|<\?.*?\?>", re.DOTALL)
_XML_REFERENCE = re.compile(r"&([^\s&;<>#][^\s&;<>]*);")
_XML_PREDEFINED = {"amp", "lt", "gt", "quot", "apos"}
_XML_ENCODING = re.compile(rb"<\?xml[^>]*?encoding\s*=\s*[\"']([A-Za-z0-9._-]+)")


def _undeclared_entity(data: bytes) -> str | None:
    """The first entity reference of a well-formed document that is not one
    of XML's five, outside comments, CDATA and processing instructions."""
    if data.startswith(codecs.BOM_UTF8):
        encoding = "utf-8-sig"
    elif data.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        encoding = "utf-16"
    elif data.startswith(b"<\0?\0"):
        encoding = "utf-16-le"
    elif data.startswith(b"\0<\0?"):
        encoding = "utf-16-be"
    else:
        declared = _XML_ENCODING.match(data)
        encoding = declared.group(1).decode() if declared else "utf-8"
    try:
        text = data.decode(encoding, errors="replace")
    except LookupError:  # expat read it, so the scan has nothing to add
        return None
    for match in _XML_REFERENCE.finditer(_XML_LITERAL.sub("", text)):
        if match.group(1) not in _XML_PREDEFINED:
            return match.group(1)
    return None


# A YAML document may expand (aliases counted at every use) to at most this
# many nodes: the largest shipped file has a few hundred, and loading walks
# the expanded document several times.
MAX_YAML_NODES = 20_000

# ... and nest at most this deep: the schemas nest five deep, and the YAML
# composer and the loaders recurse once or more per level.
MAX_YAML_DEPTH = 32

_CORE = "tag:yaml.org,2002:"
_DRAKE_PRIMITIVES = (bool, int, float, str)


def _short_tag(tag: str) -> str:
    return "!!" + tag[len(_CORE) :] if tag.startswith(_CORE) else tag


@functools.cache
def schema_tags(schema) -> frozenset[str]:
    """The YAML tags a document of `schema` may carry: those Drake's
    yaml_dump_typed writes for it. A union member other than the first is
    tagged: a class with its name (!Gaussian, !Uniform, ...), a plain type
    with its core tag (!!int, !!str, ...)."""
    tags, seen, todo = set(), set(), [schema]
    while todo:
        t = todo.pop()
        if t in seen:
            continue
        seen.add(t)
        origin, args = typing.get_origin(t), typing.get_args(t)
        if origin in (typing.Union, types.UnionType):
            for arg in args[1:]:
                if arg in _DRAKE_PRIMITIVES:
                    tags.add(_CORE + arg.__name__)
                elif isinstance(arg, type) and arg is not type(None):
                    tags.add("!" + arg.__name__)
        if args:
            todo.extend(a for a in args if a is not type(None))
        elif dataclasses.is_dataclass(t):
            todo.extend(typing.get_type_hints(t).values())
        elif isinstance(t, type) and hasattr(t, "__fields__"):
            # A Drake class bound with DefAttributesUsingSerialize.
            todo.extend(f.type for f in t.__fields__ if isinstance(f.type, type))
    return frozenset(tags)


class _Node:
    """A mapping or sequence being read: its YAML path, and what it holds so
    far, with aliases expanded (nodes, levels of nesting)."""

    __slots__ = (
        "path",
        "is_mapping",
        "anchor",
        "size",
        "height",
        "items",
        "keys",
        "key",
    )

    def __init__(self, path: str, is_mapping: bool, anchor: str | None):
        self.path, self.is_mapping, self.anchor = path, is_mapping, anchor
        self.size, self.height, self.items = 1, 1, 0
        self.keys, self.key = set(), None

    def holds(self, size: int, height: int) -> None:
        self.size += size
        self.height = max(self.height, height + 1)


# libyaml's parser when PyYAML has it: the same events, in C.
_EVENT_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_NODE_EVENTS = (
    yaml.ScalarEvent,
    yaml.AliasEvent,
    yaml.MappingStartEvent,
    yaml.SequenceStartEvent,
)
_END_EVENTS = (yaml.MappingEndEvent, yaml.SequenceEndEvent)


def check_yaml(text: str, where: str, tags=frozenset()) -> None:
    """Refuses, before anything is built from it, a YAML document that
    expands (each alias counted at every use) past MAX_YAML_NODES nodes or
    nests deeper than MAX_YAML_DEPTH, has a recursive or undefined alias, a
    tag not in `tags`, a key that is not a plain value, or a key twice in a
    mapping (a merge key `<<` may be overridden). The ConfigError names the
    YAML path under `where`, and the anchor when an alias is the cause.

    It reads the parser's events and never composes the document, so that it
    costs what the text costs, however far the text would expand."""
    stack: list[_Node] = []
    anchors: dict[str, tuple[int, int, str | None]] = {}  # size, height, scalar
    busy: set[str] = set()  # the anchors of the nodes being read
    total = 0

    def refuse(path: str, expected: str):
        raise ConfigError(f"{path}: {expected}")

    def count(path: str, size: int, alias: str | None = None) -> None:
        nonlocal total
        total += size
        if total <= MAX_YAML_NODES:
            return
        if alias is None:
            refuse(path, f"expected a document of at most {MAX_YAML_NODES} nodes")
        refuse(
            path,
            f"alias *{alias} (anchor &{alias}) expands the document past "
            f"{MAX_YAML_NODES} nodes; expected fewer aliases",
        )

    def check_depth(path: str, depth: int, alias: str | None = None) -> None:
        if depth > MAX_YAML_DEPTH:
            via = f" (alias *{alias} of anchor &{alias})" if alias else ""
            refuse(path, f"expected at most {MAX_YAML_DEPTH} levels of nesting{via}")

    try:
        for event in yaml.parse(text, Loader=_EVENT_LOADER):
            if isinstance(event, _END_EVENTS):
                node = stack.pop()
                if node.anchor is not None:
                    busy.discard(node.anchor)
                    anchors[node.anchor] = (node.size, node.height, None)
                if stack:
                    stack[-1].holds(node.size, node.height)
                continue
            if not isinstance(event, _NODE_EVENTS):
                if isinstance(event, yaml.DocumentStartEvent):
                    anchors.clear()  # anchors are per document
                continue
            parent = stack[-1] if stack else None
            is_key = parent is not None and parent.is_mapping and parent.items % 2 == 0
            if parent is None:
                path = where
            elif not parent.is_mapping:
                path = f"{parent.path}[{parent.items}]"
            elif is_key:
                path = parent.path
            else:
                path = f"{parent.path}.{parent.key}"
            if is_key:
                parent.key = _key(event, path, anchors)
                is_merge = (
                    isinstance(event, yaml.ScalarEvent)
                    and event.value == "<<"
                    and event.tag is None
                    and event.implicit[0]
                )
                if parent.key in parent.keys and not is_merge:
                    refuse(f"{path}.{parent.key}", "duplicate key; expected it once")
                parent.keys.add(parent.key)
            if parent is not None:
                parent.items += 1
            if isinstance(event, yaml.AliasEvent):
                name = event.anchor
                if name in busy:
                    refuse(path, f"alias *{name} inside its own anchor &{name}")
                if name not in anchors:
                    refuse(path, f"alias *{name} before any anchor &{name}")
                size, height, _ = anchors[name]
                count(path, size, name)
                check_depth(path, len(stack) + height, name)
                parent.holds(size, height)  # an alias is never the root
                continue
            if event.tag is not None and event.tag not in tags:
                allowed = sorted(_short_tag(t) for t in tags)
                expected = f"one of {allowed}" if allowed else "no tag"
                refuse(
                    path,
                    f"tag {_short_tag(event.tag)} is not allowed; expected {expected}",
                )
            if event.anchor is not None and (
                event.anchor in anchors or event.anchor in busy
            ):
                refuse(path, f"anchor &{event.anchor} twice; expected it once")
            count(path, 1)
            if isinstance(event, yaml.ScalarEvent):
                if event.anchor is not None:
                    anchors[event.anchor] = (1, 0, event.value)
                if parent is not None:
                    parent.holds(1, 0)
                continue
            is_mapping = isinstance(event, yaml.MappingStartEvent)
            stack.append(_Node(path, is_mapping, event.anchor))
            if event.anchor is not None:
                busy.add(event.anchor)
            check_depth(path, len(stack))
    except (yaml.YAMLError, UnicodeEncodeError) as e:  # libyaml takes UTF-8 only
        raise ConfigError(f"{where}: not valid YAML ({_one_line(e)})") from None


def _key(event, path: str, anchors) -> str:
    """The key an event is, if it is a plain value (or an alias of one)."""
    if isinstance(event, yaml.ScalarEvent):
        return event.value
    if isinstance(event, yaml.AliasEvent):
        scalar = anchors.get(event.anchor, (0, 0, None))[2]
        if scalar is not None:
            return scalar
    kind = "a mapping" if isinstance(event, yaml.MappingStartEvent) else "a list"
    raise ConfigError(f"{path}: expected a key that is a plain value, got {kind}")
