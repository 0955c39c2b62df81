"""Where a run's signals go: the signal sinks of the run harness, the one
place where signals reach disk.

A sink is told when each slice of the simulation loop ends (`advanced`),
is asked about once a second of wall time, between integrator steps, to
write the signals logged since the last time as a chunk (`stream`: the
chunk format is systems.streamlog's), and is closed once on every way out
of the loop, with SIGINT and SIGTERM ignored (`close`). A process killed
outright (SIGKILL, the out-of-memory killer) thus keeps its signals up to
the last chunk: at most about a second of wall time is lost. The two sinks:

- `LoggedSignals`: Drake VectorLogSinks in the diagram (E-type runs, the
  plant demo), or a DenseLog (assembly/dense_log.py: a log at a rate the
  controller's events do not make, computed from every step's end, which
  the sink starts and feeds after every step). Each chunk holds every
  field of signals.npz for its samples, the derived ones (p_WP from the
  state, stability_min_eig, n_taut, ...) computed from the chunk's logged
  rows as it is written; closing reads the whole logs into signals.npz as
  before (the run directory then drops the chunks, which signals.npz
  supersedes).
- `StreamedSignals`: a StreamLogger in the diagram that writes its chunks
  itself (tracking); streaming and closing flush its buffer, and closing
  fsyncs the chunks.

Both keep what was logged up to the moment the loop stopped, whatever
stopped it.
"""

from pathlib import Path

import numpy as np

from cdpr_drake.systems.streamlog import (
    CONSTANTS_FILE,
    write_chunk,
    write_npz,
)


def state_signals(t, x) -> dict:
    """signals.npz fields from logged plant states x (N × 13): the time, the
    platform's position, its unit quaternion and its twist in W."""
    q = x[:, 0:4] / np.linalg.norm(x[:, 0:4], axis=1, keepdims=True)
    return {
        "t": t,
        "p_WP": x[:, 4:7],
        "quat_WP": q,
        "w_WP": x[:, 7:10],
        "v_WP": x[:, 10:13],
    }


def read_loggers(loggers: dict, root_context) -> dict:
    """The logs of VectorLogSinks {name: logger} as signals.npz fields: the
    "state" logger (the plant's 13-vector) gives t and the platform's pose
    and twist (`state_signals`), every other one a (N × size) array of its
    name, cut to the state's N samples."""
    logs = {k: v.FindLog(root_context) for k, v in loggers.items()}
    state = logs.pop("state")
    signals = state_signals(state.sample_times(), state.data().T)
    n = len(signals["t"])
    for name, log in logs.items():
        signals[name] = log.data().T[:n]
    return signals


def read_logger_rows(loggers: dict, root_context, start: int, stop: int) -> dict:
    """Rows start:stop of `read_loggers`'s fields, read from the logs alone
    (the same values, element by element)."""
    logs = {k: v.FindLog(root_context) for k, v in loggers.items()}
    state = logs.pop("state")
    t = state.sample_times()[start:stop]
    signals = state_signals(t, state.data().T[start:stop])
    for name, log in logs.items():
        signals[name] = log.data().T[start:stop]
    return signals


def _is_dense(logger) -> bool:
    return callable(getattr(getattr(logger, "sink", None), "step", None))


class SignalSink:
    """The interface of a run's signal sink (see the module's docstring).
    The base class keeps nothing. `samples` is the number of samples on
    disk (or, once closed, kept)."""

    samples = 0

    def start(self, simulator) -> None:
        """Called once after Simulator.Initialize, before the loop."""

    def step_hook(self):
        """A callable(root_context) to call after every integrator step, or
        None (the default: none)."""
        return None

    def advanced(self, root_context) -> None:
        """Called after each slice of the simulation loop."""

    def stream(self, root_context) -> None:
        """Called about once a second of wall time, between integrator steps:
        writes the samples logged since the last call as the next chunk."""

    def close(self, root_context) -> dict | None:
        """Called once, at the end, with signals ignored. Returns the signals
        to keep (a run writes them to signals.npz), or None when they are on
        disk already."""
        return None


class LoggedSignals(SignalSink):
    """Signals held by the diagram's VectorLogSinks {name: logger} and read
    whole when the run ends (`read_loggers`); `derive(signals)`, if given,
    adds the per-sample signals computed from the logged ones, in place, and
    `constants` ({name: array}) are added as they are. With `folder`, each
    `stream` writes the samples logged since the last one as a chunk there,
    derived signals included, and the constants once, beside them."""

    def __init__(self, loggers: dict, derive=None, constants=None, folder=None):
        self.loggers = loggers
        # The loggers' DenseLogs (assembly/dense_log.py), fed after every step.
        dense = {id(v.sink): v.sink for v in loggers.values() if _is_dense(v)}
        self.dense = list(dense.values())
        self.derive = derive
        self.constants = dict(constants or {})
        self.folder = Path(folder) if folder is not None else None
        self.num_chunks = 0
        self.files: list[Path] = []

    def start(self, simulator) -> None:
        for log in self.dense:
            log.start(simulator)

    def step_hook(self):
        if not self.dense:
            return None
        if len(self.dense) == 1:
            return self.dense[0].step
        steps = [log.step for log in self.dense]

        def step(root_context):
            for s in steps:
                s(root_context)

        return step

    def _signals(self, signals: dict) -> dict:
        if self.derive is not None:
            self.derive(signals)
        signals.update(self.constants)
        return signals

    def stream(self, root_context) -> None:
        if self.folder is None:
            return
        # Every logger samples at the same events; the fewest is what all have.
        n = min(v.FindLog(root_context).num_samples() for v in self.loggers.values())
        if n <= self.samples:
            return
        # Derived over two rows at least (one before the chunk's, or its only
        # one twice): numpy multiplies a stack of one 3×3 through BLAS, which
        # may round otherwise than the whole run's stack.
        start = max(self.samples - 1, 0)
        chunk = read_logger_rows(self.loggers, root_context, start, n)
        if n - start < 2:
            chunk = {k: np.concatenate([v, v]) for k, v in chunk.items()}
        if self.derive is not None:
            self.derive(chunk)
        rows = slice(self.samples - start, n - start)
        chunk = {k: v[rows] for k, v in chunk.items()}
        if self.num_chunks == 0:
            self.folder.mkdir(parents=True, exist_ok=True)
            if self.constants:
                self.files.append(
                    write_npz(self.folder / CONSTANTS_FILE, self.constants)
                )
        self.files.append(write_chunk(self.folder, self.num_chunks, chunk))
        self.num_chunks += 1
        self.samples = n

    def close(self, root_context) -> dict:
        signals = self._signals(read_loggers(self.loggers, root_context))
        self.samples = len(signals["t"])
        return signals


class StreamedSignals(SignalSink):
    """Signals that a StreamLogger (systems.streamlog) writes in chunks while
    the run goes: each `stream` writes the rows in its buffer as a chunk,
    and closing writes the last ones and fsyncs the chunks. A None logger
    (a run without a directory) keeps nothing."""

    def __init__(self, logger):
        self.logger = logger

    def stream(self, root_context) -> None:
        if self.logger is not None:
            self.logger.flush()
            self.samples = self.logger.num_rows_written

    def close(self, root_context) -> None:
        if self.logger is not None:
            self.logger.flush()
            self.logger.sync()
            self.samples = self.logger.num_rows_written
        return None
