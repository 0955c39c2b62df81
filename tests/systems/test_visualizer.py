"""CdprVisualizer alone on fixed inputs (the Meshcat scene it leaves), the
tension colormap by hand, and the plant demo's recording.html."""

import base64
import re
import struct

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, ConstantVectorSource
from pydrake.systems.sensors import CameraInfo

from cdpr_drake.assembly.plant_demo import PlantDemoConfig, initial_pose
from cdpr_drake.model.robot import load_robot
from cdpr_drake.simulation.plant_demo import run
from cdpr_drake.systems.visualizer import (
    CdprVisualizer,
    add_visualizer,
    box_edges,
    frustum_segments,
    make_meshcat,
    tension_color,
)

EXT = {0xC7: 1, 0xC8: 2, 0xC9: 4, 0xD4: 0, 0xD5: 0, 0xD6: 0, 0xD7: 0, 0xD8: 0}
FIXEXT = {0xD4: 1, 0xD5: 2, 0xD6: 4, 0xD7: 8, 0xD8: 16}


class Ext:
    """A msgpack extension value; Meshcat's float arrays are type 0x17
    (little-endian float32)."""

    def __init__(self, code, raw):
        self.code, self.raw = code, raw

    def floats(self):
        assert self.code == 0x17, hex(self.code)
        return list(struct.unpack(f"<{len(self.raw) // 4}f", self.raw))


def unpack(data: bytes):
    """A minimal msgpack decoder, enough for Meshcat's packed messages."""

    def read(i):
        b = data[i]
        i += 1
        if b <= 0x7F:
            return b, i
        if b >= 0xE0:
            return b - 0x100, i
        if 0x80 <= b <= 0x8F:
            return read_map(i, b & 0x0F)
        if 0x90 <= b <= 0x9F:
            return read_array(i, b & 0x0F)
        if 0xA0 <= b <= 0xBF:
            n = b & 0x1F
            return data[i : i + n].decode(), i + n
        fixed = {
            0xC0: (0, lambda s: None),
            0xC2: (0, lambda s: False),
            0xC3: (0, lambda s: True),
            0xCA: (4, lambda s: struct.unpack(">f", s)[0]),
            0xCB: (8, lambda s: struct.unpack(">d", s)[0]),
            0xCC: (1, lambda s: s[0]),
            0xCD: (2, lambda s: struct.unpack(">H", s)[0]),
            0xCE: (4, lambda s: struct.unpack(">I", s)[0]),
            0xCF: (8, lambda s: struct.unpack(">Q", s)[0]),
            0xD0: (1, lambda s: struct.unpack(">b", s)[0]),
            0xD1: (2, lambda s: struct.unpack(">h", s)[0]),
            0xD2: (4, lambda s: struct.unpack(">i", s)[0]),
            0xD3: (8, lambda s: struct.unpack(">q", s)[0]),
        }
        if b in fixed:
            n, f = fixed[b]
            return f(data[i : i + n]), i + n
        sized = {  # type byte: (length bytes, kind)
            0xC4: (1, "bin"),
            0xC5: (2, "bin"),
            0xC6: (4, "bin"),
            0xD9: (1, "str"),
            0xDA: (2, "str"),
            0xDB: (4, "str"),
            0xDC: (2, "array"),
            0xDD: (4, "array"),
            0xDE: (2, "map"),
            0xDF: (4, "map"),
        }
        if b in EXT:  # three.js typed arrays (meshcat's ext types)
            k = EXT[b]
            n = int.from_bytes(data[i : i + k], "big") if k else FIXEXT[b]
            code, raw = data[i + k], data[i + k + 1 : i + k + 1 + n]
            return Ext(code, raw), i + k + 1 + n
        if b not in sized:
            raise ValueError(f"msgpack type 0x{b:02x} not handled")
        k, kind = sized[b]
        n = int.from_bytes(data[i : i + k], "big")
        i += k
        if kind == "array":
            return read_array(i, n)
        if kind == "map":
            return read_map(i, n)
        raw = data[i : i + n]
        return (raw.decode() if kind == "str" else raw), i + n

    def read_array(i, n):
        out = []
        for _ in range(n):
            v, i = read(i)
            out.append(v)
        return out, i

    def read_map(i, n):
        out = {}
        for _ in range(n):
            k, i = read(i)
            v, i = read(i)
            out[k] = v
        return out, i

    value, end = read(0)
    assert end == len(data)
    return value


