"""The true camera as built: its intrinsics off the nominal ones, Brown–Conrady
lens distortion and the image pipeline's latency jitter. The controller
reads images with the nominal pinhole (model/camera.py); these are drawn
from a scenario's model_errors (scenario.make_models) for the true camera
(systems/camera.py's GeometricCamera).

Brown–Conrady (Brown, Photogrammetric Engineering 32, 1966; OpenCV's
model), on the normalised coordinates (x, y) = (X/Z, Y/Z) with r² = x² + y²:

    x_d = x (1 + k1 r² + k2 r⁴) + 2 p1 x y + p2 (r² + 2 x²),
    y_d = y (1 + k1 r² + k2 r⁴) + p1 (r² + 2 y²) + 2 p2 x y,

then u = f_x s_x x_d + c_x + δc_x, v = f_y s_y y_d + c_y + δc_y.
"""

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class CameraLens:
    """How the true camera differs from its nominal pinhole: fx and fy
    scaled by focal_scale (2), the principal point moved by
    principal_point_px (2), Brown–Conrady distortion [k1, k2, p1, p2] of the
    normalised coordinates, and each frame older by a delay drawn uniformly
    in [0, latency_jitter_s]."""

    focal_scale: np.ndarray
    principal_point_px: np.ndarray
    distortion: np.ndarray
    latency_jitter_s: float = 0.0

    def intrinsics(self, K) -> tuple[float, float, float, float]:
        """(fx, fy, cx, cy) of the true camera for the nominal K."""
        K = np.asarray(K, dtype=float)
        return (
            float(K[0, 0] * self.focal_scale[0]),
            float(K[1, 1] * self.focal_scale[1]),
            float(K[0, 2] + self.principal_point_px[0]),
            float(K[1, 2] + self.principal_point_px[1]),
        )


def distort(x: float, y: float, k1: float, k2: float, p1: float, p2: float):
    """Brown–Conrady's (x_d, y_d) of normalised coordinates (x, y)."""
    r2 = x * x + y * y
    radial = 1.0 + k1 * r2 + k2 * r2 * r2
    return (
        x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
        y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
    )
