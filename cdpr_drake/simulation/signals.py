"""Where a run's signals go: the signal sinks of the run harness.

A sink is told when each slice of the simulation loop ends (`advanced`) and
is closed once on every way out of the loop, with SIGINT and SIGTERM ignored
(`close`). Today's two sinks:

- `LoggedSignals`: Drake VectorLogSinks in the diagram, read once at the end
  into the fields of signals.npz (E-type runs, the plant demo);
- `StreamedSignals`: a StreamLogger in the diagram that writes its chunks as
  the run goes; closing writes the last, partial chunk (tracking).

Both keep what was logged up to the moment the loop stopped, whatever
stopped it.
"""

import numpy as np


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


class SignalSink:
    """The interface of a run's signal sink (see the module's docstring).
    The base class keeps nothing."""

    def advanced(self, root_context) -> None:
        """Called after each slice of the simulation loop."""

    def close(self, root_context) -> dict | None:
        """Called once, at the end, with signals ignored. Returns the signals
        to keep (a run writes them to signals.npz), or None when they are on
        disk already."""
        return None


class LoggedSignals(SignalSink):
    """Signals held by the diagram's VectorLogSinks {name: logger} and read
    once, when the run ends (`read_loggers`); `derive(signals)`, if given,
    adds the signals computed from the logged ones, in place."""

    def __init__(self, loggers: dict, derive=None):
        self.loggers = loggers
        self.derive = derive

    def close(self, root_context) -> dict:
        signals = read_loggers(self.loggers, root_context)
        if self.derive is not None:
            self.derive(signals)
        return signals


class StreamedSignals(SignalSink):
    """Signals that a StreamLogger (systems.streamlog) writes in chunks while
    the run goes; closing writes the rows still in memory as the last chunk.
    A None logger (a run without a directory) keeps nothing."""

    def __init__(self, logger):
        self.logger = logger

    def close(self, root_context) -> None:
        if self.logger is not None:
            self.logger.flush()
        return None