def test_tension_color_by_hand():
    blue, green, red = (0, 0, 1), (0, 1, 0), (1, 0, 0)
    np.testing.assert_allclose(tension_color(0.0, 80.0), blue)
    np.testing.assert_allclose(tension_color(40.0, 80.0), green)
    np.testing.assert_allclose(tension_color(80.0, 80.0), red)
    # ⅛ of the way: halfway from blue to cyan; ⅝: halfway green → yellow.
    np.testing.assert_allclose(tension_color(10.0, 80.0), (0, 0.5, 1))
    np.testing.assert_allclose(tension_color(50.0, 80.0), (0.5, 1, 0))
    np.testing.assert_allclose(tension_color(70.0, 80.0), (1, 0.5, 0))
    np.testing.assert_allclose(tension_color(-5.0, 80.0), blue)
    np.testing.assert_allclose(tension_color(500.0, 80.0), red)


def test_box_edges_and_frustum():
    start, end = box_edges([0, 0, 0], [1, 2, 3])
    assert start.shape == end.shape == (3, 12)
    lengths = sorted(np.linalg.norm(end - start, axis=0).round(9))
    assert lengths == [1] * 4 + [2] * 4 + [3] * 4
    info = CameraInfo(640, 480, 400.0, 400.0, 319.5, 239.5)
    start, end = frustum_segments(info, depth=0.4)
    # Corner (−0.5, −0.5) px at depth 0.4 m: x = y·4/3 = −320/400·0.4.
    np.testing.assert_allclose(end[:, 0], [-0.32, -0.24, 0.4])
    np.testing.assert_allclose(start[:, :4], 0.0)
    np.testing.assert_allclose(end[2, 4:], 0.4)


@pytest.fixture(scope="module")
def meshcat():
    return make_meshcat()


def packed(meshcat, kind, *args):
    getter = getattr(meshcat, f"_GetPacked{kind}", None)
    if getter is None:
        pytest.skip(f"this Drake has no Meshcat._GetPacked{kind}")
    data = getter(*args)
    return unpack(data) if data else None


def test_visualizer_on_fixed_inputs(meshcat):
    robot = load_robot()
    X_PC = RigidTransform(RollPitchYaw(np.pi, 0, 0), [0.0, 0.0, -0.05])
    X_WT = RigidTransform([0.05, -0.05, 0.0])
    info = CameraInfo(640, 480, 400.0, 400.0, 319.5, 239.5)
    visualizer = CdprVisualizer(
        meshcat,
        robot,
        publish_period=0.04,
        tau_threshold=1.0,
        X_WT=X_WT,
        X_PC=X_PC,
        camera_intrinsics=info,
        show_estimate=True,
        prefix="vis_test",
    )
    assert visualizer.X_WP_input.get_name() == "X_WP"
    assert visualizer.tension_input.size() == robot.num_cables
    assert visualizer.X_WP_hat_input.get_name() == "X_WP_hat"
    context = visualizer.CreateDefaultContext()
    X_WP = initial_pose()
    X_WP_hat = RigidTransform(X_WP.rotation(), X_WP.translation() + [0.02, 0, 0])
    tau = np.full(robot.num_cables, 20.0)
    tau[0] = 0.3  # slack
    tau[1] = np.nan  # an unreadable tension is drawn slack too
    tau[2] = robot.max_tension / 2
    visualizer.X_WP_input.FixValue(context, X_WP)
    visualizer.X_WP_hat_input.FixValue(context, X_WP_hat)
    visualizer.tension_input.FixValue(context, tau)
    visualizer.ForcedPublish(context)

    p = visualizer.paths
    for path in [
        p["frame"],
        p["exit_points"] + "/A8",
        p["platform_box"],
        p["camera"] + "/frustum",
        p["tag"] + "/black",
        p["estimate"] + "/box",
        visualizer.cable_paths[-1] + "/taut",
        visualizer.cable_paths[-1] + "/slack",
    ]:
        assert meshcat.HasPath(path), path

    def matrix(path):
        msg = packed(meshcat, "Transform", path)
        return np.array(msg["matrix"]).reshape(4, 4, order="F")

    np.testing.assert_allclose(matrix(p["platform"]), X_WP.GetAsMatrix4(), atol=1e-12)
    np.testing.assert_allclose(
        matrix(p["estimate"]), X_WP_hat.GetAsMatrix4(), atol=1e-12
    )
    np.testing.assert_allclose(matrix(p["camera"]), X_PC.GetAsMatrix4(), atol=1e-12)

    def prop(path, name):
        return packed(meshcat, "Property", path, name)["value"]

    for i in (0, 1):  # slack: the dashed line shows, the cylinder does not
        c = visualizer.cable_paths[i]
        assert prop(c + "/taut", "visible") is False
        assert prop(c + "/slack", "visible") is True
    c = visualizer.cable_paths[2]
    assert prop(c + "/taut", "visible") is True
    assert prop(c + "/slack", "visible") is False
    rgb = [prop(c + "/taut/<object>", f"material.color[{k}]") for k in "rgb"]
    np.testing.assert_allclose(rgb, [0.0, 1.0, 0.0])  # half of max: green
    rgb = [
        prop(visualizer.cable_paths[3] + "/taut/<object>", f"material.color[{k}]")
        for k in "rgb"
    ]
    np.testing.assert_allclose(rgb, tension_color(20.0, robot.max_tension))

    # The cable's frame starts at A_i, with +z towards B_i, stretched to |AB|.
    i = 3
    p_WB = X_WP.multiply(robot.p_PB[i])
    X_WCi = matrix(visualizer.cable_paths[i])
    np.testing.assert_allclose(X_WCi[:3, 3], robot.p_WA[i], atol=1e-12)
    u = (p_WB - robot.p_WA[i]) / np.linalg.norm(p_WB - robot.p_WA[i])
    np.testing.assert_allclose(X_WCi[:3, 2], u, atol=1e-12)
    scale = prop(visualizer.cable_paths[i], "scale")
    np.testing.assert_allclose(scale, [1, 1, np.linalg.norm(p_WB - robot.p_WA[i])])


