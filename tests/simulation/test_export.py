"""`export_mcap` round trips, read back by a reader that is not the writer:
the file is written with mcap-ros2-support and read with rosbags (its own
MCAP reader and CDR decoder, from the definitions in the file). Every
per-sample topic has one message a sample, stamped with the sample's
simulation time, and its values are the run's signals: an E4 run, a
tracking run that left only chunks (its pose from the plant state), and a
rendered-camera run whose video frames become CompressedImage messages."""

import shutil

import cv2
import numpy as np
from rosbags.highlevel import AnyReader

from cdpr_drake.cli import main
from cdpr_drake.simulation.export import export_mcap, read_counts, video_frame_times
from cdpr_drake.simulation.run_dir import read_run


def read_back(path) -> dict:
    """{topic: [(log time ns, message)]}, by rosbags."""
    out = {}
    with AnyReader([path]) as reader:
        for connection, ns, raw in reader.messages():
            message = reader.deserialize(raw, connection.msgtype)
            out.setdefault(connection.topic, []).append((ns, message))
    return out


def stamps(messages) -> np.ndarray:
    return np.array(
        [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in messages]
    )


def test_an_e4_run_round_trips(short_e4_run, tmp_path):
    run = tmp_path / "E4"
    shutil.copytree(short_e4_run.path, run)
    assert main(["export", str(run), "--mcap"]) == 0
    path = run / "run.mcap"
    s = short_e4_run.signals
    n = len(s["t"])
    ns = np.round(s["t"] * 1e9).astype(int)
    topics = read_back(path)
    per_sample = [
        "/cdpr/cables",
        "/cdpr/cables/tension_measured",
        "/cdpr/cables/velocity_vs",
        "/cdpr/cables/velocity_tca",
        "/cdpr/platform/pose",
        "/cdpr/platform/twist",
        "/cdpr/platform/pose_estimate",
        "/tf",
        "/cdpr/features",
        "/cdpr/stability",
        "/cdpr/signals/n_taut",
        "/cdpr/signals/target_visible",
        "/cdpr/signals/image_point",
    ]
    for topic in per_sample:
        assert len(topics[topic]) == n, topic
        np.testing.assert_array_equal([t for t, _ in topics[topic]], ns)
    assert len(topics["/cdpr/features_desired"]) == 1
    assert read_counts(path) == {t: len(m) for t, m in topics.items()}

    cables = [m for _, m in topics["/cdpr/cables"]]
    np.testing.assert_array_equal(stamps(topics["/cdpr/cables"]), ns)
    assert list(cables[0].name) == [f"C{i + 1}" for i in range(8)]
    np.testing.assert_array_equal([m.position for m in cables], s["cable_length"])
    np.testing.assert_array_equal([m.velocity for m in cables], s["cable_velocity"])
    np.testing.assert_array_equal([m.effort for m in cables], s["tension_true"])
    measured = [m.effort for _, m in topics["/cdpr/cables/tension_measured"]]
    np.testing.assert_array_equal(measured, s["tension_measured"])
    tca = [m.velocity for _, m in topics["/cdpr/cables/velocity_tca"]]
    np.testing.assert_array_equal(tca, s["cable_velocity_tca"])

    def poses(topic):
        ms = [m.pose for _, m in topics[topic]]
        p = [[q.position.x, q.position.y, q.position.z] for q in ms]
        # ROS's x y z w against the run's w x y z.
        quat = [
            [q.orientation.w, q.orientation.x, q.orientation.y, q.orientation.z]
            for q in ms
        ]
        return np.array(p), np.array(quat)

    p, quat = poses("/cdpr/platform/pose")
    np.testing.assert_array_equal(p, s["p_WP"])
    np.testing.assert_array_equal(quat, s["quat_WP"])
    p, quat = poses("/cdpr/platform/pose_estimate")
    np.testing.assert_array_equal(p, s["p_WP_hat"])
    np.testing.assert_array_equal(quat, s["quat_WP_hat"])
    twist = [m.twist for _, m in topics["/cdpr/platform/twist"]]
    np.testing.assert_array_equal(
        [[w.linear.x, w.linear.y, w.linear.z] for w in twist], s["v_WP"]
    )
    np.testing.assert_array_equal(
        [[w.angular.x, w.angular.y, w.angular.z] for w in twist], s["w_WP"]
    )
    tf = topics["/tf"][-1][1].transforms
    assert [x.child_frame_id for x in tf] == ["platform", "platform_estimate"]
    assert tf[0].header.frame_id == "world"
    np.testing.assert_array_equal(
        [m.data for _, m in topics["/cdpr/features"]], s["features"]
    )
    np.testing.assert_array_equal(
        [m.data for _, m in topics["/cdpr/stability"]], s["stability_min_eig"]
    )
    np.testing.assert_array_equal(
        [m.data for _, m in topics["/cdpr/signals/n_taut"]], s["n_taut"][:, None]
    )
    np.testing.assert_array_equal(
        topics["/cdpr/features_desired"][0][1].data, s["features_desired"]
    )


