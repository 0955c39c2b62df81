"""StreamLogger alone: chunks on disk, bounded memory, exact read-back, and
an interrupted simulation keeps its chunks."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.systems.streamlog import StreamLogger, chunk_paths, read_chunks


class _Ramp(LeafSystem):
    """Outputs a (1) = t and b (3) = [t, 2t, t²]."""

    def __init__(self):
        super().__init__()
        self.a = self.DeclareVectorOutputPort(
            "a", 1, lambda c, o: o.SetAtIndex(0, c.get_time())
        )
        self.b = self.DeclareVectorOutputPort(
            "b",
            3,
            lambda c, o: o.SetFromVector(
                [c.get_time(), 2 * c.get_time(), c.get_time() ** 2]
            ),
        )


def _logged(tmp_path, chunk_rows, t_final, stop_at=None):
    builder = DiagramBuilder()
    ramp = builder.AddSystem(_Ramp())
    logger = builder.AddSystem(
        StreamLogger({"a": 1, "b": 3}, 0.1, tmp_path, chunk_rows=chunk_rows)
    )
    builder.Connect(ramp.a, logger.inputs["a"])
    builder.Connect(ramp.b, logger.inputs["b"])
    simulator = Simulator(builder.Build())
    peak = [0]

    def monitor(context):
        peak[0] = max(peak[0], logger.rows_in_memory)
        if stop_at is not None and context.get_time() >= stop_at:
            raise KeyboardInterrupt
        return EventStatus.DidNothing()

    simulator.set_monitor(monitor)
    simulator.get_mutable_integrator().set_maximum_step_size(0.05)
    try:
        simulator.AdvanceTo(t_final)
    except KeyboardInterrupt:
        pass
    return logger, peak[0]


def test_chunks_bounded_memory_and_exact_read_back(tmp_path):
    logger, peak = _logged(tmp_path, chunk_rows=7, t_final=2.0)
    # Samples at t = 0, 0.1, ..., 2.0: 21 rows, three full chunks.
    assert [p.name for p in chunk_paths(tmp_path)] == [
        "chunk_00000.npz",
        "chunk_00001.npz",
        "chunk_00002.npz",
    ]
    assert logger.buffer_rows == 7 and peak < 7
    logger.flush()  # nothing left: no empty chunk
    assert len(chunk_paths(tmp_path)) == 3
    data = read_chunks(tmp_path)
    t = np.arange(21) * 0.1
    np.testing.assert_allclose(data["t"], t, atol=1e-12)
    np.testing.assert_array_equal(data["a"], data["t"])
    np.testing.assert_array_equal(
        data["b"], np.stack([data["t"], 2 * data["t"], data["t"] ** 2], axis=1)
    )
    # Each chunk on its own is its rows, in order.
    with np.load(chunk_paths(tmp_path)[1]) as npz:
        np.testing.assert_allclose(npz["t"], t[7:14], atol=1e-12)


def test_interrupted_run_keeps_its_chunks_and_the_partial_buffer(tmp_path):
    logger, _ = _logged(tmp_path, chunk_rows=5, t_final=10.0, stop_at=1.22)
    assert len(chunk_paths(tmp_path)) == 2  # t = 0 … 0.9 on disk
    assert not list(tmp_path.glob(".*tmp"))  # no half-written file
    logger.flush()  # what a run does on its way out
    data = read_chunks(tmp_path)
    # Every sample up to the interrupt (t ≥ 1.22, at the monitor's next call).
    n = len(data["t"])
    assert 13 <= n <= 14
    np.testing.assert_allclose(data["t"], np.arange(n) * 0.1, atol=1e-12)


def test_read_chunks_of_an_empty_folder(tmp_path):
    assert read_chunks(tmp_path) == {}


def test_bad_parameters(tmp_path):
    with pytest.raises(ConfigError, match="chunk_rows"):
        StreamLogger({"a": 1}, 0.1, tmp_path, chunk_rows=0)
    with pytest.raises(ConfigError, match="period"):
        StreamLogger({"a": 1}, 0.0, tmp_path)
