"""SimTwo's robot camera model (spec §3): pinhole, square pixels at 640×480."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

from scenes.model import Pose3D
from scenes.transforms import rotation

SIMTWO_WIDTH = 640
SIMTWO_HEIGHT = 480
SIMTWO_FRAME = (SIMTWO_WIDTH, SIMTWO_HEIGHT)  # width, height: every SimTwo camera frame
PX_PER_FOCAL_UNIT = 2 * 96 / 25.4  # GLScene at 96 DPI: pixel focal length per focal-length unit
# PyBullet's renderer of a world's images: TinyRenderer (CPU) or the EGL plugin (OpenGL).
Renderer = Literal["tiny", "egl"]
RENDERERS: tuple[Renderer, ...] = get_args(Renderer)


@dataclass(frozen=True, slots=True, kw_only=True)
class CameraModel:
    """The robot camera's intrinsics at an output size.

    SimTwo always renders 640×480 with focal length f = 7.5591·focal_length px. Other sizes
    show the same field of view, as if the 640×480 frame were resized: fx = f·width/640,
    fy = f·height/480. near and far clip distances are in metres.
    """

    focal_length: float
    width: int = SIMTWO_WIDTH
    height: int = SIMTWO_HEIGHT
    # SimTwo clips at 0.35 mm and 1e9 m; 2 cm keeps 1 mm marker plates in front of their
    # walls in 16-bit depth buffers (EGL) and hides nothing the field's cameras see.
    near: float = 0.02
    far: float = 50.0

    @property
    def focal_px(self) -> float:
        """Pixel focal length of SimTwo's 640×480 frame."""
        return PX_PER_FOCAL_UNIT * self.focal_length

    @property
    def fx(self) -> float:
        """Horizontal focal length (px) at this output size."""
        return self.focal_px * self.width / SIMTWO_WIDTH

    @property
    def fy(self) -> float:
        """Vertical focal length (px) at this output size."""
        return self.focal_px * self.height / SIMTWO_HEIGHT

    @property
    def fov_deg(self) -> tuple[float, float]:
        """Horizontal and vertical field of view, degrees."""
        f = self.focal_px
        return (
            math.degrees(2 * math.atan(SIMTWO_WIDTH / 2 / f)),
            math.degrees(2 * math.atan(SIMTWO_HEIGHT / 2 / f)),
        )

    def intrinsics(self) -> np.ndarray:
        """The 3×3 camera matrix K in OpenCV's convention (pixel centres at integers)."""
        return np.array(
            [
                [self.fx, 0.0, self.width / 2 - 0.5],
                [0.0, self.fy, self.height / 2 - 0.5],
                [0.0, 0.0, 1.0],
            ]
        )

    def resized(self, width: int, height: int) -> CameraModel:
        """The same camera rendering at another output size (same field of view)."""
        if width <= 0 or height <= 0:
            raise ValueError(f"image size must be positive, got {width}×{height}")
        return CameraModel(
            focal_length=self.focal_length, width=width, height=height, near=self.near, far=self.far
        )

    def projection_matrix(
        self,
        shift_px: tuple[float, float] = (0.0, 0.0),
        window: tuple[int, int, int, int] | None = None,
    ) -> list[float]:
        """OpenGL projection matrix (column-major, 16 floats) as PyBullet expects.

        shift_px moves the image content by (right, down) pixels, for rasterisers whose
        pixel centres are not at half-integers. window = (column, row, width, height) of a
        part of this camera's frame, in pixels: the matrix then renders just that part, at
        the same pixel positions as the whole frame would.
        """
        u0, v0, w, h = window or (0, 0, self.width, self.height)
        n, f = self.near, self.far
        # Frustum edges on the near plane (pixel edges at integers, continuous coordinates).
        left = (u0 - self.width / 2) / self.fx * n
        right = (u0 + w - self.width / 2) / self.fx * n
        top = (self.height / 2 - v0) / self.fy * n
        bottom = (self.height / 2 - v0 - h) / self.fy * n
        sx = (right + left) / (right - left) - 2 * shift_px[0] / w
        sy = (top + bottom) / (top - bottom) + 2 * shift_px[1] / h
        return [
            2 * n / (right - left), 0.0, 0.0, 0.0,
            0.0, 2 * n / (top - bottom), 0.0, 0.0,
            sx, sy, -(f + n) / (f - n), -1.0,
            0.0, 0.0, -2 * f * n / (f - n), 0.0,
        ]  # fmt: skip

    def project(self, camera: Pose3D, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (OpenCV convention) of world points seen from `camera`.

        camera: the camera frame in the world (optical axis local +z, image up local +y).
        Returns (N×2 pixels, N booleans: in front of the camera).
        """
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        r = rotation(camera)
        local = (pts - np.asarray(camera.position)) @ r  # camera-frame coordinates
        depth = local[:, 2]
        # Image right is local -x, image down is local -y (spec §3.2).
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.width / 2 - 0.5 + self.fx * (-local[:, 0]) / depth
            v = self.height / 2 - 0.5 + self.fy * (-local[:, 1]) / depth
        return np.stack([u, v], axis=1), depth > 0


def check_supersample(k: object) -> int:
    """`k` as render samples per pixel along each axis (`scenes.World`); ValueError unless
    a whole number ≥ 1."""
    if isinstance(k, bool) or not isinstance(k, int) or k < 1:
        raise ValueError(f"supersample must be a whole number ≥ 1, got {k!r}")
    return k


def view_matrix(camera: Pose3D) -> list[float]:
    """OpenGL view matrix (column-major) of a camera frame: looks along local +z, up +y."""
    r = rotation(camera)
    eye = np.asarray(camera.position)
    forward, up = r[:, 2], r[:, 1]
    right = np.cross(forward, up)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = right, up, -forward
    m[:3, 3] = -m[:3, :3] @ eye
    return [float(v) for v in m.T.ravel()]
