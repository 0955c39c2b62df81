"""The one way the program reads an input file: scenarios, robots, fault
lists, sweep specs (YAML) and CASPR robot models (XML).

Every file is read with the same guards, so that no file can hang the
program or make it build something huge:

- regular files only, checked before anything is read (a FIFO, a device such
  as /dev/zero or a folder is refused at once), and opened non-blocking so
  that a file swapped for a FIFO after the check cannot block either;
- a size limit, checked on the open file and again while reading;
- XML: a DOCTYPE is allowed (CASPR's files name their DTD) but never loaded,
  and entity declarations are refused, so neither an entity expansion bomb
  nor an external entity can be written in one (defusedxml).

Bad input raises ConfigError with one line that names the field, the file
and what was expected.
"""

import errno
import os
import stat
import xml.etree.ElementTree as ElementTree

import defusedxml
import defusedxml.ElementTree

from cdpr_drake.common.errors import ConfigError

# The largest YAML input file: the biggest shipped file is under 3 KiB, and
# every YAML file is read whole into memory and parsed twice.
MAX_YAML_BYTES = 256 * 1024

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


def _xml_line(e: Exception) -> str:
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
        return defusedxml.ElementTree.fromstring(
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
        raise ConfigError(f"{where}: not well-formed XML ({_xml_line(e)})") from None
    except (LookupError, ValueError) as e:  # an unknown or wrong encoding
        raise ConfigError(f"{where}: not readable XML ({_xml_line(e)})") from None
