"""CdprVisualizer alone on fixed inputs (the Meshcat scene it leaves), the
tension colormap, the cable forms, the time readout's digits, the view and
the labels' places by hand, the text quads, and the plant demo's
recording.html (its animation, labels, legend and readout)."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, ConstantVectorSource
from pydrake.systems.sensors import CameraInfo

from cdpr_drake.assembly.plant_demo import PlantDemoConfig, initial_pose
from cdpr_drake.model.robot import load_robot
from cdpr_drake.simulation.plant_demo import run
from cdpr_drake.systems.meshcat_text import HUD_MIN_ASPECT, label_image, quad_gltf
from cdpr_drake.systems.visualizer import (
    BELOW_THRESHOLD,
    READOUT_TEMPLATE,
    SLACK,
    TAUT,
    CdprVisualizer,
    add_visualizer,
    box_edges,
    cable_form,
    frame_box,
    frame_view,
    frustum_segments,
    hud_boxes,
    label_positions,
    make_meshcat,
    readout_digits,
    tension_color,
)
from tests.systems.meshcat_page import (
    animation_of,
    object_paths,
    project,
    tracks_of,
    unpack,
    value_at,
)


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
    tau[0] = 0.3  # below τ_t, still pulling
    tau[1] = np.nan  # an unreadable tension is drawn slack
    tau[2] = robot.max_tension / 2
    tau[4] = 0.0  # slack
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
        visualizer.cable_paths[-1] + "/below",
        visualizer.cable_paths[-1] + "/slack",
        *visualizer.label_paths,
        p["legend"],
        p["time"] + "/panel",
        *[path for place in visualizer.digit_paths for path in place],
    ]:
        assert meshcat.HasPath(path), path
    assert len(visualizer.label_paths) == robot.num_cables
    assert len(visualizer.digit_paths) == READOUT_TEMPLATE.count("#") == 6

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

    def shown(i):
        c = visualizer.cable_paths[i]
        return [f for f in ("taut", "below", "slack") if prop(f"{c}/{f}", "visible")]

    assert shown(0) == ["below"]
    assert shown(1) == shown(4) == ["slack"]
    assert shown(2) == shown(3) == ["taut"]
    # t = 0: the readout shows "   0.00", the blank places nothing.
    digits = [
        [v for v in range(10) if prop(place[v], "visible")]
        for place in visualizer.digit_paths
    ]
    assert digits == [[], [], [], [0], [0], [0]]
    c = visualizer.cable_paths[2]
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


def test_cable_forms_by_hand():
    assert cable_form(5.0, 1.0) == cable_form(1.0, 1.0) == TAUT
    assert cable_form(0.999, 1.0) == cable_form(1e-9, 1.0) == BELOW_THRESHOLD
    assert cable_form(0.0, 1.0) == cable_form(-2.0, 1.0) == SLACK
    assert cable_form(np.nan, 1.0) == SLACK


def test_readout_digits_by_hand():
    assert readout_digits(0.0) == (None, None, None, 0, 0, 0)
    assert readout_digits(1.24) == (None, None, None, 1, 2, 4)
    assert readout_digits(37.5) == (None, None, 3, 7, 5, 0)
    assert readout_digits(1234.567) == (1, 2, 3, 4, 5, 7)
    assert readout_digits(1e7) == (9, 9, 9, 9, 9, 9)


@pytest.mark.parametrize("name", ["acrobot", "caspr:tests/data/caspr/CAROCA"])
def test_the_view_frames_the_robot(name):
    # Every corner of the frame in an 800 × 600 window (the narrowest laid
    # out for), to the right of the legend, and the frame not lost in it.
    robot = load_robot(name)
    lo, hi = frame_box(robot.p_WA, 0.045)
    np.testing.assert_allclose(lo[2], 0.0)
    view_from, view_to = frame_view(lo, hi)
    corners = np.array(
        [np.where(np.array(k) == 1, hi, lo) for k in np.ndindex(2, 2, 2)]
    )
    width, height = int(600 * HUD_MIN_ASPECT), 600
    uv = project(corners, view_from, view_to, width, height)
    legend_right = 0.5 * width + hud_boxes(75.0, 1.0)["legend"][2] * height
    assert uv[:, 0].min() > 0.0 and uv[:, 0].max() < width, uv
    assert uv[:, 1].min() > 0.0 and uv[:, 1].max() < height, uv
    span = np.ptp(uv, axis=0) / [width, height]
    assert span.max() > 0.55, span
    top = corners[:, 2] == hi[2]
    assert uv[top, 0].min() > legend_right - 0.1 * width, (
        "the frame is under the legend"
    )


@pytest.mark.parametrize("name", ["acrobot", "caspr:tests/data/caspr/CAROCA"])
def test_labels_sit_above_their_exit_points_apart(name):
    robot = load_robot(name)
    view = frame_view(*frame_box(robot.p_WA, 0.045))
    aspects = [1.6] * robot.num_cables
    where, heights = label_positions(robot.p_WA, *view, aspects, height=0.04)
    width, height = 800, 600
    uv = project(where, *view, width, height)
    uv_A = project(robot.p_WA, *view, width, height)
    h = 0.04 * height  # the labels' height in pixels
    # Above its point (within two heights of it), and no two overlap.
    assert np.all(uv[:, 1] < uv_A[:, 1])
    assert np.all(np.linalg.norm(uv - uv_A, axis=1) < 2.5 * h), uv - uv_A
    for i in range(robot.num_cables):
        for j in range(i):
            apart_x = abs(uv[i, 0] - uv[j, 0]) >= 1.6 * h - 1.0
            apart_y = abs(uv[i, 1] - uv[j, 1]) >= h - 1.0
            assert apart_x or apart_y, (i, j)
    # Each label is as tall in the picture as asked: 0.04 of 2 tan(37.5°)
    # of its depth along the view's axis.
    axis = (view[0] - view[1]) / np.linalg.norm(view[0] - view[1])
    depth = (view[0] - where) @ axis
    np.testing.assert_allclose(heights, 0.04 * 2 * np.tan(np.radians(37.5)) * depth)


def test_text_quad_by_hand():
    import base64

    import cv2

    image = label_image("C12")
    assert image.shape[2] == 4 and image.dtype == np.uint8
    # Black text on white: both in the label, and its corners transparent.
    rgb, alpha = image[..., :3], image[..., 3]
    assert np.sum((rgb.max(axis=2) < 60) & (alpha > 200)) > 100
    assert np.sum((rgb.min(axis=2) > 240) & (alpha > 200)) > 500
    assert alpha[0, 0] == 0
    text, height = quad_gltf(image, 0.3)
    assert height == pytest.approx(0.3 * image.shape[0] / image.shape[1])
    doc = json.loads(text)
    assert doc["materials"][0]["extensions"] == {"KHR_materials_unlit": {}}
    blob = base64.b64decode(doc["buffers"][0]["uri"].split(",")[1])
    xyz = np.frombuffer(blob[:48], np.float32).reshape(4, 3)
    # In glTF's y-up frame: x across, −z up the picture (Drake's +y).
    np.testing.assert_allclose(np.ptp(xyz, axis=0), [0.3, 0.0, height], rtol=1e-6)
    png = base64.b64decode(doc["images"][0]["uri"].split(",")[1])
    back = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(cv2.cvtColor(back, cv2.COLOR_BGRA2RGBA), image)


def test_make_meshcat_says_nothing():
    # Drake's own Meshcat logs "Meshcat listening for connections at …".
    code = (
        "from cdpr_drake.systems.visualizer import make_meshcat\n"
        "import logging\n"
        "m = make_meshcat()\n"
        "print('port', m.port(), logging.getLogger('drake').level)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert "listening" not in out.stdout + out.stderr
    assert out.stdout.startswith("port 70")
    # The logger's level is given back (INFO: pydrake's default).
    assert out.stdout.split()[-1] == "20"


def test_the_readout_through_ten_seconds(meshcat):
    # 9.96 s to 10.00 s: a blank place takes a digit, the others go to 0.
    from pydrake.systems.analysis import Simulator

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
        publish_period=0.04,
        prefix="clock",
    )
    simulator = Simulator(builder.Build())
    simulator.get_mutable_context().SetTime(9.9)

    def digits():
        out = []
        for place in visualizer.digit_paths:
            on = [
                v
                for v, path in enumerate(place)
                if packed(meshcat, "Property", path, "visible")["value"]
            ]
            out.append(on)
        return out

    simulator.AdvanceTo(9.97)
    assert digits() == [[], [], [], [9], [9], [6]]
    simulator.AdvanceTo(10.0)
    assert digits() == [[], [], [1], [0], [0], [0]]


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
    tracks = tracks_of(html)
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
    # The labels, the legend and the readout are in the page.
    hud = "/Cameras/default/rotated/<object>/cdpr_hud"
    paths = object_paths(html)
    robot = load_robot()
    for i in range(robot.num_cables):
        assert f"/cdpr/labels/C{i + 1}" in paths
    assert {f"{hud}/legend", f"{hud}/time/panel"} <= paths
    # The readout spells each frame's time: at frame k, t = k/25 s.
    fps = animation_of(html)["animations"][0]["clip"]["fps"]
    for k in range(31):
        shown = []
        for place in range(6):
            on = [
                v
                for v in range(10)
                if value_at(tracks[f"{hud}/time/d{place}/{v}"][".visible"], k)
            ]
            assert len(on) <= 1, (k, place, on)
            shown.append(on[0] if on else None)
        assert tuple(shown) == readout_digits(k / fps), k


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
