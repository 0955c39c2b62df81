"""The camera's configuration (mount, intrinsics, tag) and the pinhole
projection of the tag's corners."""

import dataclasses

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.sensors import CameraInfo

from cdpr_drake.common.errors import (
    ConfigError,
    finite_number,
    non_negative_number,
    one_of,
    positive_number,
    random_seed,
    whole_number,
)

# PoseConfig and pose_config were first defined here; importers keep them.
from cdpr_drake.model import limits
from cdpr_drake.model.pose import PoseConfig as PoseConfig
from cdpr_drake.model.pose import pose_config as pose_config
from cdpr_drake.model.tag import tag_corners_T


@dataclasses.dataclass
class IntrinsicsConfig:
    """Pinhole intrinsics in pixels, no distortion."""

    width: int = 640
    height: int = 480
    fx: float = 400.0
    fy: float = 400.0
    cx: float = 319.5
    cy: float = 239.5

    def validate(self, where: str = "intrinsics") -> None:
        """Refuses a bad image size, focal length or principal point, naming
        the field."""
        width = whole_number(self.width, f"{where}.width", minimum=1)
        limits.image_side(width, f"{where}.width")
        height = whole_number(self.height, f"{where}.height", minimum=1)
        limits.image_side(height, f"{where}.height")
        limits.focal_length(
            positive_number(self.fx, f"{where}.fx"), width, f"{where}.fx"
        )
        limits.focal_length(
            positive_number(self.fy, f"{where}.fy"), height, f"{where}.fy"
        )
        for name, size in (("cx", width), ("cy", height)):
            value = finite_number(getattr(self, name), f"{where}.{name}")
            if not 0 < value < size:
                raise ConfigError(
                    f"{where}.{name}: expected inside the image, between 0 and "
                    f"{size} px, got {value}"
                )


CAMERA_MODES = ("geometric", "rendered")


RENDERERS = ("auto", "gl", "vtk")


