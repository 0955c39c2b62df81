"""Poses as the paper writes them: [x, y, z; a, b, c] with ViSP's Rxyz Euler
angles in degrees, and their YAML form PoseConfig.

Below the robot, the kinematics and the camera, so that each of them can
hold a pose (a robot file's `initial_pose`, a scenario's poses, the camera's
mount and tag).
"""

import dataclasses

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from cdpr_drake.common.errors import ConfigError, finite_number


def pose_from_xyz_rxyz_deg(xyz, rxyz_deg) -> RigidTransform:
    """A pose from the paper's [x, y, z; a, b, c] with ViSP's Rxyz Euler
    angles in degrees: R = Rx(a) Ry(b) Rz(c) (intrinsic X-Y-Z). That is not
    Drake's RollPitchYaw, which is R = Rz(y) Ry(p) Rx(r)."""
    a, b, c = np.radians(rxyz_deg)
    R = (
        RotationMatrix.MakeXRotation(a)
        @ RotationMatrix.MakeYRotation(b)
        @ RotationMatrix.MakeZRotation(c)
    )
    return RigidTransform(R, np.asarray(xyz, dtype=float))


def xyz_rxyz_deg_from_pose(X: RigidTransform) -> tuple[np.ndarray, np.ndarray]:
    """The inverse of pose_from_xyz_rxyz_deg."""
    R = X.rotation().matrix()
    # R = Rx(a) Ry(b) Rz(c): R[0,2] = sin b, R[1,2] = -sin a cos b, ...
    b = np.arcsin(np.clip(R[0, 2], -1.0, 1.0))
    a = np.arctan2(-R[1, 2], R[2, 2])
    c = np.arctan2(-R[0, 1], R[0, 0])
    return X.translation().copy(), np.degrees([a, b, c])


@dataclasses.dataclass
class PoseConfig:
    """A pose as the paper writes it: xyz in m, ViSP Rxyz Euler angles in
    degrees, R = Rx(a) Ry(b) Rz(c)."""

    xyz: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    rxyz_deg: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])

    def validate(self, where: str = "pose") -> None:
        """Refuses a pose that is not 3 + 3 finite numbers, naming the field."""
        if not (has_length(self.xyz, 3) and has_length(self.rxyz_deg, 3)):
            raise ConfigError(f"{where}: expected xyz and rxyz_deg of 3 numbers")
        for name in ("xyz", "rxyz_deg"):
            for i, value in enumerate(getattr(self, name)):
                finite_number(value, f"{where}.{name}[{i}]")

    def to_rigid_transform(self, name: str = "pose") -> RigidTransform:
        """The pose as X (validated first; `name` is the field for errors)."""
        self.validate(name)
        return pose_from_xyz_rxyz_deg(self.xyz, self.rxyz_deg)


class DerivedPose(PoseConfig):
    """A PoseConfig computed from other fields rather than given: a
    scenario's desired tag pose camera.X_CdT, derived from its desired_pose
    (Scenario.validate). The type marks it, so that validating again derives
    it again from the fields as they are then, and the scenario's YAML
    leaves it out."""


def pose_config(X: RigidTransform, kind=PoseConfig) -> PoseConfig:
    """X as a PoseConfig (xyz in m, Rxyz in degrees), or as `kind`."""
    xyz, rxyz = xyz_rxyz_deg_from_pose(X)
    return kind(xyz=xyz.tolist(), rxyz_deg=rxyz.tolist())


def has_length(value, n: int) -> bool:
    """True if `value` has a length, and it is n."""
    try:
        return len(value) == n
    except TypeError:  # a number, None: no length at all
        return False
