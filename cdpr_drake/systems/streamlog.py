"""Signals streamed to disk in chunks, for runs of hours.

The chunk format, which numpy alone reads: a folder of `chunk_00000.npz`,
`chunk_00001.npz`, ... (np.savez, uncompressed), numbered from 0 without a
gap, each holding one array per signal for the same consecutive samples
(rows × size; size-1 signals as 1-D arrays) and "t", their times; the rows
of chunk k+1 follow those of chunk k. Arrays that are one per run rather
than one per sample (the goal's features) are in `constants.npz` beside
them. Concatenating each array over the chunks in order gives the signals
of the whole run (`read_chunks`).

A chunk is written whole to a temporary file and renamed (`write_chunk`),
without fsync: the run that writes them fsyncs them once, at its end
(`sync_files`). A crash of the process leaves every chunk written so far
whole; a power cut can also lose the chunks the kernel has not yet written
back, and `read_chunks` stops at the first chunk missing or unreadable.

`StreamLogger` samples its vector inputs at a fixed period into a bounded
in-memory buffer of `chunk_rows` rows and, each time the buffer is full,
writes it as the next chunk, so memory stays bounded whatever the run's
length; `flush()` writes the rows in memory as a chunk at any time (the run
harness calls it about once a second of wall time, and on the way out).
"""

import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np
from pydrake.systems.framework import EventStatus

from cdpr_drake.common.errors import positive_number, whole_number
from cdpr_drake.systems.leaf_system import DiscreteLeafSystem

CHUNK_PATTERN = "chunk_{:05d}.npz"
# The arrays that are one per run, beside the chunks.
CONSTANTS_FILE = "constants.npz"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_FILE_MODE = 0o666 & ~_umask()


def write_npz(path, arrays: dict) -> Path:
    """np.savez(path, **arrays) through a temporary file in the same folder
    and a rename, without fsync (see `sync_files`). Returns the path."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.chmod(tmp, _FILE_MODE)  # mkstemp makes 0600; run files are for sharing
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **arrays)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def write_chunk(folder, index: int, arrays: dict) -> Path:
    """Writes chunk number `index` of `folder` (write_npz). Returns its path."""
    return write_npz(Path(folder) / CHUNK_PATTERN.format(index), arrays)


def sync_files(paths, folder=None) -> None:
    """fsync each of `paths` that still exists, then the folder (so that the
    renames are on disk too): the one fsync of a stream, at its end."""
    for path in paths:
        try:
            fd = os.open(path, os.O_RDONLY)
        except FileNotFoundError:
            continue
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    if folder is not None and Path(folder).is_dir():
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


class StreamLogger(DiscreteLeafSystem):
    """Logs named vector signals to chunk files.

    Input ports: one vector port per entry of `sizes` ({name: size}), with
      that name, kept in `self.inputs[name]`.
    Output ports: none.
    Rate: a periodic publish event at `period` s (offset 0), which reads every
      input and appends one row. The buffer is preallocated with `chunk_rows`
      rows and never grows; when full it is written to `out_dir` and reset.
    """

    def __init__(self, sizes: dict, period: float, out_dir, chunk_rows: int = 1000):
        super().__init__()
        period = positive_number(period, "period")
        chunk_rows = whole_number(chunk_rows, "chunk_rows", minimum=1)
        self._names = list(sizes)
        self._sizes = [int(sizes[k]) for k in self._names]
        self._offsets = np.cumsum([0, *self._sizes])
        self._out = Path(out_dir)
        self._out.mkdir(parents=True, exist_ok=True)
        self.chunk_rows = int(chunk_rows)
        # Column 0 is t.
        self._buffer = np.empty((self.chunk_rows, 1 + self._offsets[-1]))
        self._rows = 0
        self.num_chunks = 0
        self.num_rows_written = 0
        self.chunk_files: list[Path] = []
        self.inputs = {
            k: self.DeclareVectorInputPort(k, n)
            for k, n in zip(self._names, self._sizes, strict=True)
        }
        self._columns = [
            (self.inputs[k], slice(1 + self._offsets[i], 1 + self._offsets[i + 1]))
            for i, k in enumerate(self._names)
        ]
        self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)

    @property
    def rows_in_memory(self) -> int:
        return self._rows

    @property
    def buffer_rows(self) -> int:
        """The buffer's capacity in rows (the memory bound)."""
        return self._buffer.shape[0]

    def _publish(self, context):
        row = self._buffer[self._rows]
        row[0] = context.get_time()
        for port, columns in self._columns:
            row[columns] = port.Eval(context)
        self._rows += 1
        if self._rows == self.chunk_rows:
            self.flush()
        return EventStatus.Succeeded()

    def flush(self) -> None:
        """Writes the rows in memory as the next chunk (nothing if empty)."""
        if self._rows == 0:
            return
        data = self._buffer[: self._rows]
        arrays = {"t": data[:, 0].copy()}
        for i, k in enumerate(self._names):
            block = data[:, 1 + self._offsets[i] : 1 + self._offsets[i + 1]]
            arrays[k] = block[:, 0].copy() if self._sizes[i] == 1 else block.copy()
        self.chunk_files.append(write_chunk(self._out, self.num_chunks, arrays))
        self.num_chunks += 1
        self.num_rows_written += self._rows
        self._rows = 0

    def sync(self) -> None:
        """fsyncs the chunks written so far and their folder (`sync_files`)."""
        sync_files(self.chunk_files, self._out)


def chunk_paths(folder) -> list[Path]:
    """The chunk files of a folder, in order from chunk 0 up to the first
    one missing (temporary files excluded)."""
    folder = Path(folder)
    paths = []
    while (path := folder / CHUNK_PATTERN.format(len(paths))).is_file():
        paths.append(path)
    return paths


# What np.load raises on a file cut short or removed meanwhile.
_UNREADABLE = (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile)


def _load(path) -> dict | None:
    """The arrays of an .npz file, or None if it cannot be read whole."""
    try:
        with np.load(path) as npz:
            return {k: npz[k] for k in npz.files}
    except _UNREADABLE:  # truncated, or gone
        return None


def read_chunks(folder) -> dict:
    """Every chunk of `folder` concatenated, {name: array}, rows in time
    order, and the arrays of its constants.npz: the signals of the run. The
    rows stop at the first chunk missing or unreadable (a power cut's).
    An empty dict if there is no chunk."""
    parts: dict[str, list] = {}
    for path in chunk_paths(folder):
        arrays = _load(path)
        if arrays is None:
            break
        for k, v in arrays.items():
            parts.setdefault(k, []).append(v)
    signals = {k: np.concatenate(v) for k, v in parts.items()}
    constants = Path(folder) / CONSTANTS_FILE
    if signals and constants.is_file():
        signals.update(_load(constants) or {})
    return signals


def chunk_samples(folder) -> int:
    """The number of samples in the chunks of `folder` (read_chunks's rows),
    reading their times only."""
    n = 0
    for path in chunk_paths(folder):
        try:
            with np.load(path) as npz:
                n += len(npz["t"])
        except _UNREADABLE:
            break
    return n


__all__ = [
    "CONSTANTS_FILE",
    "StreamLogger",
    "chunk_paths",
    "chunk_samples",
    "read_chunks",
    "sync_files",
    "write_chunk",
    "write_npz",
]