def test_add_visualizer_wires_the_ports(meshcat):
    robot = load_robot()
    builder = DiagramBuilder()
    pose = builder.AddSystem(ConstantValueSource(_value(initial_pose())))
    tension = builder.AddSystem(ConstantVectorSource(np.full(robot.num_cables, 5.0)))
    visualizer = add_visualizer(
        builder,
        meshcat,
        robot,
        pose.get_output_port(),
        tension.get_output_port(),
        publish_period=0.1,
        prefix="wired",
    )
    assert visualizer.X_WP_hat_input is None
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    diagram.ForcedPublish(context)
    assert meshcat.HasPath("/wired/platform/box")
    assert not meshcat.HasPath("/wired/estimate/box")


def _value(X):
    from pydrake.common.value import AbstractValue

    return AbstractValue.Make(X)


def animation_of(html: str) -> dict:
    """The set_animation command embedded in a Meshcat StaticHtml page."""
    for b64 in re.findall(
        r'fetch\("data:application/octet-binary;base64,([^"]*)"', html
    ):
        msg = unpack(base64.b64decode(b64))
        if msg.get("type") == "set_animation":
            return msg
    raise AssertionError("no set_animation command in the page")


def test_plant_demo_leaves_a_playable_recording(tmp_path):
    out = tmp_path / "demo"
    run_dir = run(PlantDemoConfig(duration_s=1.2, log_rate_hz=50.0), out)
    assert run_dir.meta["status"] == "ok"
    page = out / "recording.html"
    size = page.stat().st_size
    assert 1e6 < size < 20e6, size  # Meshcat's scripts inline, plus the frames
    html = page.read_text(encoding="utf-8")
    assert html.startswith("<!DOCTYPE html>")
    # Self-contained: no script is loaded from anywhere.
    assert not re.search(r"<script[^>]*\ssrc=", html)
    tracks = {
        a["path"]: {t["name"]: t for t in a["clip"]["tracks"]}
        for a in animation_of(html)["animations"]
    }
    assert ".position" in tracks["/cdpr/platform"]
    keys = tracks["/cdpr/platform"][".position"]["keys"]
    # 25 frames a second over 1.2 s, the first at t = 0.
    assert len(keys) == 31
    assert keys[-1]["time"] == 30
    assert ".scale" in tracks["/cdpr/cables/C1"]
    assert ".material.color[g]" in tracks["/cdpr/cables/C3/taut/<object>"]
    # C1 and C2 are paid out from 0.5 s: their slack form turns on.
    visible = tracks["/cdpr/cables/C1/slack"][".visible"]["keys"]
    assert visible[0]["value"] is False and visible[-1]["value"] is True


