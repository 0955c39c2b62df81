"""Tests of cdpr_drake.systems.camera: the geometric camera alone, the
config, and the rendered camera with FeatureExtraction on its images."""

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.common.yaml import yaml_load_typed
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource
from pydrake.systems.sensors import ImageRgba8U

from analysis.fit_camera_mount import X_WP0, ideal_servo_path
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.camera import CameraConfig, project_tag_corners, tag_in_view
from cdpr_drake.model.features import features_from_pose, theta_u
from cdpr_drake.model.tag import tag_image
from cdpr_drake.systems.camera import (
    RENDERER_NAME,
    GeometricCamera,
    add_rendered_camera,
    make_render_engine,
)
from cdpr_drake.systems.feature_extraction import (
    FeatureExtraction,
    detect_tag_corners,
    make_detector,
)

CONFIG = CameraConfig()
ROOT = Path(__file__).resolve().parents[2]
X_PC = CONFIG.X_PC_transform()
X_WT = CONFIG.X_WT_transform()


def _X_CT(X_WP):
    return (X_WP @ X_PC).inverse() @ X_WT


def _shifted(X_WP, d_C):
    """The platform moved so that its camera moves by d_C (in C)."""
    X_WC = X_WP @ X_PC @ RigidTransform(np.asarray(d_C, dtype=float))
    return X_WC @ X_PC.inverse()


def _camera_outputs(config, X_WP, camera=None, context=None):
    if camera is None:
        camera = GeometricCamera(config)
        context = camera.CreateDefaultContext()
    camera.X_WP_input.FixValue(context, X_WP)
    # The frame is taken by the camera's (initialisation or periodic)
    # unrestricted update; both run the same handler.
    camera.ExecuteInitializationEvents(context)
    corners = camera.corners_output.Eval(context).reshape(4, 2)
    return corners, camera.visible_output.Eval(context)[0], camera, context


# Geometric camera ------------------------------------------------------------


def test_geometric_corners_match_a_hand_projection():
    corners, visible, camera, _ = _camera_outputs(CONFIG, X_WP0)
    assert visible == 1.0
    assert not camera.HasAnyDirectFeedthrough()
    # By hand, with 4×4 matrices: p_CQ = X_CW X_WT p_TQ, u = fx x/z + cx.
    T_WC = X_WP0.GetAsMatrix4() @ X_PC.GetAsMatrix4()
    T_CT = np.linalg.inv(T_WC) @ X_WT.GetAsMatrix4()
    h = CONFIG.tag_size_m / 2
    k = CONFIG.intrinsics
    # ArUco order: top-left, top-right, bottom-right, bottom-left of the image
    # of the tag, which is +Ty up and +Tx right.
    for i, (x, y) in enumerate([(-h, h), (h, h), (h, -h), (-h, -h)]):
        p = T_CT @ [x, y, 0.0, 1.0]
        expected = [k.fx * p[0] / p[2] + k.cx, k.fy * p[1] / p[2] + k.cy]
        np.testing.assert_allclose(corners[i], expected, atol=1e-9)


def test_geometric_field_of_view():
    _, visible, camera, context = _camera_outputs(CONFIG, X_WP0)
    held, _, _, _ = _camera_outputs(CONFIG, X_WP0, camera, context)
    X_CT = _X_CT(X_WP0)
    p = X_CT.translation()
    k = CONFIG.intrinsics
    # Move the camera along Cx so that the tag centre lands on the right
    # edge: two corners are out, two in.
    X_edge = _shifted(X_WP0, [p[0] - (k.width - 1 - k.cx) / k.fx * p[2], 0, 0])
    corners, visible, _, _ = _camera_outputs(CONFIG, X_edge, camera, context)
    assert visible == 0.0
    np.testing.assert_array_equal(corners, held)  # the last frame is held
    # Behind the camera: the camera turned half a turn about its Cx axis.
    X_behind = X_WP0 @ X_PC @ RigidTransform(RotationMatrix.MakeXRotation(np.pi))
    X_behind = X_behind @ X_PC.inverse()
    assert _camera_outputs(CONFIG, X_behind)[1] == 0.0
    # Under the floor, looking up (+Cz = +Wz) at the back of the tag.
    X_WC = RigidTransform(X_WT.translation() + [0, 0, -0.3])
    assert not tag_in_view(
        X_WC.inverse() @ X_WT, CONFIG.K(), k.width, k.height, CONFIG.tag_size_m
    )
    # Back in view.
    assert _camera_outputs(CONFIG, X_WP0, camera, context)[1] == 1.0


