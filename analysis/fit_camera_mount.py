"""Fit the camera mount X_PC and the tag pose X_WT to the paper's values.

The paper (Sec. IV) gives the platform poses X_WP0, X_WP*, the tag poses in
the camera X_CT0, X_CT* and the tag centre's normalised image points o0, o*,
but not the mount X_PC nor the tag pose X_WT. They are tied by

    X_CT = (X_WP · X_PC)⁻¹ · X_WT.

Unknowns: X_PC (6) and X_WT with the tag lying face up on the floor, z = 0
and +Tz = +Wz (x, y, yaw: 3). Residuals, each scaled to be O(1) at the
precision the paper prints: position of the tag in C (mm), the rotation error
θu(R_CTpaperᵀ R_CT) (deg), and o (in units of 0.005, the rounding of o).

With a free tag height the solutions form a one-parameter family (the
hand-eye problem AX = XB with a single motion); the floor z = 0 picks one. A
weak regulariser keeps the mount near 5 cm below the platform's centre with
its optical axis down (its weight changes the result by under 1 mm); it
matters only if the tag height is freed. The residuals that remain come from
the paper's own numbers: the relative rotation of the platform (49.8°) and
of the camera (46.2°) between the two poses differ by 3.6°, which no rigid
mount can absorb.

Result (python -m analysis.fit_camera_mount):
  X_PC = [-0.1254, 0.1172, -0.0518 m; -179.62, -1.42, -179.03 deg]
  X_WT = [-0.0848, 0.0882, 0 m; 0, 0, -1.71 deg]
  X_CT0: 0.6 mm, 3.1°;  X_CT*: 0.8 mm, 3.8°;  o0: 0.0029;  o*: 0.0077
  X_CdT (default desired tag pose) = X_CT at X_WP* =
         [-0.1393, 0.1149, 0.3502 m; -178.79, -22.27, 148.71 deg]
The mount is 5 cm below the platform's centre, off one corner of the
0.18 × 0.17 m platform (a bracket), optical axis 1.5° from straight down.

Intrinsics and tag size: o0 = [0.38, −0.19] and o* = [−0.39, 0.33] (depths
0.26 m and 0.35 m) must fit in 640 × 480 with the whole tag around them. The
script checks the smallest distance of a corner to the image border along
the ideal 2½D VS path (the camera moves straight in W, o straight in the
image), for a few focal lengths and tag sizes. f = 400 px and an 8 cm tag
keep 42 px of margin, room for the sideways drift of the image trajectory
that cable slack causes, with the tag still 90-120 px wide for PnP.
"""

import sys

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from scipy.optimize import least_squares

from cdpr_drake.model.camera import CameraConfig, project_tag_corners, tag_in_view
from cdpr_drake.model.control import rotation_from_theta_u
from cdpr_drake.model.features import (
    features_from_pose,
    interaction_matrix_inverse,
    theta_u,
)
from cdpr_drake.model.kinematics import pose_from_xyz_rxyz_deg, xyz_rxyz_deg_from_pose

# Paper Sec. IV (docs/notes.md, section 4).
X_WP0 = pose_from_xyz_rxyz_deg([0.202, 0.118, 0.268], [-18, 10, 4])
X_WPd = pose_from_xyz_rxyz_deg([-0.11, -0.20, 0.366], [13, -20, 33])
X_CT0 = pose_from_xyz_rxyz_deg([0.1, -0.05, 0.26], [165, 10, 179])
X_CTd = pose_from_xyz_rxyz_deg([-0.14, 0.115, 0.35], [178, -20, 147])
o0 = np.array([0.38, -0.19])
od = np.array([-0.39, 0.33])
PAPER = [(X_WP0, X_CT0, o0), (X_WPd, X_CTd, od)]

# Nominal mount: optical axis down, Cx = −Px (a 180° turn about Py).
R_PC_NOMINAL = RotationMatrix.MakeYRotation(np.pi)
P_PC_NOMINAL = np.array([0.0, 0.0, -0.05])
O_SCALE = 0.005  # the rounding of the paper's o
REGULARISATION = 0.1


def unpack(q) -> tuple[RigidTransform, RigidTransform]:
    """q = [p_PC (3), rotation vector of R_PC relative to nominal (3),
    x_WT, y_WT, yaw_WT] → (X_PC, X_WT)."""
    R_PC = R_PC_NOMINAL @ RotationMatrix(rotation_from_theta_u(q[3:6]))
    X_PC = RigidTransform(R_PC, q[0:3])
    X_WT = RigidTransform(RotationMatrix.MakeZRotation(q[8]), [q[6], q[7], 0.0])
    return X_PC, X_WT


def pose_errors(X_PC: RigidTransform, X_WT: RigidTransform):
    """For the initial and the desired pose: (Δp_CT (3, m), θu error (3, rad),
    Δo (2)), model minus paper."""
    out = []
    for X_WP, X_CT_paper, o_paper in PAPER:
        X_CT = (X_WP @ X_PC).inverse() @ X_WT
        dp = X_CT.translation() - X_CT_paper.translation()
        dth = theta_u(X_CT_paper.rotation().inverse() @ X_CT.rotation())
        p = X_CT.translation()
        out.append((dp, dth, p[:2] / p[2] - o_paper))
    return out


def _residuals(q, regularisation):
    X_PC, X_WT = unpack(q)
    r = []
    for dp, dth, do in pose_errors(X_PC, X_WT):
        r += [dp * 1e3, np.degrees(dth), do / O_SCALE]
    # 1 cm off the nominal position or 0.1 off the vertical axis costs 1
    # before the weight.
    r.append(regularisation * (q[0:3] - P_PC_NOMINAL) * 100)
    r.append(regularisation * X_PC.rotation().matrix()[0:2, 2] * 10)
    return np.concatenate(r)


