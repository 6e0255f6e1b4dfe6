"""What an estimator answers for one image, and what every estimator offers its callers (no
heavy imports: the sim and clients use it)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from scenes import Pose2D


@dataclass(frozen=True)
class Estimate:
    """A pose estimate in SimTwo's world frame: x, y in m, theta in rad in (−π, π].

    markers: ArUco markers decoded in the image; ambiguous: none was, so the estimate is
    untrustworthy (the paper removes such images from its data; a filter should fall back on
    odometry).
    """

    x: float
    y: float
    theta: float
    markers: int
    ambiguous: bool

    @property
    def pose(self) -> Pose2D:
        return Pose2D(self.x, self.y, self.theta)


class Estimator(Protocol):
    """A pose estimator as the bridge, the sim and the evaluation use it: the CNN's
    (`estimator.model.inference.PoseEstimator`), a marker baseline
    (`estimator.markers.baselines.MarkerBaseline`) or the CNN fused with the markers
    (`estimator.markers.fusion.FusedEstimator`).

    Images are RGB uint8 (H, W, 3), row 0 at the top (`as_rgb`). Renders made for the
    estimator match its training renders: `input_size` (W, H) px, the robot standing as
    `attitude`, `supersample` samples per pixel along each axis (`scenes.World`). `info` is
    what its directory records (model.json or baseline.json's ``info``; ``metrics`` holds its
    test errors).
    """

    info: dict[str, Any]
    input_size: tuple[int, int]
    attitude: str
    supersample: int

    def predict(self, rgb: np.ndarray) -> Estimate:
        """The pose of the robot that saw `rgb`, with the markers it shows."""
        ...

    def predict_batch(self, images: Sequence[np.ndarray] | np.ndarray) -> np.ndarray:
        """Poses (N, 3) of (x m, y m, theta rad) for N images; NaN rows where none."""
        ...


def as_rgb(image: np.ndarray) -> np.ndarray:
    """`image` as an array; ValueError unless it is RGB uint8 (H, W, 3)."""
    rgb = np.asarray(image)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"expected an RGB uint8 image (H, W, 3), got {rgb.dtype} {rgb.shape}")
    return rgb