def test_geometric_pixel_noise_is_seeded():
    noisy = CameraConfig(pixel_noise_std_px=0.5, seed=3)
    exact, _, _, _ = _camera_outputs(CONFIG, X_WP0)
    a, _, _, _ = _camera_outputs(noisy, X_WP0)
    b, _, _, _ = _camera_outputs(noisy, X_WP0)
    np.testing.assert_array_equal(a, b)
    assert 0.05 < np.std(a - exact) < 2.0
    other, _, _, _ = _camera_outputs(
        CameraConfig(pixel_noise_std_px=0.5, seed=4), X_WP0
    )
    assert not np.allclose(other, a)


def test_config_yaml_and_errors():
    config = yaml_load_typed(
        schema=CameraConfig,
        data="""
mode: rendered
period_s: 0.02
intrinsics: {fx: 450.0, fy: 450.0}
X_PC: {xyz: [0.0, 0.0, -0.05], rxyz_deg: [0.0, 180.0, 0.0]}
tag_size_m: 0.06
""",
    )
    assert config.mode == "rendered"
    assert config.intrinsics.fx == 450.0 and config.intrinsics.width == 640
    np.testing.assert_allclose(config.X_PC_transform().translation(), [0, 0, -0.05])
    assert config.X_WT == CameraConfig().X_WT
    with pytest.raises(ConfigError, match="camera.mode"):
        CameraConfig(mode="fisheye").validate()
    with pytest.raises(ConfigError, match="camera.tag_size_m"):
        CameraConfig(tag_size_m=0.0).validate()
    with pytest.raises(ConfigError, match="camera.renderer"):
        CameraConfig(renderer="ospray").validate()


def test_the_camera_refuses_a_bad_config_without_a_scenario():
    """The camera systems validate the CameraConfig they are given (the
    same check as the scenario's), naming the field."""
    bad = CameraConfig(seed=-1)
    with pytest.raises(ConfigError, match=r"^camera\.seed: "):
        GeometricCamera(bad)
    bad = CameraConfig()
    bad.intrinsics.cy = 480.0
    with pytest.raises(ConfigError, match=r"^camera\.intrinsics\.cy: "):
        FeatureExtraction(bad)


def test_tag_texture_has_a_white_quiet_zone():
    img = tag_image(0, cell_px=4, quiet_zone_cells=2)
    assert img.shape == (48, 48)
    assert np.all(img[:8] == 255) and np.all(img[:, -8:] == 255)
    assert np.all(img[8:12, 8:40] == 0)  # the black border
    ids = cv2.aruco.ArucoDetector(
        cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    ).detectMarkers(cv2.resize(img, (240, 240), interpolation=cv2.INTER_NEAREST))[1]
    assert ids is not None and ids.reshape(-1).tolist() == [0]


# Rendered camera -------------------------------------------------------------


