"""CameraVideo draws each frame with the detection made from that frame.

FeatureExtraction updates its detection `offset` after each exposure, at
the instant of the video's publish, which sees the state from before that
update: the detection it reads is the previous frame's. The video keeps each
frame until its detection has been made, so the first frame is not labelled
"tag not found" and the red corners sit on the tag, not one frame behind."""

import cv2
import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.sensors import ImageRgba8U

from cdpr_drake.model.camera import CameraConfig, project_tag_corners
from cdpr_drake.systems.visualizer import CameraVideo


def _red_near(bgr, uv) -> bool:
    u, v = np.round(uv).astype(int)
    patch = bgr[v - 2 : v + 3, u - 2 : u + 3].reshape(-1, 3).astype(int)
    return any(r > 200 and g < 80 and b < 80 for b, g, r in patch)


def test_each_frame_gets_its_own_detection(tmp_path):
    config = CameraConfig()
    X_CdT = config.X_CdT_transform()
    video = CameraVideo.from_camera_config(
        config,
        video_path=tmp_path / "camera.mp4",
        sheet_path=tmp_path / "sheet.png",
        offset=0.01,
        sheet_frames=3,
        sheet_columns=3,
        sheet_scale=1.0,
    )
    context = video.CreateDefaultContext()
    poses = [
        RigidTransform(X_CdT.rotation(), X_CdT.translation() + [0.03 * k, 0, 0])
        for k in range(3)
    ]
    # Publish k sees frame k and the detection of frame k - 1 (none before
    # the first: FeatureExtraction's initial "not found").
    detections = [(RigidTransform(), 0.0), (poses[0], 1.0), (poses[1], 1.0)]
    for k, (X_CT, visible) in enumerate(detections):
        image = ImageRgba8U(640, 480)
        image.mutable_data[:] = 100 + 40 * k  # frame k: its own grey
        image.mutable_data[..., 3] = 255
        video.rgb_image_input.FixValue(context, image)
        video.X_CT_input.FixValue(context, X_CT)
        video.visible_input.FixValue(context, [visible])
        context.SetTime(0.04 * k + 0.01)
        video.ForcedPublish(context)
        assert video.num_frames == k  # frame k waits for its detection
    written = video.finish()
    assert video.num_frames == 3
    capture = cv2.VideoCapture(str(written["video"]))
    assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == 3
    # The sheet: frames 0 and 1, in the order taken, each with its detection
    # drawn where its tag is. The last frame's detection came after the
    # run's end: it is in the video only.
    sheet = cv2.imread(str(written["contact_sheet"]))
    assert sheet.shape == (480, 2 * 640, 3)
    frames = [sheet[:, 640 * k : 640 * (k + 1)] for k in range(2)]
    for k, frame in enumerate(frames):
        assert frame[470, 320, 0] == 100 + 40 * k
        uv, _ = project_tag_corners(poses[k], config.K(), config.tag_size_m)
        assert _red_near(frame, uv[1]), k
    uv_next, _ = project_tag_corners(poses[1], config.K(), config.tag_size_m)
    assert not _red_near(frames[0], uv_next[1])  # not the next frame's


def test_with_no_offset_a_frame_is_drawn_at_once(tmp_path):
    config = CameraConfig()
    video = CameraVideo.from_camera_config(config, sheet_path=tmp_path / "s.png")
    context = video.CreateDefaultContext()
    image = ImageRgba8U(640, 480)
    image.mutable_data[:] = 128
    video.rgb_image_input.FixValue(context, image)
    video.X_CT_input.FixValue(context, config.X_CdT_transform())
    video.visible_input.FixValue(context, [1.0])
    video.ForcedPublish(context)
    assert video.num_frames == 1