@dataclasses.dataclass
class CameraConfig:
    """The camera on the platform and the tag on the floor.

    The defaults of X_PC and X_WT come from analysis/fit_camera_mount.py: the
    mount and the tag pose that best reproduce the paper's X_CT0, X_CT* and
    o0, o* at X_WP0, X_WP* (paper Sec. IV), with the tag lying on the floor
    (z = 0, face up). The intrinsics (f = 400 px, a 62° vertical field of
    view) and the 8 cm tag keep the four corners at least 40 px inside the
    image along the ideal 2½D VS path from X_WP0 to X_WP* (checked by that
    script and the tests), with the tag 90-120 px wide for an accurate PnP.
    X_CdT, the desired tag pose in the camera (the servo's goal): in a
    scenario it is left unset (None) and derived from the scenario's
    desired_pose X_WP*, the nominal mount X_PC and the tag X_WT as
    X_CdT = (X_WP* X_PC)⁻¹ X_WT (desired_tag_pose, in Scenario.validate);
    set, it is an advanced override of that goal. A CameraConfig of its own
    (a camera system used without a scenario) has the paper's goal: the
    fitted model's X_CT at the paper's X_WP*, rounded.

    mode: "geometric" (projected corners) or "rendered" (an image).
    renderer: the rendered mode's engine: "gl" (RenderEngineGl, the faster;
      needs Xvfb, started on demand, or an X display), "vtk"
      (RenderEngineVtk, headless, about ten times slower a frame: most of it
      is its always-on FXAA pass, a full-screen shader in Mesa's software
      rasteriser), or "auto": gl when it can have a display, else vtk with a
      warning (`cdpr-drake bench` times the one in use).
    period_s: the camera's frame period (25 Hz in the paper).
    pixel_noise_std_px: std of the Gaussian noise added to each corner
      coordinate in geometric mode; seed makes it reproducible.
    tag_id: the AprilTag 36h11 id; tag_size_m: the black square's side.
    """

    mode: str = "geometric"
    period_s: float = 0.04
    intrinsics: IntrinsicsConfig = dataclasses.field(default_factory=IntrinsicsConfig)
    # From analysis/fit_camera_mount.py (see its docstring for the residuals).
    X_PC: PoseConfig = dataclasses.field(
        default_factory=lambda: PoseConfig(
            xyz=[-0.1254, 0.1172, -0.0518], rxyz_deg=[-179.625, -1.420, -179.035]
        )
    )
    # From analysis/fit_camera_mount.py.
    X_WT: PoseConfig = dataclasses.field(
        default_factory=lambda: PoseConfig(
            xyz=[-0.0848, 0.0882, 0.0], rxyz_deg=[0.0, 0.0, -1.706]
        )
    )
    # From analysis/fit_camera_mount.py: X_CT at the paper's X_WP* with the
    # fitted X_PC, X_WT (the paper's X_CT* = [-0.14, 0.115, 0.35; 178, -20,
    # 147] is 0.8 mm / 3.8° away, and would end the servo 3 cm off X_WP*).
    # A scenario's camera has None here: the goal from its desired_pose.
    X_CdT: PoseConfig | None = dataclasses.field(
        default_factory=lambda: PoseConfig(
            xyz=[-0.1393, 0.1149, 0.3502], rxyz_deg=[-178.791, -22.267, 148.710]
        )
    )
    tag_id: int = 0
    tag_size_m: float = 0.08
    pixel_noise_std_px: float = 0.0
    seed: int = 0
    renderer: str = "auto"

    def validate(self, where: str = "camera") -> None:
        """Refuses a bad camera with one line naming the field. The camera
        systems call it too, for a camera used without a scenario."""
        one_of(self.mode, CAMERA_MODES, f"{where}.mode")
        one_of(self.renderer, RENDERERS, f"{where}.renderer")
        period = positive_number(self.period_s, f"{where}.period_s")
        if period < 1.0 / limits.MAX_CAMERA_RATE_HZ:
            raise ConfigError(
                f"{where}.period_s: expected at least "
                f"{1.0 / limits.MAX_CAMERA_RATE_HZ:g} s, a frame rate of at most "
                f"{limits.MAX_CAMERA_RATE_HZ:g} Hz (a Python detection a frame; "
                f"high-speed cameras reach 1 kHz), got {self.period_s!r}"
            )
        self.intrinsics.validate(f"{where}.intrinsics")
        for name in ("X_PC", "X_WT"):
            getattr(self, name).validate(f"{where}.{name}")
        if self.X_CdT is not None:
            self.X_CdT.validate(f"{where}.X_CdT")
        limits.tag_id(self.tag_id, f"{where}.tag_id")
        positive_number(self.tag_size_m, f"{where}.tag_size_m")
        non_negative_number(self.pixel_noise_std_px, f"{where}.pixel_noise_std_px")
        random_seed(self.seed, f"{where}.seed")

    def camera_info(self) -> CameraInfo:
        k = self.intrinsics
        return CameraInfo(k.width, k.height, k.fx, k.fy, k.cx, k.cy)

    def K(self) -> np.ndarray:
        k = self.intrinsics
        return np.array([[k.fx, 0.0, k.cx], [0.0, k.fy, k.cy], [0.0, 0.0, 1.0]])

    def X_PC_transform(self) -> RigidTransform:
        return self.X_PC.to_rigid_transform("camera.X_PC")

    def X_WT_transform(self) -> RigidTransform:
        return self.X_WT.to_rigid_transform("camera.X_WT")

    def X_CdT_transform(self) -> RigidTransform:
        if self.X_CdT is None:
            raise ConfigError(
                "camera.X_CdT: not set; a scenario derives it from its "
                "desired_pose when validated (Scenario.validate)"
            )
        return self.X_CdT.to_rigid_transform("camera.X_CdT")


def desired_tag_pose(
    X_WPd: RigidTransform, X_PC: RigidTransform, X_WT: RigidTransform
) -> RigidTransform:
    """X_CdT = (X_WP* X_PC)⁻¹ X_WT: the tag's pose in the camera when the
    platform is at its desired pose X_WP* (camera mount X_PC, tag X_WT)."""
    return (X_WPd @ X_PC).inverse() @ X_WT


def project_tag_corners(X_CT: RigidTransform, K: np.ndarray, tag_size: float):
    """Pinhole projection of the tag's corners: returns (uv (4×2) pixels in
    ArUco's corner order, p_CQ (4×3) the corners in C)."""
    p_CQ = X_CT.multiply(tag_corners_T(tag_size).T).T
    z = p_CQ[:, 2:3]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = p_CQ[:, :2] / z * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
    return uv, p_CQ


def tag_in_view(
    X_CT: RigidTransform, K, width: int, height: int, tag_size: float, margin_px=0.0
) -> bool:
    """True if the tag's printed face is towards the camera, every corner is
    in front of it and every corner is inside the image by `margin_px`."""
    uv, p_CQ = project_tag_corners(X_CT, K, tag_size)
    # The camera must be on the +Tz side (the printed face), i.e. p_CT · z_T < 0.
    facing = X_CT.translation() @ X_CT.rotation().matrix()[:, 2] < 0.0
    if not facing or np.any(p_CQ[:, 2] <= 0.0):
        return False
    lo = -0.5 + margin_px
    return bool(
        np.all(uv[:, 0] >= lo)
        and np.all(uv[:, 0] <= width - 0.5 - margin_px)
        and np.all(uv[:, 1] >= lo)
        and np.all(uv[:, 1] <= height - 0.5 - margin_px)
    )