class Rendered:
    """One rendered-camera diagram; frames rendered by pose."""

    def __init__(self, renderer="auto"):
        self.config = CameraConfig(mode="rendered", renderer=renderer)
        builder = DiagramBuilder()
        add_rendered_camera(builder, None, self.config)
        builder.ExportInput(
            builder.GetSubsystemByName("platform_pose_to_geometry").X_WP_input, "X_WP"
        )
        scene_graph = builder.GetSubsystemByName("scene_graph")
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.sensor = self.diagram.GetSubsystemByName("camera_sensor")
        type_name = scene_graph.GetRendererTypeName(RENDERER_NAME)
        self.kind = "gl" if "RenderEngineGl" in type_name else "vtk"
        self.fe = FeatureExtraction(self.config)
        self.fe_context = self.fe.CreateDefaultContext()
        self.render_s = []
        self.detect_s = []

    def image(self, X_WP):
        self.diagram.get_input_port(0).FixValue(self.context, X_WP)
        t = time.perf_counter()
        image = self.sensor.color_image_output_port().Eval(
            self.sensor.GetMyContextFromRoot(self.context)
        )
        self.render_s.append(time.perf_counter() - t)
        return image

    def extract(self, image):
        """Runs FeatureExtraction on `image`; returns its outputs."""
        self.fe.rgb_image_input.FixValue(self.fe_context, image)
        t = time.perf_counter()
        self.fe_context.SetDiscreteState(
            self.fe.EvalUniquePeriodicDiscreteUpdate(self.fe_context)
        )
        self.detect_s.append(time.perf_counter() - t)
        return {
            name: self.fe.GetOutputPort(name).Eval(self.fe_context)
            for name in ("features", "visible", "X_CT")
        }


@pytest.fixture(scope="module")
def rendered():
    """The default renderer (camera.renderer "auto": GL with Xvfb, else VTK).
    The other one is tested in its own process: a process renders with one
    kind only (camera.make_render_engine)."""
    r = Rendered()
    r.image(X_WP0)  # the renderer's first frame costs up to a second; keep it out
    r.render_s.clear()
    return r


def _grid():
    """Platform poses along the ideal 2½D VS path from X_WP0, and the same
    raised by 5 cm: tag depths 0.25-0.4 m, tag all over the image."""
    path = ideal_servo_path(X_WP0 @ X_PC, X_WT, CONFIG.X_CdT_transform(), steps=100)
    poses = []
    for X_WC in path[::20]:
        for dz in (0.0, 0.05):
            poses.append(RigidTransform([0, 0, dz]) @ X_WC @ X_PC.inverse())
    return poses


def _accuracy(rendered) -> dict:
    """Corner and PnP errors of the rendered camera over the grid."""
    poses = _grid()
    dp, dth, duv, visible = [], [], [], []
    detector = make_detector()
    for X_WP in poses:
        image = rendered.image(X_WP)
        out = rendered.extract(image)
        visible.append(float(out["visible"][0]))
        gray = cv2.cvtColor(image.data, cv2.COLOR_RGBA2GRAY)
        uv, _ = project_tag_corners(_X_CT(X_WP), CONFIG.K(), CONFIG.tag_size_m)
        duv.append(detect_tag_corners(detector, gray, CONFIG.tag_id) - uv)
        X_true, X_CT = _X_CT(X_WP), out["X_CT"]
        dp.append(np.linalg.norm(X_CT.translation() - X_true.translation()))
        dth.append(
            np.linalg.norm(theta_u(X_true.rotation().inverse() @ X_CT.rotation()))
        )
    duv = np.array(duv).reshape(-1, 2)
    return {
        "renderer": rendered.kind,
        "poses": len(poses),
        "visible": visible,
        "corner_bias_px": duv.mean(axis=0).tolist(),
        "corner_rms_px": float(np.sqrt(np.mean(duv**2))),
        "position_max_mm": 1e3 * max(dp),
        "position_mean_mm": 1e3 * float(np.mean(dp)),
        "angle_max_deg": float(np.degrees(max(dth))),
        "angle_mean_deg": float(np.degrees(np.mean(dth))),
        "render_ms": 1e3 * float(np.median(rendered.render_s)),
        "detect_ms": 1e3 * float(np.median(rendered.detect_s)),
    }


