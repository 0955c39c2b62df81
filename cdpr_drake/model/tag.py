"""The AprilTag 36h11 target: its corners, its texture and its render mesh.

Tag frame T (OpenCV's convention for `solvePnP(..., SOLVEPNP_IPPE_SQUARE)`):
origin at the centre of the tag, +Tz out of the printed face, +Tx to the
right and +Ty up in the marker image as `cv2.aruco.generateImageMarker` draws
it. `tag_size` is the side of the black square (the marker length that
ArUco's pose estimation expects); the white quiet zone around it is extra.
"""

import os
import tempfile
from pathlib import Path

import cv2
import numpy as np

TAG_DICTIONARY = cv2.aruco.DICT_APRILTAG_36h11


# The black square is 8 cells: 6×6 data bits and a 1-cell black border.
TAG_CELLS = 8


def tag_dictionary():
    return cv2.aruco.getPredefinedDictionary(TAG_DICTIONARY)


def tag_corners_T(tag_size: float) -> np.ndarray:
    """The 4 corners p_TQi (4×3) in ArUco's order: top-left, top-right,
    bottom-right, bottom-left of the marker image, i.e. the object points of
    SOLVEPNP_IPPE_SQUARE."""
    h = 0.5 * tag_size
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


def tag_image(
    tag_id: int = 0, cell_px: int = 32, quiet_zone_cells: int = 2
) -> np.ndarray:
    """The tag as a grey-scale uint8 image, with a white quiet zone of
    `quiet_zone_cells` cells on every side."""
    marker = cv2.aruco.generateImageMarker(
        tag_dictionary(), tag_id, TAG_CELLS * cell_px, borderBits=1
    )
    q = quiet_zone_cells * cell_px
    return cv2.copyMakeBorder(marker, q, q, q, q, cv2.BORDER_CONSTANT, value=255)


def _write_atomically(path: Path, data: bytes) -> None:
    # Several processes (pytest workers, parallel runs) may write the same
    # cache file; a rename is atomic, a partial write would not be.
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.replace(tmp, path)


def tag_mesh_path(
    tag_id: int = 0,
    tag_size: float = 0.06,
    quiet_zone_cells: int = 2,
    cell_px: int = 64,
    blur_cells: float = 1 / 32,
    directory: str | os.PathLike | None = None,
) -> Path:
    """Writes (once) the textured tag as OBJ + MTL (map_Kd) + PNG and returns
    the OBJ's path.

    The mesh is one square in the Tz = 0 plane, facing +Tz, in metres, whose
    texture is `tag_image`; the black square spans ±tag_size/2. The files go
    to `directory`, by default a cache folder in the system's temp dir.

    The texture is RGB (RenderEngineGl ignores a grey-scale one and draws
    the tag white) and band-limited: blurred by a Gaussian of σ =
    `blur_cells` cells, 0.3 mm on the 8 cm tag, 0.3-0.5 px in the image at
    0.4-0.26 m, the blur of a lens. RenderEngineGl samples the nearest texel
    and does no anti-aliasing, so a sharp texture renders as staircase edges:
    corners to 0.28 px rms and 0.8° of PnP angle error on the test poses,
    against 0.14 px and 0.3° with the blur (2× supersampling got 0.18 px at
    three times the render cost). 64 texels a cell keep the nearest texel
    within 0.12 px of the sample point at the closest view; the texture's
    size costs nothing per frame (one lookup a pixel).
    """
    if directory is None:
        directory = Path(tempfile.gettempdir()) / "cdpr_drake_tags"
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    stem = (
        f"tag36h11_{tag_id}_{tag_size * 1e3:.3f}mm_q{quiet_zone_cells}_{cell_px}px"
        f"_blur{blur_cells:.4f}"
    )
    obj, mtl, png = (directory / f"{stem}.{ext}" for ext in ("obj", "mtl", "png"))
    if obj.exists() and mtl.exists() and png.exists():
        return obj
    texture = tag_image(tag_id, cell_px, quiet_zone_cells)
    if blur_cells > 0:
        texture = cv2.GaussianBlur(texture, (0, 0), blur_cells * cell_px)
    ok, encoded = cv2.imencode(".png", cv2.cvtColor(texture, cv2.COLOR_GRAY2BGR))
    assert ok
    _write_atomically(png, encoded.tobytes())
    _write_atomically(
        mtl,
        (
            f"newmtl tag\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nillum 1\nmap_Kd {png.name}\n"
        ).encode(),
    )
    h = 0.5 * tag_size * (TAG_CELLS + 2 * quiet_zone_cells) / TAG_CELLS
    # Texture v = 1 is the image's top row: top of the image = +Ty.
    _write_atomically(
        obj,
        (
            f"mtllib {mtl.name}\n"
            f"v {-h} {-h} 0\nv {h} {-h} 0\nv {h} {h} 0\nv {-h} {h} 0\n"
            "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
            "vn 0 0 1\n"
            "usemtl tag\n"
            "f 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n"
        ).encode(),
    )
    return obj
