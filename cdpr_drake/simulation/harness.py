"""What every run shares: interrupts (SIGINT, SIGTERM), the progress bar, the
advance loop, and the failure checks."""

import contextlib
import math
import signal
import sys
import threading
import time

import numpy as np


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised as an interrupt so that a run catches it where it
    catches Ctrl-C and keeps what it has simulated. Exit status 143."""


# The conventional exit status of a process ended by a signal: 128 + signal.
EXIT_STATUS = {"SIGINT": 130, "SIGTERM": 143}


def interrupt_signal(e: BaseException) -> str:
    """The signal behind an interrupt: "SIGTERM" for Terminated, else "SIGINT"."""
    return "SIGTERM" if isinstance(e, Terminated) else "SIGINT"


def interrupt_reason(signal_name: str) -> str:
    """meta.json's failure text of a run ended by SIGINT or SIGTERM."""
    if signal_name == "SIGTERM":
        return "terminated by SIGTERM"
    return "interrupted by the user (SIGINT)"


@contextlib.contextmanager
def sigterm_interrupts():
    """Within the block, SIGTERM raises Terminated (a KeyboardInterrupt);
    the previous handler is restored after. Does nothing off the main thread,
    where Python cannot install signal handlers."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise Terminated("terminated by SIGTERM")

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextlib.contextmanager
def signals_ignored():
    """Within the block, SIGINT and SIGTERM are ignored: for the last writes
    of a run, so that a second Ctrl-C cannot leave meta.json saying
    "running"."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {
        s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)
    }
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


class Progress:
    """A one-line progress bar on a terminal; silent otherwise (logs, CI)."""

    def __init__(self, total: float, label: str, stream=None):
        self.total = total
        self.label = label
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty()
        self.start = time.perf_counter()

    def update(self, value: float) -> None:
        if not self.enabled:
            return
        frac = min(max(value / self.total, 0.0), 1.0) if self.total > 0 else 1.0
        n = int(30 * frac)
        elapsed = time.perf_counter() - self.start
        self.stream.write(
            f"\r{self.label} [{'#' * n}{'.' * (30 - n)}] "
            f"{value:6.2f}/{self.total:.2f} s sim, {elapsed:5.1f} s wall"
        )
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


def advance(simulator, t_final: float, label: str = "simulating", chunks: int = 100):
    """AdvanceTo(t_final) in chunks, showing progress on a terminal. Returns
    the wall time of the simulation loop."""
    bar = Progress(t_final, label)
    t0 = simulator.get_context().get_time()
    start = time.perf_counter()
    try:
        for k in range(1, chunks + 1):
            t = t0 + (t_final - t0) * k / chunks
            status = simulator.AdvanceTo(t)
            bar.update(simulator.get_context().get_time())
            if status.reason() == status.ReturnReason.kReachedTerminationCondition:
                break  # a monitor ended the run (e.g. converged)
    finally:
        bar.close()
    return time.perf_counter() - start


class FailureChecks:
    """The failures every closed-loop run watches for, shared by the E-type
    runs and the tracking runs: a state that is not finite, a platform faster
    than `max_speed` (unstable), a tension above `max_tension`, and the target
    out of sight for longer than `lost_timeout`. `check` returns the one
    sentence for meta.json, or None."""

    def __init__(self, max_speed: float, max_tension: float, lost_timeout: float):
        self.max_speed = max_speed
        self.max_tension = max_tension
        self.lost_timeout = lost_timeout
        self.lost_since = None

    def check(self, t: float, x, tau, visible: bool) -> str | None:
        x = np.asarray(x, dtype=float)
        if not np.isfinite(x).all():
            return "the platform state is not finite"
        v = x[10:13]
        speed = math.sqrt(float(v @ v))  # np.linalg.norm, without its overhead
        if speed > self.max_speed:
            return (
                f"the platform is unstable: it moved at {speed:.2f} m/s at t = "
                f"{t:.2f} s, above end.max_speed_m_per_s = {self.max_speed:g}"
            )
        if np.max(tau) > self.max_tension:
            i = int(np.argmax(tau))
            return (
                f"tension limit: C{i + 1} reached {tau[i]:.1f} N at t = {t:.2f} s, "
                f"above the cable's limit of {self.max_tension:g} N"
            )
        if visible:
            self.lost_since = None
            return None
        self.lost_since = t if self.lost_since is None else self.lost_since
        if t - self.lost_since > self.lost_timeout:
            return (
                f"target out of view: the tag was out of sight for more than "
                f"{self.lost_timeout:g} s (since t = {self.lost_since:.2f} s)"
            )
        return None
