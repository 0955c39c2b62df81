"""The FeatureExtraction block of the paper's Fig. 4: AprilTag detection,
PnP, and the 2½D features (cdpr_drake.model.features), plus the features of
the IBVS or PBVS law when one of them is chosen."""

import cv2
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.sensors import ImageRgba8U

from cdpr_drake.common.errors import ConfigError, non_negative_number, one_of
from cdpr_drake.model.camera import CameraConfig
from cdpr_drake.model.features import (
    SERVO_LAWS,
    corner_features,
    features_with_rotation,
    normalised_points,
)
from cdpr_drake.model.tag import tag_corners_T, tag_dictionary
from cdpr_drake.systems.leaf_system import DiscreteLeafSystem
from cdpr_drake.systems.plant import core_function, packed_pose


def make_detector() -> cv2.aruco.ArucoDetector:
    """ArUco's detector for AprilTag 36h11 with sub-pixel corner refinement."""
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    # The edge of the white quiet zone against the darker floor is a
    # candidate square too, nested 2 cells outside the black one; at the
    # default 0.125 ArUco merges the two and keeps the wrong one (seen here
    # at the desired pose).
    params.minMarkerDistanceRate = 0.05
    # One adaptive threshold, not ArUco's three (windows 3, 13, 23 px): 0.6 ms
    # a frame instead of 1.4, the same corners on the rendered test poses.
    # 23 px is wider than a cell at the closest view (15 px at 0.26 m), so
    # the window always spans the black border and the white around it.
    params.adaptiveThreshWinSizeMin = 23
    params.adaptiveThreshWinSizeMax = 23
    return cv2.aruco.ArucoDetector(tag_dictionary(), params)


def detect_tag_corners(detector, image_gray: np.ndarray, tag_id: int):
    """The 4 corners (4×2 px, ArUco's order) of tag `tag_id`, or None."""
    corners, ids, _ = detector.detectMarkers(image_gray)
    if ids is None:
        return None
    for c, i in zip(corners, ids.reshape(-1), strict=True):
        if i == tag_id:
            return c.reshape(4, 2).astype(float)
    return None


def tag_pose_from_corners(corners_px, K: np.ndarray, tag_size: float):
    """X_CT from the 4 corners by solvePnP (SOLVEPNP_IPPE_SQUARE), or None."""
    return _tag_pose(corners_px, K, tag_corners_T(tag_size))


def _tag_pose(corners_px, K: np.ndarray, p_TQ: np.ndarray):
    """tag_pose_from_corners with the object points p_TQ (4×3) given."""
    pose = _pnp(corners_px, K, p_TQ)
    if pose is None:
        return None
    return RigidTransform(RotationMatrix(pose[0]), pose[1])


def _pnp(corners_px, K: np.ndarray, p_TQ: np.ndarray):
    """(R_CT (3×3), p_CT (3,)) by solvePnP, or None."""
    ok, rvec, tvec = cv2.solvePnP(
        p_TQ,
        np.asarray(corners_px, dtype=float).reshape(4, 1, 2),
        K,
        None,
        flags=cv2.SOLVEPNP_IPPE_SQUARE,
    )
    if not ok:
        return None
    R, _ = cv2.Rodrigues(rvec)
    return R, tvec.reshape(3)


# Layout of the state vector of an update (`_state_vector`), one discrete
# group per slice.
_S, _Z, _TU, _O, _VIS, _X = (
    slice(0, 6),
    slice(6, 7),
    slice(7, 10),
    slice(10, 12),
    slice(12, 13),
    slice(13, 25),
)
# With law "ibvs", after those: the corners' x, y (8) and depths (4).
_CORNERS, _DEPTHS = slice(25, 33), slice(33, 37)