def test_a_killed_run_exports_its_chunks(tmp_path):
    # A tracking run keeps its chunks and no signals.npz, as a killed run
    # does; it logs the plant state, not p_WP.
    from cdpr_drake.model.tracking import load_tracking_scenario
    from cdpr_drake.simulation.tracking import run_tracking

    out = tmp_path / "tracking"
    scenario = load_tracking_scenario("tracking", ["duration_s=1.0", "laps=null"])
    run_tracking(scenario, out)
    assert not (out / "signals.npz").exists() and list((out / "signals").iterdir())
    _, s = read_run(out)
    done = export_mcap(out, tmp_path / "tracking.mcap")
    topics = read_back(done.path)
    n = len(s["t"])
    assert n >= 3 and done.counts["/cdpr/platform/pose"] == n
    ms = [m.pose for _, m in topics["/cdpr/platform/pose"]]
    state = s["state"]
    np.testing.assert_array_equal(
        [[q.position.x, q.position.y, q.position.z] for q in ms], state[:, 4:7]
    )
    np.testing.assert_array_equal([q.orientation.w for q in ms], state[:, 0])
    phase = [m.data for _, m in topics["/cdpr/signals/track_phase"]]
    np.testing.assert_array_equal(np.ravel(phase), s["track_phase"])


def test_the_camera_video_becomes_compressed_images(tmp_path):
    from cdpr_drake.model.scenario import load_scenario
    from cdpr_drake.simulation.closed_loop import run

    out = tmp_path / "E4r"
    scenario = load_scenario(
        "E4", ["camera.mode=rendered", "duration_s=0.2", "record=false"]
    )
    run(scenario, out)
    capture = cv2.VideoCapture(str(out / "camera.mp4"))
    frames = []
    while (frame := capture.read())[0]:
        frames.append(frame[1])
    assert len(frames) >= 4
    done = export_mcap(out)
    images = read_back(done.path)["/cdpr/camera/image/compressed"]
    assert len(images) == len(frames) == done.counts["/cdpr/camera/image/compressed"]
    meta, _ = read_run(out)
    times = video_frame_times(meta, len(frames))
    # One a camera period, latency/2 after the exposures, the last by the end.
    np.testing.assert_allclose(np.diff(times), 0.04)
    assert times[-1] <= meta["sim_time_s"] + 1e-9 < times[-1] + 0.04
    np.testing.assert_array_equal(
        [t for t, _ in images], np.round(times * 1e9).astype(int)
    )
    first = images[0][1]
    assert first.format == "jpeg"
    decoded = cv2.imdecode(np.frombuffer(bytes(first.data), np.uint8), cv2.IMREAD_COLOR)
    assert decoded.shape == frames[0].shape
    assert np.abs(decoded.astype(int) - frames[0]).mean() < 3.0  # JPEG at 90


def test_not_a_run_directory_is_one_line_exit_2(tmp_path, capsys):
    assert main(["export", str(tmp_path)]) == 2
    assert capsys.readouterr().err == (
        f"cdpr-drake: error: RUN_DIR: expected a run directory, got {tmp_path}\n"
    )
