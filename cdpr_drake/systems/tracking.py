"""The blocks of the tracking experiment: the mobile robot, the two-tag camera
and the known-tag correction."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform

from cdpr_drake.common.errors import non_negative_number
from cdpr_drake.model.camera import CameraConfig
from cdpr_drake.model.tag import tag_corners_T
from cdpr_drake.model.tracking import Track
from cdpr_drake.systems.leaf_system import DiscreteLeafSystem
from cdpr_drake.systems.noise import NoiseBlocks
from cdpr_drake.systems.plant import core_function, packed_pose


class MobileRobot(DiscreteLeafSystem):
    """The robot that carries the tag round the track; a function of time.

    Output ports:
      X_WT (abstract RigidTransform): the tag's pose.
      p_WT (3): its position.
      track_phase (1): laps run since the start (Track.phase).
    """

    def __init__(self, track: Track):
        super().__init__()
        self.track = track
        self.X_WT_output = self.DeclareAbstractOutputPort(
            "X_WT",
            lambda: AbstractValue.Make(RigidTransform()),
            lambda c, v: v.set_value(track.X_WT(c.get_time())),
            {self.time_ticket()},
        )
        self.p_WT_output = self.DeclareVectorOutputPort(
            "p_WT",
            3,
            lambda c, o: o.SetFromVector(track.point(track.phase(c.get_time()))),
            {self.time_ticket()},
        )
        self.track_phase_output = self.DeclareVectorOutputPort(
            "track_phase",
            1,
            lambda c, o: o.SetAtIndex(0, track.phase(c.get_time())),
            {self.time_ticket()},
        )


class TwoTagCamera(DiscreteLeafSystem):
    """The geometric camera of camera.GeometricCamera, with the servoed tag
    moving (its pose an input) and a fixed tag of another id.

    Input ports:
      X_WP (abstract RigidTransform): the true platform pose.
      X_WT (abstract RigidTransform): the robot's tag pose.
    Output ports (from the held frame, no direct feedthrough):
      corners_px (8), visible (1): the robot's tag, as GeometricCamera.
      fixed_corners_px (8), fixed_visible (1): the fixed tag (X_WT2), visible
        only at least `fixed_margin_px` inside the image; always 0 without it.

    Rate: a frame at t = k · period and at initialisation, by an unrestricted
    update (applied before the discrete updates of the same instant).
    Equation: X_CTi = (X_WP · X_PC)⁻¹ · X_WTi, pinhole projection of the four
    corners, N(0, σ²) pixel noise seeded by (seed, k, tag). The distinct ids
    make the two detections distinguishable, as a real detector's ids do.
    """

    def __init__(
        self, config: CameraConfig, X_WT2: RigidTransform | None, fixed_margin_px=0.0
    ):
        super().__init__()
        config.validate()
        self._X_PC = config.X_PC_transform()
        self._X_WT2 = X_WT2
        self._margin2 = non_negative_number(fixed_margin_px, "fixed_margin_px")
        self._K = config.K()
        self._size = (config.intrinsics.width, config.intrinsics.height)
        self._tag_size = config.tag_size_m
        self._sigma = config.pixel_noise_std_px
        self._seed = config.seed
        self._period = config.period_s
        # Constants of every frame (as camera.GeometricCamera's): the corners
        # in T as the 3×4 RigidTransform.multiply takes, the intrinsics.
        self._p_TQ = np.asfortranarray(tag_corners_T(self._tag_size).T)
        self._fc = tuple(
            float(v) for v in (*self._K[:2, :2].diagonal(), *self._K[:2, 2])
        )
        # Both tags' frames in compiled calls (camera.GeometricCamera's
        # project_tag, with the fixed tag's margin), the noise made ahead.
        self._core_project = core_function("project_tag")
        self._X_CP = packed_pose(self._X_PC.inverse())
        self._X_WT2_packed = None if X_WT2 is None else packed_pose(X_WT2)
        self._p_TQ_rows = np.ascontiguousarray(tag_corners_T(self._tag_size))
        self._cameras = [
            np.array([*self._fc, *self._size, margin])
            for margin in (0.0, self._margin2)
        ]
        self._noise = [
            NoiseBlocks(lambda k, tag=tag: self._draw_noise(k, tag)) for tag in (0, 1)
        ]
        self._frame_buffer = np.empty(9)
        rt = AbstractValue.Make(RigidTransform())
        self.X_WP_input = self.DeclareAbstractInputPort("X_WP", rt)
        self.X_WT_input = self.DeclareAbstractInputPort("X_WT", rt.Clone())
        # State: [corners (8), visible, fixed corners (8), fixed visible].
        self._state = self.DeclareDiscreteState(18)
        ticket = {self.discrete_state_ticket(self._state)}

        def out(name, sl):
            def calc(context, output):
                output.SetFromVector(
                    context.get_discrete_state(self._state).value()[sl]
                )

            return self.DeclareVectorOutputPort(name, sl.stop - sl.start, calc, ticket)

        self.corners_output = out("corners_px", slice(0, 8))
        self.visible_output = out("visible", slice(8, 9))
        self.fixed_corners_output = out("fixed_corners_px", slice(9, 17))
        self.fixed_visible_output = out("fixed_visible", slice(17, 18))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._update)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._update)

    def X_CT(self, X_WP: RigidTransform, X_WT: RigidTransform) -> RigidTransform:
        return (X_WP @ self._X_PC).inverse() @ X_WT

    def _frame(self, X_CT, margin, k, tag):
        """The corners (8) if the tag is in view (model.camera.tag_in_view
        with `margin`), else None. tag_in_view and project_tag_corners in
        one pass, with one projection and scalar arithmetic on the 4
        corners: the same operations as their numpy forms, so the same
        pixels (as camera.GeometricCamera)."""
        (r00, r01, r02, tx), (r10, r11, r12, ty), (r20, r21, r22, tz) = (
            X_CT.GetAsMatrix34().tolist()
        )
        # The printed face towards the camera, every corner in front of it.
        if not tx * r02 + ty * r12 + tz * r22 < 0.0:
            return None
        corners = X_CT.multiply(self._p_TQ).T.tolist()  # p_CQ, 4×3
        if not all(z > 0.0 for _, _, z in corners):
            return None
        fx, fy, cx, cy = self._fc
        width, height = self._size
        lo = -0.5 + margin
        u_max, v_max = width - 0.5 - margin, height - 0.5 - margin
        uv = []
        for X, Y, Z in corners:
            u, v = X / Z * fx + cx, Y / Z * fy + cy
            if not (lo <= u <= u_max and lo <= v <= v_max):
                return None
            uv += (u, v)
        uv = np.array(uv)
        if self._sigma > 0:
            uv = uv + self._noise[tag](k)
        return uv

    def _draw_noise(self, k: int, tag: int) -> np.ndarray:
        rng = np.random.default_rng([self._seed, k, tag])
        return rng.normal(0.0, self._sigma, (4, 2)).ravel()

    def _frame_compiled(self, M_WP, X_WT_packed, k, tag):
        """_frame by the compiled core: the same tests and pinhole."""
        frame = self._frame_buffer
        core = self._core_project
        if not core(
            M_WP, self._X_CP, X_WT_packed, self._p_TQ_rows, self._cameras[tag], frame
        ):
            return None
        uv = frame[0:8].copy()
        if self._sigma > 0:
            uv += self._noise[tag](k)
        return uv

    def _update(self, context, state):
        X_WP = self.X_WP_input.Eval(context)
        k = int(round(context.get_time() / self._period))
        x = state.get_mutable_discrete_state().get_mutable_vector(self._state)
        v = x.value().copy()
        uv2 = None
        if self._core_project is not None:
            M_WP = X_WP.GetAsMatrix34().T
            X_WT = packed_pose(self.X_WT_input.Eval(context))
            uv = self._frame_compiled(M_WP, X_WT, k, 0)
            if self._X_WT2_packed is not None:
                uv2 = self._frame_compiled(M_WP, self._X_WT2_packed, k, 1)
        else:
            X_WT = self.X_WT_input.Eval(context)
            uv = self._frame(self.X_CT(X_WP, X_WT), 0.0, k, 0)
            if self._X_WT2 is not None:
                uv2 = self._frame(self.X_CT(X_WP, self._X_WT2), self._margin2, k, 1)
        if uv is None:
            v[8] = 0.0  # the last corners are held
        else:
            v[0:8], v[8] = uv, 1.0
        if uv2 is None:
            v[17] = 0.0
        else:
            v[9:17], v[17] = uv2, 1.0
        x.SetFromVector(v)


class KnownTagCorrection(DiscreteLeafSystem):
    """The pose correction from the fixed tag of known pose.

    Input ports:
      X_CT2 (abstract RigidTransform): the fixed tag in the camera (measured,
        FeatureExtraction of tag 2).
      visible (1): 1.0 if the fixed tag was detected in the last frame.
    Output ports (direct feedthrough; the inputs are held by the extraction):
      X_WP_correction (abstract RigidTransform): X_WT2 · X_CT2⁻¹ · X̂_PC⁻¹.
      correction_valid (1): the visible flag.
    """

    def __init__(self, X_WT2: RigidTransform, X_PC: RigidTransform):
        super().__init__()
        self._X_WT2 = X_WT2
        self._X_CP = X_PC.inverse()
        self.X_CT2_input = self.DeclareAbstractInputPort(
            "X_CT2", AbstractValue.Make(RigidTransform())
        )
        self.visible_input = self.DeclareVectorInputPort("visible", 1)
        self.X_WP_correction_output = self.DeclareAbstractOutputPort(
            "X_WP_correction",
            lambda: AbstractValue.Make(RigidTransform()),
            self._calc_X_WP,
            {self.input_port_ticket(self.X_CT2_input.get_index())},
        )
        self.correction_valid_output = self.DeclareVectorOutputPort(
            "correction_valid",
            1,
            lambda c, o: o.SetFromVector(self.visible_input.Eval(c)),
            {self.input_port_ticket(self.visible_input.get_index())},
        )

    def correction(self, X_CT2: RigidTransform) -> RigidTransform:
        return self._X_WT2 @ X_CT2.inverse() @ self._X_CP

    def _calc_X_WP(self, context, output):
        output.set_value(self.correction(self.X_CT2_input.Eval(context)))
