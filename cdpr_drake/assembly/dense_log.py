"""Logging at any rate without an event of its own: the logs of add_loggers
when the log period is not a whole multiple of an event period the diagram
has already (a run logging at 500 Hz under a 25 Hz controller).

A periodic log event ends an integrator step at every sample: at 500 Hz the
integrator, which would take steps of up to 40 ms, takes 2 ms ones, and the
loop costs several times as much. `DenseLog` adds no event. The run harness
calls it after every integrator step (`step`), where it keeps

- the diagram's continuous state at the step's end (a copy of 29 numbers
  for Fig. 4), and
- after a step that began with discrete or unrestricted updates, the value
  of every "held" port: a port that depends on the discrete state alone
  (features, estimate, law, sensors, ...), constant over the step.

The samples (t_k = k · period) are computed from these when the logs are read
(`FindLog`, as a VectorLogSink's), vectorised: the continuous state by cubic
Hermite interpolation within the step holding t_k (the integrator's dense
output, here in numpy: Drake's refuses the steps of less than 2.2e-16 s that
two nearly equal event times make), from the step ends' states and their
derivatives (computed for the steps that hold samples only); the held ports
as their value over that step; the ports that depend on the continuous state
by the functions given for them (`DenseSpec.from_state`: the plant's state,
the winches' lengths and velocities, the tensions). A sample at a step's end
is that end's state itself and the held values before that end's updates,
as a periodic log event there would see them: at the instants where both
log, the values are those of a log at the coarser rate, bit for bit.
"""

import dataclasses

import numpy as np
from pydrake.systems.framework import DiagramBuilder, OutputPort
from pydrake.systems.primitives import Multiplexer

# A sample this close to a step's end (s) is taken at that end: sample times
# computed as k · period differ from event times by rounding only.
SNAP_S = 1.0e-9


@dataclasses.dataclass
class DenseSpec:
    """How a DenseLog computes what depends on the continuous state.

    from_state: port name -> (size, fn(rows) -> (N × size)): the ports that
      depend on the continuous state, from `StateRows` of the samples.
    derivatives: continuous system -> (fn(rows) -> (N × n), reads_held):
      each continuous system's state derivative (its n states) at rows of
      states; reads_held says whether it reads held ports (the winches read
      their command), else it is evaluated once per step end.
    inputs: port name -> OutputPort: held ports the functions read
      (rows.held(name)) that are not logged themselves.
    """

    from_state: dict
    derivatives: dict
    inputs: dict = dataclasses.field(default_factory=dict)


class StateRows:
    """Rows of states and held values, as the DenseSpec functions read them:
    `state(system)` (N × its continuous states) and `held(name)` (N × the
    port's size)."""

    def __init__(self, x: np.ndarray, held: np.ndarray, log: "DenseLog"):
        self.x = x
        self._held = held
        self._log = log

    def state(self, system) -> np.ndarray:
        return self.x[:, self._log.state_slices[system]]

    def held(self, name: str) -> np.ndarray:
        return self._held[:, self._log.held_rows[name]]


class _Log:
    """What DenseLog.FindLog gives: VectorLog's sample_times, data (size ×
    N, one column per sample) and num_samples."""

    def __init__(self, t: np.ndarray, data: np.ndarray):
        self._t = t
        self._data = data

    def num_samples(self) -> int:
        return len(self._t)

    def sample_times(self) -> np.ndarray:
        return self._t

    def data(self) -> np.ndarray:
        return self._data