class FeatureExtraction(DiscreteLeafSystem):
    """Detects the tag, estimates its pose and computes the 2½D features.

    Input ports, by `source`:
      "image": rgb_image (abstract ImageRgba8U), e.g. from
        camera.add_rendered_camera. The tag is found by
        cv2.aruco.ArucoDetector (AprilTag 36h11, sub-pixel refinement).
      "corners": corners_px (8, ArUco's corner order) and corners_visible
        (1), from camera.GeometricCamera.
    Output ports (all from the discrete state, no direct feedthrough):
      features (6): s = [p_CdC, x_o, y_o, θu_z]
      depth (1): Z = p_CT.z
      theta_u_CdC (3): θu of R_CdC
      image_point (2): (x_o, y_o), normalised
      visible (1): 1.0 if the tag was found in the last frame, else 0.0
      X_CT (abstract RigidTransform): the tag pose in the camera (the PBVS
        law's input)
    and, by `law` (the servo law these features are for, SERVO_LAWS):
      "ibvs": features_ibvs (8), [x_1, y_1, …, x_4, y_4], the measured
        corners by K⁻¹ (features.normalised_points), in ArUco's order;
        corner_depths (4), the corners' depths in C by the PnP pose.
      "pbvs": features_pbvs (6), [p_CdC; θu(R_CdC)] (s* = 0), for the logs.

    Rate: periodic, at the camera period (and at initialisation), `offset`
    seconds after the camera's exposures (processing latency; assembly/closed_loop.py
    explains why a sampled chain needs it).

    Equations: X_CT = solvePnP(IPPE_SQUARE) of the four corners with the
    known tag size; X_CdC = X_CdT · X_CT⁻¹; s as in cdpr_drake.model.features
    (the compiled core's `features_2half` when built, except for IBVS).
    When the tag is not found the last values are held and visible = 0.
    Before the first detection the outputs are those of X_CT = X_CdT (s = s*,
    so a servo law that ignores `visible` commands nothing).
    """

    def __init__(
        self,
        config: CameraConfig,
        source: str | None = None,
        offset: float = 0.0,
        law: str = "2.5d",
    ):
        super().__init__()
        offset = non_negative_number(offset, "offset")
        self.law = one_of(law, SERVO_LAWS, "law")
        config.validate()
        if source is None:
            source = "image" if config.mode == "rendered" else "corners"
        if source not in ("image", "corners"):
            raise ConfigError(
                f"FeatureExtraction source: expected 'image' or 'corners', "
                f"got {source!r}"
            )
        self.source = source
        self._K = config.K()
        self._tag_size = config.tag_size_m
        self._tag_id = config.tag_id
        self._X_CdT = config.X_CdT_transform()
        self._p_TQ = tag_corners_T(self._tag_size)  # the PnP's object points
        # The 2½D features in one compiled call (not for IBVS, whose corner
        # features need the pose itself).
        self._core_features = (
            None if self.law == "ibvs" else core_function("features_2half")
        )
        self._X_CdT_packed = packed_pose(self._X_CdT)
        self._state = np.empty(_X.stop)
        if source == "image":
            self._detector = make_detector()
            k = config.intrinsics
            self.rgb_image_input = self.DeclareAbstractInputPort(
                "rgb_image", AbstractValue.Make(ImageRgba8U(k.width, k.height))
            )
        else:
            self.corners_input = self.DeclareVectorInputPort("corners_px", 8)
            self.corners_visible_input = self.DeclareVectorInputPort(
                "corners_visible", 1
            )

        # One discrete group per output, each a state output port (C++):
        # a Python output port per signal cost more than the update.
        x0 = self._state_vector(self._X_CdT, 0.0)
        layout = [_S, _Z, _TU, _O, _VIS, _X]
        if self.law == "ibvs":
            layout += [_CORNERS, _DEPTHS]
        self._groups = [(sl, self.DeclareDiscreteState(x0[sl])) for sl in layout]
        index = {sl.start: i for sl, i in self._groups}
        self._vis_index, self._X_index = index[_VIS.start], index[_X.start]
        self._S_index, self._TU_index = index[_S.start], index[_TU.start]
        self.features_output = self.DeclareStateOutputPort("features", index[0])
        self.depth_output = self.DeclareStateOutputPort("depth", index[_Z.start])
        self.theta_u_output = self.DeclareStateOutputPort("theta_u_CdC", self._TU_index)
        self.image_point_output = self.DeclareStateOutputPort(
            "image_point", index[_O.start]
        )
        self.visible_output = self.DeclareStateOutputPort("visible", self._vis_index)
        self.X_CT_output = self.DeclareAbstractOutputPort(
            "X_CT",
            lambda: AbstractValue.Make(RigidTransform()),
            self._calc_X_CT,
            {self.discrete_state_ticket(self._X_index)},
        )
        self.features_ibvs_output = self.corner_depths_output = None
        self.features_pbvs_output = None
        if self.law == "ibvs":
            self.features_ibvs_output = self.DeclareStateOutputPort(
                "features_ibvs", index[_CORNERS.start]
            )
            self.corner_depths_output = self.DeclareStateOutputPort(
                "corner_depths", index[_DEPTHS.start]
            )
        elif self.law == "pbvs":
            self.features_pbvs_output = self.DeclareVectorOutputPort(
                "features_pbvs",
                6,
                self._calc_features_pbvs,
                {
                    self.discrete_state_ticket(self._S_index),
                    self.discrete_state_ticket(self._TU_index),
                },
            )
        self.DeclarePeriodicDiscreteUpdateEvent(config.period_s, offset, self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._update)

    @property
    def X_CdT(self) -> RigidTransform:
        """The desired tag pose the features are computed against."""
        return self._X_CdT

    @property
    def p_TQ(self) -> np.ndarray:
        """The tag's corners (4×3, in T, ArUco's order): the PnP's object
        points and IBVS's points."""
        return self._p_TQ.copy()

    def _state_vector(
        self, X_CT: RigidTransform, visible: float, corners_px=None
    ) -> np.ndarray:
        s, Z, _, _, tu = features_with_rotation(X_CT, self._X_CdT)
        s = s.tolist()
        # One array from floats: np.concatenate of six pieces cost
        # more than the features.
        values = [
            *s,
            Z,
            *tu,
            s[3],
            s[4],
            visible,
            *X_CT.GetAsMatrix34().ravel().tolist(),
        ]
        if self.law == "ibvs":
            xy, Z_Q = corner_features(X_CT, self._p_TQ)
            if corners_px is not None:  # measured; else the pose's projection
                xy = normalised_points(corners_px, self._K)
            values += [*xy.tolist(), *Z_Q.tolist()]
        return np.array(values)

    def corners(self, context):
        """The tag corners (4×2 px) in the current input, or None."""
        if self.source == "corners":
            if self.corners_visible_input.Eval(context)[0] < 0.5:
                return None
            return self.corners_input.Eval(context).reshape(4, 2)
        image = self.rgb_image_input.Eval(context)
        gray = cv2.cvtColor(image.data, cv2.COLOR_RGBA2GRAY)
        return detect_tag_corners(self._detector, gray, self._tag_id)

    def _update(self, context, discrete_state):
        corners = self.corners(context)
        pose = None
        if corners is not None:
            pose = _pnp(corners, self._K, self._p_TQ)
        if pose is None or pose[1][2] <= 0.0:
            # Hold the rest.
            discrete_state.get_mutable_vector(self._vis_index).SetAtIndex(0, 0.0)
            return
        R_CT, p_CT = pose
        x = self._state
        core = self._core_features
        if core is None or not core(R_CT, p_CT, self._X_CdT_packed, x):
            X_CT = RigidTransform(RotationMatrix(R_CT), p_CT)
            x = self._state_vector(X_CT, 1.0, corners)
        for sl, index in self._groups:
            discrete_state.get_mutable_vector(index).SetFromVector(x[sl])

    def _calc_features_pbvs(self, context, output):
        s = context.get_discrete_state(self._S_index).value()
        tu = context.get_discrete_state(self._TU_index).value()
        output.SetFromVector(np.concatenate([s[0:3], tu]))

    def _calc_X_CT(self, context, output):
        X = context.get_discrete_state(self._X_index).value().reshape(3, 4)
        output.set_value(RigidTransform(X))
