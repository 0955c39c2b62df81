"""The chunk format (systems.streamlog) and the streaming sinks: chunks read
back in order with their constants, a reader that stops at the first chunk
a power cut left missing or cut short, and, on real runs streamed in many
chunks, every field of signals.npz bit for bit in the chunks."""

import numpy as np
import pytest

from cdpr_drake.assembly.plant_demo import PlantDemoConfig
from cdpr_drake.model.robot import load_robot
from cdpr_drake.model.scenario import load_scenario
from cdpr_drake.model.tracking import load_tracking_scenario
from cdpr_drake.simulation.closed_loop import setup_run
from cdpr_drake.simulation.harness import simulate_to_outcome
from cdpr_drake.simulation.plant_demo import setup_plant_demo
from cdpr_drake.simulation.run_dir import RUN_SIGNALS
from cdpr_drake.simulation.tracking import setup_tracking
from cdpr_drake.systems.streamlog import (
    CONSTANTS_FILE,
    chunk_paths,
    chunk_samples,
    read_chunks,
    sync_files,
    write_chunk,
    write_npz,
)


def _write(folder, rows=(3, 2, 4)):
    t0 = 0
    for k, n in enumerate(rows):
        t = np.arange(t0, t0 + n, dtype=float)
        write_chunk(folder, k, {"t": t, "x": np.stack([t, 2 * t], axis=1)})
        t0 += n
    return t0


def test_chunks_read_back_in_order_with_their_constants(tmp_path):
    n = _write(tmp_path)
    write_npz(tmp_path / CONSTANTS_FILE, {"goal": np.array([1.0, 2.0])})
    s = read_chunks(tmp_path)
    np.testing.assert_array_equal(s["t"], np.arange(n))
    np.testing.assert_array_equal(s["x"][:, 1], 2 * np.arange(n))
    np.testing.assert_array_equal(s["goal"], [1.0, 2.0])  # not concatenated
    assert chunk_samples(tmp_path) == n
    # numpy alone reads a chunk; no temporary file is left.
    with np.load(tmp_path / "chunk_00001.npz") as z:
        assert sorted(z.files) == ["t", "x"] and len(z["t"]) == 2
    assert not list(tmp_path.glob(".*"))
    sync_files([*chunk_paths(tmp_path), tmp_path / "gone.npz"], tmp_path)


def test_the_reader_stops_at_a_chunk_cut_short_or_missing(tmp_path):
    _write(tmp_path)
    path = tmp_path / "chunk_00001.npz"
    path.write_bytes(path.read_bytes()[:40])  # what a power cut may leave
    assert list(read_chunks(tmp_path)["t"]) == [0.0, 1.0, 2.0]
    assert chunk_samples(tmp_path) == 3
    path.unlink()  # a gap: chunk 2 is not read after it
    assert [p.name for p in chunk_paths(tmp_path)] == ["chunk_00000.npz"]
    assert list(read_chunks(tmp_path)["t"]) == [0.0, 1.0, 2.0]
    assert read_chunks(tmp_path / "none") == {}


def _assert_same(chunks, whole):
    assert set(chunks) == set(whole)
    for k, v in whole.items():
        assert chunks[k].dtype == v.dtype, k
        np.testing.assert_array_equal(chunks[k], v, err_msg=k)


@pytest.mark.parametrize(
    "law, period, rate",
    # 0: a chunk per sample; 500 Hz: a log without events (DenseLog).
    [("2.5d", 0.02, 25), ("ibvs", 0.02, 25), ("2.5d", 0.0, 25), ("2.5d", 0.0, 500)],
)
def test_an_e_type_run_streams_every_field_of_signals_npz(tmp_path, law, period, rate):
    scenario = load_scenario(
        "E4",
        ["duration_s=2.0", "record=false", f"servo.law={law}", f"log_rate_hz={rate}"],
    )
    setup, _ = setup_run(scenario, signals_dir=tmp_path)
    setup.stream_period_s = period
    outcome, whole = simulate_to_outcome(setup)
    assert outcome.status == "ok"
    assert len(chunk_paths(tmp_path)) >= 3
    assert set(RUN_SIGNALS) <= set(whole)
    chunks = read_chunks(tmp_path)
    # The chunks stop at the last stream; the rest is in signals.npz only.
    n = len(chunks["t"])
    assert 0 < n <= len(whole["t"]) and setup.sink.samples == len(whole["t"])
    per_run = {"features_desired", "features_ibvs_desired"}
    _assert_same(chunks, {k: v if k in per_run else v[:n] for k, v in whole.items()})


def test_tracking_streams_its_chunks_by_wall_time_and_the_same_rows(tmp_path):
    overrides = ["duration_s=2.0", "laps=null", "log_rate_hz=50.0"]
    scenario = load_tracking_scenario("tracking", overrides)
    often, _, _ = setup_tracking(scenario, out=tmp_path / "often")
    often.stream_period_s = 0.02
    simulate_to_outcome(often)
    never, _, _ = setup_tracking(scenario, out=tmp_path / "never")
    never.stream_period_s = 1.0e9
    simulate_to_outcome(never)
    # 101 rows: one chunk of chunk_rows unless streamed by wall time.
    assert len(chunk_paths(tmp_path / "never" / "signals")) == 1
    assert len(chunk_paths(tmp_path / "often" / "signals")) >= 3
    _assert_same(
        read_chunks(tmp_path / "often" / "signals"),
        read_chunks(tmp_path / "never" / "signals"),
    )


def test_the_plant_demo_streams_every_field_of_its_signals(tmp_path):
    config = PlantDemoConfig(duration_s=2.0, log_rate_hz=200.0, record=False)
    setup = setup_plant_demo(load_robot("acrobot"), config, signals_dir=tmp_path)
    setup.stream_period_s = 0.005
    outcome, whole = simulate_to_outcome(setup)
    assert outcome.status == "ok" and len(chunk_paths(tmp_path)) >= 2
    chunks = read_chunks(tmp_path)
    _assert_same(chunks, {k: v[: len(chunks["t"])] for k, v in whole.items()})