def fit(regularisation: float = REGULARISATION, starts: int = 8):
    """Least squares from a few starts; returns (X_PC, X_WT, scipy result)."""
    best = None
    for seed in range(starts):
        rng = np.random.default_rng(seed)
        q0 = np.concatenate(
            [
                P_PC_NOMINAL + rng.normal(0, 0.05, 3),
                rng.normal(0, 0.2, 3),
                [0.0, 0.0, rng.uniform(-np.pi, np.pi)],
            ]
        )
        sol = least_squares(_residuals, q0, args=(regularisation,), x_scale="jac")
        if best is None or sol.cost < best.cost:
            best = sol
    X_PC, X_WT = unpack(best.x)
    # Report the yaw in (−π, π].
    X_WT = RigidTransform(
        RotationMatrix.MakeZRotation(np.angle(np.exp(1j * best.x[8]))),
        X_WT.translation(),
    )
    return X_PC, X_WT, best


def ideal_servo_path(X_WC0: RigidTransform, X_WT: RigidTransform, X_CdT, steps=400):
    """The camera poses X_WC along ideal 2½D VS (perfect model, e = s − s*
    decays as exp(−λt)), integrated in τ = λt to τ = 8 (e down to 3e-4).
    The camera twist V = −L_s⁻¹ e is in C, paper order [v; ω]."""
    s_star = features_from_pose(X_CdT, X_CdT)[0]
    X_WC = X_WC0
    path = [X_WC]
    dtau = 8.0 / steps
    for _ in range(steps):
        X_CT = X_WC.inverse() @ X_WT
        s, Z, _ = features_from_pose(X_CT, X_CdT)
        R_CdC = (X_CdT @ X_CT.inverse()).rotation()
        V = -interaction_matrix_inverse(R_CdC, s[3], s[4], Z) @ (s - s_star)
        X_WC = X_WC @ RigidTransform(
            RotationMatrix(rotation_from_theta_u(V[3:] * dtau)), V[:3] * dtau
        )
        path.append(X_WC)
    return path


def corner_margin_px(X_CT, config: CameraConfig) -> float:
    """Smallest distance (px) of a tag corner to the image border; negative
    when a corner is outside."""
    k = config.intrinsics
    uv, _ = project_tag_corners(X_CT, config.K(), config.tag_size_m)
    return float(
        min(
            uv[:, 0].min() + 0.5,
            k.width - 0.5 - uv[:, 0].max(),
            uv[:, 1].min() + 0.5,
            k.height - 0.5 - uv[:, 1].max(),
        )
    )


def path_margin_px(config: CameraConfig, X_PC=None, X_WT=None) -> float:
    """The smallest corner margin along the ideal 2½D VS path from X_WP0 to
    the desired tag pose config.X_CdT; −inf if the tag leaves the view."""
    X_PC = config.X_PC_transform() if X_PC is None else X_PC
    X_WT = config.X_WT_transform() if X_WT is None else X_WT
    k = config.intrinsics
    margin = np.inf
    for X_WC in ideal_servo_path(X_WP0 @ X_PC, X_WT, config.X_CdT_transform()):
        X_CT = X_WC.inverse() @ X_WT
        if not tag_in_view(X_CT, config.K(), k.width, k.height, config.tag_size_m):
            return -np.inf
        margin = min(margin, corner_margin_px(X_CT, config))
    return margin


def _format_pose(X: RigidTransform) -> str:
    xyz, rxyz = xyz_rxyz_deg_from_pose(X)
    return (
        f"xyz=[{', '.join(f'{v:.4f}' for v in xyz)}], "
        f"rxyz_deg=[{', '.join(f'{v:.3f}' for v in rxyz)}]"
    )


def main(argv=None) -> int:
    X_PC, X_WT, sol = fit()
    print("Fitted (tag on the floor, z = 0, face up):")
    print(f"  X_PC: {_format_pose(X_PC)}")
    print(f"  X_WT: {_format_pose(X_WT)}")
    print(f"  X_CdT = X_CT at X_WP*: {_format_pose((X_WPd @ X_PC).inverse() @ X_WT)}")
    print("Residuals, model − paper:")
    for name, (dp, dth, do) in zip(
        ("initial", "desired"), pose_errors(X_PC, X_WT), strict=True
    ):
        print(
            f"  {name}: X_CT position {np.linalg.norm(dp) * 1e3:.2f} mm "
            f"({', '.join(f'{v * 1e3:+.2f}' for v in dp)}), "
            f"rotation {np.degrees(np.linalg.norm(dth)):.2f} deg, "
            f"o {np.linalg.norm(do):.4f} ({do[0]:+.4f}, {do[1]:+.4f})"
        )
    print("Smallest tag-corner margin (px) along the ideal 2½D VS path, 640 × 480:")
    sizes = (0.04, 0.05, 0.06, 0.08)
    print("  f (px) \\ tag (m)  " + "  ".join(f"{s:7.2f}" for s in sizes))
    for f in (350.0, 400.0, 450.0, 500.0):
        row = []
        for s in sizes:
            c = CameraConfig(tag_size_m=s)
            c.intrinsics.fx = c.intrinsics.fy = f
            row.append(path_margin_px(c, X_PC, X_WT))
        print(f"  {f:6.0f}            " + "  ".join(f"{m:7.1f}" for m in row))
    c = CameraConfig()
    print(
        f"Defaults (f = {c.intrinsics.fx:.0f} px, tag {c.tag_size_m * 100:.0f} cm): "
        f"margin {path_margin_px(c):.1f} px"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