def _check_accuracy(a: dict):
    print(
        f"\n{a['renderer']}: corners off by "
        f"{np.round(a['corner_bias_px'], 3)} px on average, rms "
        f"{a['corner_rms_px']:.2f} px; PnP over {a['poses']} poses: position "
        f"error max {a['position_max_mm']:.2f} mm (mean "
        f"{a['position_mean_mm']:.2f}), angle error max {a['angle_max_deg']:.2f} "
        f"deg (mean {a['angle_mean_deg']:.2f}); render {a['render_ms']:.1f} ms, "
        f"detection + PnP {a['detect_ms']:.1f} ms per frame (median)"
    )
    assert a["visible"] == [1.0] * a["poses"]
    # The principal point follows OpenCV's pixel-centre convention
    # (camera.PRINCIPAL_POINT_SHIFT_PX): without the shift, −0.5 px in both.
    assert np.all(np.abs(a["corner_bias_px"]) < 0.1)
    assert a["corner_rms_px"] < 0.35
    # The aim is 2 mm; measured here 2.1 mm max (1.1 mm mean) with GL,
    # 2.3 mm (1.7 mm) with VTK, mostly depth at 0.4 m.
    assert a["position_max_mm"] < 3.0
    assert a["angle_max_deg"] < 0.5


def test_rendered_accuracy_on_a_grid(rendered):
    depths = [_X_CT(X).translation()[2] for X in _grid()]
    assert min(depths) < 0.27 and max(depths) > 0.39
    _check_accuracy(_accuracy(rendered))


def test_rendered_camera_uses_gl(rendered):
    """The default renderer is GL where Xvfb is installed (always under CI:
    .ci/run installs it)."""
    if rendered.kind != "gl":
        if os.environ.get("CI"):
            pytest.fail("camera.renderer auto gave VTK: is Xvfb installed?")
        pytest.skip("no Xvfb and no X display: the rendered camera uses VTK")


def test_rendered_accuracy_of_the_other_renderer(rendered):
    """The renderer that the default did not pick, in its own process (a
    process renders with one kind only: camera.make_render_engine)."""
    other = "vtk" if rendered.kind == "gl" else "gl"
    code = (
        "import json; "
        "from tests.systems.test_camera import X_WP0, Rendered, _accuracy; "
        f"r = Rendered({other!r}); r.image(X_WP0); r.render_s.clear(); "
        "print(json.dumps(_accuracy(r)))"
    )
    run = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT
    )
    if run.returncode != 0 and "needs an X display" in run.stderr:
        pytest.skip("RenderEngineGl: no Xvfb and no X display")
    assert run.returncode == 0, run.stderr
    a = json.loads(run.stdout.strip().splitlines()[-1])
    assert a["renderer"] == other
    _check_accuracy(a)


def test_one_renderer_kind_per_process(rendered):
    other = "vtk" if rendered.kind == "gl" else "gl"
    with pytest.raises(ConfigError, match="cannot share a process"):
        make_render_engine(other)
    assert make_render_engine("auto")[1] == rendered.kind


def test_the_private_xvfb_ends_with_its_process(rendered):
    if rendered.kind != "gl" or shutil.which("Xvfb") is None:
        pytest.skip("no private Xvfb here")
    code = (
        "from tests.systems.test_camera import X_WP0, Rendered; "
        "import cdpr_drake.systems.camera as c; "
        "Rendered().image(X_WP0); print(c._xvfb.pid)"
    )
    run = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT
    )
    assert run.returncode == 0, run.stderr
    pid = int(run.stdout.split()[-1])
    deadline = time.monotonic() + 5.0
    while Path(f"/proc/{pid}").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    # Gone, or a zombie that its parent (the -c process, now gone) left to init.
    status = Path(f"/proc/{pid}/status")
    assert not status.exists() or "zombie" in status.read_text()