def test_no_record_writes_no_recording(tmp_path):
    out = tmp_path / "demo"
    run(PlantDemoConfig(duration_s=0.2, record=False), out)
    assert not (out / "recording.html").exists()
    assert (out / "meta.json").exists()


def test_camera_video_alone(tmp_path):
    import cv2
    from pydrake.systems.sensors import ImageRgba8U

    from cdpr_drake.model.camera import CameraConfig, project_tag_corners
    from cdpr_drake.systems.visualizer import CameraVideo

    config = CameraConfig()
    video = CameraVideo.from_camera_config(
        config,
        video_path=tmp_path / "camera.mp4",
        sheet_path=tmp_path / "sheet.png",
        sheet_frames=6,
        sheet_columns=3,
        sheet_scale=0.25,
    )
    context = video.CreateDefaultContext()
    image = ImageRgba8U(640, 480)
    image.mutable_data[:] = 128
    blank = ImageRgba8U(640, 480)  # all zero: never rendered, skipped
    video.rgb_image_input.FixValue(context, blank)
    video.visible_input.FixValue(context, [0.0])
    video.X_CT_input.FixValue(context, config.X_CdT_transform())
    video.ForcedPublish(context)
    assert video.num_frames == 0
    X_CdT = config.X_CdT_transform()
    video.rgb_image_input.FixValue(context, image)
    video.visible_input.FixValue(context, [1.0])
    for k in range(30):  # the tag moves 2 mm a frame in Cx
        X_CT = RigidTransform(X_CdT.rotation(), X_CdT.translation() + [0.002 * k, 0, 0])
        video.X_CT_input.FixValue(context, X_CT)
        context.SetTime(0.04 * k)
        video.ForcedPublish(context)
    written = video.finish()
    assert video.num_frames == 30
    capture = cv2.VideoCapture(str(written["video"]))
    assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == 30
    ok, frame = capture.read()
    assert ok and frame.shape == (480, 640, 3)
    sheet = cv2.imread(str(written["contact_sheet"]))
    assert sheet.shape == (2 * 120, 3 * 160, 3)

    # One annotated frame, by hand: green at a desired corner, red at a
    # detected one, yellow on the centre path between two detections.
    X_CT = RigidTransform(X_CdT.rotation(), X_CdT.translation() + [0.03, 0, 0])
    bgr = video.annotate(image.data, X_CT, True, 1.0)
    uv_d, _ = project_tag_corners(X_CdT, config.K(), config.tag_size_m)
    uv, _ = project_tag_corners(X_CT, config.K(), config.tag_size_m)

    def near(uv, test):
        u, v = np.round(uv).astype(int)
        patch = bgr[v - 2 : v + 3, u - 2 : u + 3].reshape(-1, 3).astype(int)
        return any(test(*p) for p in patch)

    assert near(uv_d[1], lambda b, g, r: g > 150 and r < 100 and b < 100)
    assert near(uv[1], lambda b, g, r: r > 200 and g < 80 and b < 80)
    bgr = video.annotate(image.data, X_CT, False, 1.04)  # not found: no red
    assert not near(uv[1], lambda b, g, r: r > 200 and g < 80 and b < 80)


def test_camera_video_of_the_rendered_camera(tmp_path):
    from pydrake.systems.analysis import Simulator

    from cdpr_drake.model.camera import CameraConfig
    from cdpr_drake.systems.camera import add_rendered_camera
    from cdpr_drake.systems.feature_extraction import FeatureExtraction
    from cdpr_drake.systems.visualizer import add_camera_video

    config = CameraConfig(mode="rendered")
    builder = DiagramBuilder()
    pose = builder.AddSystem(ConstantValueSource(_value(initial_pose())))
    image = add_rendered_camera(builder, pose.get_output_port(), config)
    features = builder.AddSystem(FeatureExtraction(config, source="image"))
    builder.Connect(image, features.rgb_image_input)
    video = add_camera_video(
        builder,
        config,
        image,
        features.X_CT_output,
        features.visible_output,
        tmp_path,
    )
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.2)
    written = video.finish()
    # t = 0.04, …, 0.2: the publish at t = 0 comes before the first exposure.
    assert video.num_frames == 5
    assert written["video"].stat().st_size > 1000
    assert written["contact_sheet"].exists()
    context = features.GetMyContextFromRoot(simulator.get_context())
    assert features.visible_output.Eval(context)[0] == 1.0
    assert len(video._centre_path) >= 5  # the tag was found in the frames
