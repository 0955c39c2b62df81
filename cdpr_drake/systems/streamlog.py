"""Signals streamed to disk in chunks, for runs of hours.

`StreamLogger` samples its vector inputs at a fixed period into a bounded
in-memory buffer of `chunk_rows` rows and, each time the buffer is full,
writes it to `DIR/chunk_00000.npz`, `chunk_00001.npz`, ... with an atomic
write (runlog.atomic_write), so memory stays bounded whatever the run's
length and an interrupted run keeps every chunk written so far (call
`flush()` on the way out to keep the rows of the last, partial chunk too).
`read_chunks(DIR)` concatenates the chunks back into one dict of arrays.

Each chunk holds one array per input (rows × size; size-1 inputs as 1-D
arrays) and "t", the sample times.
"""

from pathlib import Path

import numpy as np
from pydrake.systems.framework import EventStatus

from cdpr_drake.common.errors import positive_number, whole_number
from cdpr_drake.common.files import atomic_write
from cdpr_drake.systems.leaf_system import DiscreteLeafSystem

CHUNK_PATTERN = "chunk_{:05d}.npz"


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
        path = self._out / CHUNK_PATTERN.format(self.num_chunks)
        atomic_write(path, lambda f: np.savez(f, **arrays))
        self.num_chunks += 1
        self.num_rows_written += self._rows
        self._rows = 0


def chunk_paths(folder) -> list[Path]:
    """The chunk files of a folder, in order (temporary files excluded)."""
    return sorted(Path(folder).glob("chunk_[0-9][0-9][0-9][0-9][0-9].npz"))


def read_chunks(folder) -> dict:
    """Every chunk of `folder` concatenated: {name: array}, rows in time order.
    An empty dict if there is no chunk."""
    parts: dict[str, list] = {}
    for path in chunk_paths(folder):
        with np.load(path) as npz:
            for k in npz.files:
                parts.setdefault(k, []).append(npz[k])
    return {k: np.concatenate(v) for k, v in parts.items()}


__all__ = ["StreamLogger", "chunk_paths", "read_chunks"]