def test_geometric_and_rendered_features_agree(rendered):
    geometric = FeatureExtraction(CONFIG)
    g_context = geometric.CreateDefaultContext()
    camera = GeometricCamera(CONFIG)
    c_context = camera.CreateDefaultContext()
    for X_WP in _grid()[::3]:
        corners, visible, _, _ = _camera_outputs(CONFIG, X_WP, camera, c_context)
        geometric.corners_input.FixValue(g_context, corners.reshape(-1))
        geometric.corners_visible_input.FixValue(g_context, [visible])
        g_context.SetDiscreteState(
            geometric.EvalUniquePeriodicDiscreteUpdate(g_context)
        )
        s_geo = geometric.features_output.Eval(g_context)
        s_ren = rendered.extract(rendered.image(X_WP))["features"]
        s_true = features_from_pose(_X_CT(X_WP), CONFIG.X_CdT_transform())[0]
        np.testing.assert_allclose(s_geo, s_true, atol=1e-6)
        # Rendered accuracy: 3 mm on p_CT and 0.5° on R_CT, i.e. up to
        # 3 mm + 0.35 m × 0.5° ≈ 6 mm on p_CdC; a pixel on o; 0.5° on θu_z.
        np.testing.assert_allclose(s_ren[:3], s_geo[:3], atol=6e-3)
        np.testing.assert_allclose(
            s_ren[3:5], s_geo[3:5], atol=1.0 / CONFIG.intrinsics.fx
        )
        assert abs(s_ren[5] - s_geo[5]) < np.radians(0.5)


def test_rendered_detection_fails_cleanly(rendered):
    good = rendered.extract(rendered.image(X_WP0))
    assert good["visible"][0] == 1.0
    k = CONFIG.intrinsics
    p = _X_CT(X_WP0).translation()
    cases = {
        "out of view": _shifted(X_WP0, [p[0] - 1.5 * p[2], 0, 0]),
        "partly out of view": _shifted(
            X_WP0, [p[0] - (k.width - 1 - k.cx) / k.fx * p[2], 0, 0]
        ),
    }
    images = {name: rendered.image(X).data.copy() for name, X in cases.items()}
    # Occluded: something grey over the tag's centre.
    occluded = rendered.image(X_WP0).data.copy()
    uv = (p[:2] / p[2] * [k.fx, k.fy] + [k.cx, k.cy]).astype(int)
    occluded[uv[1] - 40 : uv[1] + 40, uv[0] - 40 : uv[0] + 40, :3] = 110
    images["occluded"] = occluded
    for name, data in images.items():
        rendered.extract(rendered.image(X_WP0))  # a good frame first
        image = ImageRgba8U(k.width, k.height)
        image.mutable_data[:] = data
        out = rendered.extract(image)
        assert out["visible"][0] == 0.0, name
        np.testing.assert_array_equal(out["features"], good["features"], err_msg=name)


def test_rendered_camera_in_a_simulation():
    """The frame hold renders at the camera rate, once a frame, and
    FeatureExtraction sees the tag in the frame of the same tick."""
    config = CameraConfig(mode="rendered")
    builder = DiagramBuilder()
    pose = builder.AddSystem(ConstantValueSource(AbstractValue.Make(X_WP0)))
    image = add_rendered_camera(builder, pose.get_output_port(), config)
    fe = builder.AddNamedSystem("feature_extraction", FeatureExtraction(config))
    builder.Connect(image, fe.rgb_image_input)
    simulator = Simulator(builder.Build())
    context = fe.GetMyContextFromRoot(simulator.get_context())
    simulator.Initialize()
    assert fe.visible_output.Eval(context)[0] == 0.0  # no frame before t = 0
    simulator.AdvanceTo(0.0)
    assert fe.visible_output.Eval(context)[0] == 1.0
    X_CT = fe.X_CT_output.Eval(context)
    assert np.linalg.norm(X_CT.translation() - _X_CT(X_WP0).translation()) < 2e-3
    sensor = simulator.get_system().GetSubsystemByName("camera_sensor")
    simulator.AdvanceTo(0.2)
    # One render a frame, exposed at t = 0, 0.04, …, 0.16 (the hold's update
    # at t = 0.2 opens the next step).
    assert sensor.num_renders == 5