class DenseLog:
    """The logs of `ports` (name -> OutputPort) every `period` s, without
    an event (the module's docstring). Built by `add_dense_log`; the run
    harness calls `start(simulator)` after Simulator.Initialize and
    `step(root_context)` after every integrator step (with a Simulator of
    one's own: `attach(simulator)` before Initialize). `FindLog(root_context)`
    gives the samples up to the context's time: rows in the order of
    `ports`, each of its size (as add_loggers' one VectorLogSink); nothing
    before it is started."""

    def __init__(
        self,
        ports: dict,
        spec: DenseSpec,
        period: float,
        held_port: OutputPort,
        held_rows: dict,
        grid_period: float | None = None,
    ):
        self.period = float(period)
        self.spec = spec
        self.held_port = held_port
        self.held_rows = held_rows
        self.names = list(ports)
        self.sizes = {k: p.size() for k, p in ports.items()}
        # Samples on the coarser event grid are computed as its event times
        # are (j · grid_period), so that the two logs meet there exactly.
        self.ratio = None
        if grid_period is not None:
            r = grid_period / self.period
            if abs(r - round(r)) < 1e-9 and round(r) > 1:
                self.ratio, self.grid_period = int(round(r)), float(grid_period)
        self.simulator = None
        self.state_slices = {}
        self._reset_log()

    def _reset_log(self) -> None:
        width = sum(self.sizes.values())
        self._t = np.empty(0)
        self._data = np.empty((0, width))
        self._n = 0
        self._next_k = 0
        self._T, self._X, self._seg = [], [], []
        self._held_values = []

    def sample_time(self, k: np.ndarray) -> np.ndarray:
        if self.ratio is None:
            return k * self.period
        j, i = np.divmod(k, self.ratio)
        return j * self.grid_period + i * self.period

    # --- the run -------------------------------------------------------------

    def start(self, simulator) -> None:
        """Keeps the simulator, finds each continuous system's states in the
        diagram's and checks that the held ports read no continuous state
        (nor the time); then keeps the state at the start."""
        self.simulator = simulator
        root = simulator.get_context()
        diagram = simulator.get_system()
        self._held_context = self.held_port.get_system().GetMyContextFromRoot(root)
        self._find_slices(diagram, root)
        self._check_held(diagram, root)
        self._reset_log()
        self._updates = self._num_updates()
        self._held_values.append(self.held_port.Eval(self._held_context))
        self._T.append(root.get_time())
        self._X.append(root.get_continuous_state_vector().CopyToVector())
        self._seg.append(0)

    def attach(self, simulator) -> None:
        """Feeds the log from `simulator`'s monitor, for a Simulator of one's
        own (the run harness calls start and step itself): call before
        Simulator.Initialize, whose monitor call starts the log. Replaces
        the simulator's monitor."""

        def monitor(root_context):
            if self.simulator is None:
                self.start(simulator)
            else:
                self.step(root_context)

        self.simulator = None
        simulator.set_monitor(monitor)

    def _num_updates(self) -> int:
        s = self.simulator
        return s.get_num_discrete_updates() + s.get_num_unrestricted_updates()

    def step(self, root_context) -> None:
        """After every integrator step: keeps its end, and the held values
        when the step began with updates."""
        self._T.append(root_context.get_time())
        self._X.append(root_context.get_continuous_state_vector().CopyToVector())
        n = self._num_updates()
        if n != self._updates:
            self._updates = n
            self._held_values.append(self.held_port.Eval(self._held_context))
        self._seg.append(len(self._held_values) - 1)

    def _find_slices(self, diagram, root) -> None:
        n = root.num_continuous_states()
        probe = root.Clone()
        probe.SetContinuousState(np.arange(n, dtype=float))
        self.state_slices = {}
        for system in self.spec.derivatives:
            x = system.GetMyContextFromRoot(probe).get_continuous_state_vector()
            index = x.CopyToVector().astype(int)
            if index.size:
                self.state_slices[system] = slice(index[0], index[-1] + 1)
        covered = sum(s.stop - s.start for s in self.state_slices.values())
        if covered != n:
            raise RuntimeError(
                f"DenseLog: the derivatives cover {covered} of the diagram's "
                f"{n} continuous states"
            )

    def _check_held(self, diagram, root) -> None:
        """A held port must not change with the continuous state or time."""
        before = self.held_port.Eval(self._held_context)
        probe = root.Clone()
        probe.SetTime(root.get_time() + 0.0123)
        x = probe.get_continuous_state_vector().CopyToVector()
        probe.SetContinuousState(x * (1 + 1e-6) + 1e-6)
        try:
            after = self.held_port.Eval(
                self.held_port.get_system().GetMyContextFromRoot(probe)
            )
        except Exception:  # a port that reads the state may refuse a perturbed one
            after = np.full_like(before, np.inf)
        changed = [
            name
            for name, rows in self.held_rows.items()
            if not np.array_equal(before[rows], after[rows], equal_nan=True)
        ]
        if changed:
            raise RuntimeError(
                f"DenseLog: {', '.join(changed)} depend on the continuous "
                "state or the time: give them a from_state function"
            )

    # --- the samples -----------------------------------------------------------

    def FindLog(self, root_context) -> _Log:
        """The log up to the run's time (every sample at or before the last
        step's end), computed from what the steps kept."""
        if self.simulator is not None:
            self._compute()
        return _Log(self._t[: self._n], self._data[: self._n].T)

    def _compute(self) -> None:
        T = np.array(self._T)
        k_end = int(np.floor((T[-1] + SNAP_S) / self.period)) + 1
        k = np.arange(self._next_k, k_end)
        t = self.sample_time(k.astype(float))
        t = t[t <= T[-1] + SNAP_S]
        if t.size == 0:
            return
        X = np.array(self._X)
        seg = np.array(self._seg)
        held_values = np.array(self._held_values)
        # j: the step end at or after t; a sample within SNAP_S of an end is
        # taken at that end (before it, or after it: then the earlier end).
        j = np.searchsorted(T, t, side="left")
        j = np.minimum(j, len(T) - 1)
        at_end = np.abs(T[j] - t) <= SNAP_S
        after = ~at_end & (j > 0)
        back = after & (t - T[np.maximum(j - 1, 0)] <= SNAP_S)
        j = np.where(back, j - 1, j)
        at_end |= back
        t = np.where(at_end, T[j], t)
        held = held_values[seg[j]]
        x = X[j].copy()
        inside = np.flatnonzero(~at_end)
        if inside.size:
            x[inside] = self._hermite(T, X, seg, held_values, j[inside], t[inside])
        rows = StateRows(x, held, self)
        columns = []
        for name in self.names:
            if name in self.spec.from_state:
                size, fn = self.spec.from_state[name]
                columns.append(np.asarray(fn(rows), dtype=float).reshape(-1, size))
            else:
                columns.append(held[:, self.held_rows[name]])
        self._append(t, np.hstack(columns))
        self._next_k += len(t)
        # Keep the last step end: the next segment starts there.
        last = len(T) - 1
        first_held = seg[last]
        self._T, self._X = [self._T[last]], [self._X[last]]
        self._held_values = self._held_values[first_held:]
        self._seg = [0]

    def _hermite(self, T, X, seg, held_values, j, t) -> np.ndarray:
        """The cubic Hermite interpolant of the step ending at T[j] (j ≥ 1)
        at times t, from its ends' states and derivatives, the step's held
        values read at both ends."""
        steps, where = np.unique(j, return_inverse=True)
        h_left = held_values[seg[steps]]
        x0, x1 = X[steps - 1], X[steps]
        d0, d1 = np.empty_like(x0), np.empty_like(x1)
        ends = np.unique(np.concatenate([steps - 1, steps]))
        for system, (fn, reads_held) in self.spec.derivatives.items():
            s = self.state_slices.get(system)
            if s is None:
                continue
            if reads_held:
                d0[:, s] = fn(StateRows(x0, h_left, self))
                d1[:, s] = fn(StateRows(x1, h_left, self))
            else:
                d = fn(StateRows(X[ends], held_values[seg[ends]], self))
                d0[:, s] = d[np.searchsorted(ends, steps - 1)]
                d1[:, s] = d[np.searchsorted(ends, steps)]
        t0, t1 = T[steps - 1][where], T[steps][where]
        h = (t1 - t0)[:, None]
        s = ((t - t0) / (t1 - t0))[:, None]
        s2, s3 = s * s, s * s * s
        return (
            (2 * s3 - 3 * s2 + 1) * x0[where]
            + (s3 - 2 * s2 + s) * h * d0[where]
            + (-2 * s3 + 3 * s2) * x1[where]
            + (s3 - s2) * h * d1[where]
        )

    def _append(self, t: np.ndarray, data: np.ndarray) -> None:
        n = self._n + len(t)
        if n > len(self._t):  # grows by doubling: appending stays linear
            capacity = max(n, 2 * len(self._t), 64)
            grown_t = np.empty(capacity)
            grown = np.empty((capacity, self._data.shape[1]))
            grown_t[: self._n], grown[: self._n] = (
                self._t[: self._n],
                self._data[: self._n],
            )
            self._t, self._data = grown_t, grown
        self._t[self._n : n] = t
        self._data[self._n : n] = data
        self._n = n


def add_dense_log(
    builder: DiagramBuilder,
    ports: dict,
    period: float,
    spec: DenseSpec,
    *,
    name: str = "log",
    grid_period: float | None = None,
) -> DenseLog:
    """A DenseLog of `ports` every `period` s: the held ports (those not in
    spec.from_state, and spec.inputs) through one Multiplexer
    ("<name>_held"), which it evaluates after the steps that began with
    updates. `grid_period`: an event period of the diagram that a whole
    number of log periods make (the controller's), whose instants the
    samples then hit exactly."""
    held = {k: p for k, p in ports.items() if k not in spec.from_state}
    held.update(spec.inputs)
    rows, start = {}, 0
    for key, port in held.items():
        rows[key] = slice(start, start + port.size())
        start += port.size()
    mux = builder.AddNamedSystem(
        f"{name}_held", Multiplexer([p.size() for p in held.values()])
    )
    for i, port in enumerate(held.values()):
        builder.Connect(port, mux.get_input_port(i))
    return DenseLog(ports, spec, period, mux.get_output_port(), rows, grid_period)
