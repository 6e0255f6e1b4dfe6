"""A CNN's pose estimate with its position taken from the markers where they agree with it.

The CNN answers every image, to 6.3 / 5.7 mm on the whole field whatever the markers in
view; the analytic marker method (`baselines.analytic`) locates to about 4 mm, but only
where a marker decodes, and a misread or grazing marker can put it far off. So where the
markers' pose lies within a gate of the CNN's, in position and in heading, the estimate
takes the markers' x, y and keeps the CNN's heading, the better one; elsewhere it is the
CNN's own. docs/benchmarks.md ("The CNN's positions, replaced by the markers' where they
agree") chose the gate and measures the result: 4.35 / 3.87 mm and 0.82° off the grid.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from estimator.baselines import MarkerBaseline, analytic
from estimator.estimate import Estimate
from estimator.inference import PoseEstimator
from scenes import Scene
from scenes.transforms import wrap_angles

GATE_M = 0.05  # how far (m) the markers' position may lie from the CNN's to be taken
GATE_DEG = 5.0  # and how far their heading (°)


def fuse_poses(
    cnn: np.ndarray, markers: np.ndarray, gate_m: float = GATE_M, gate_deg: float = GATE_DEG
) -> tuple[np.ndarray, np.ndarray]:
    """Fused poses and which rows took the markers' position: `cnn` and `markers` are (N, 3)
    of (x m, y m, θ rad), a NaN row of `markers` where they gave no pose. A row takes the
    markers' x, y when they lie within `gate_m` of the CNN's and their heading within
    `gate_deg` of its (on the circle); θ is always the CNN's."""
    cnn, markers = np.atleast_2d(cnn).astype(float), np.atleast_2d(markers).astype(float)
    if cnn.shape != markers.shape or cnn.shape[1:] != (3,):
        raise ValueError(f"poses of shape (N, 3) expected, got {cnn.shape} and {markers.shape}")
    turn = np.degrees(np.abs(wrap_angles(markers[:, 2] - cnn[:, 2])))
    apart = np.hypot(markers[:, 0] - cnn[:, 0], markers[:, 1] - cnn[:, 1])
    with np.errstate(invalid="ignore"):  # NaN rows compare False: the CNN's pose stays
        taken = (apart <= gate_m) & (turn <= gate_deg)
    fused = cnn.copy()
    fused[taken, :2] = markers[taken, :2]
    return fused, taken


class FusedEstimator:
    """A `PoseEstimator` whose positions the analytic marker method corrects (`fuse_poses`).

    It answers like the CNN's estimator (`predict`, `predict_batch`, and its `info`,
    `input_size`, `attitude` and `supersample`), so the bridge and the sim take it in its
    place. The markers are decoded in the image as given, at its own size.
    """

    def __init__(
        self,
        cnn: PoseEstimator,
        markers: MarkerBaseline,
        gate_m: float = GATE_M,
        gate_deg: float = GATE_DEG,
    ) -> None:
        if markers.attitude != cnn.attitude:
            raise ValueError(f"the markers' camera stands as {markers.attitude!r}, the model's "
                             f"renders as {cnn.attitude!r}")  # fmt: skip
        self.cnn, self.markers = cnn, markers
        self.gate_m, self.gate_deg = gate_m, gate_deg
        self.info: dict[str, Any] = cnn.info
        self.input_size = cnn.input_size
        self.attitude = cnn.attitude
        self.supersample = cnn.supersample

    def _marker_pose(self, rgb: np.ndarray) -> tuple[np.ndarray, int]:
        """The markers' pose of the image (NaN where none) and how many markers it shows."""
        rgb = np.asarray(rgb)
        seen = self.markers.sightings(rgb)
        return self.markers.locate(seen, (rgb.shape[1], rgb.shape[0])), len({s.id for s in seen})

    def predict_batch(self, images: list[np.ndarray] | np.ndarray) -> np.ndarray:
        """Poses (N, 3) of (x m, y m, θ rad) for N RGB images."""
        cnn = self.cnn.predict_batch(images)
        seen = np.array([self._marker_pose(im)[0] for im in images])
        return fuse_poses(cnn, seen, self.gate_m, self.gate_deg)[0]

    def predict(self, rgb: np.ndarray) -> Estimate:
        """The CNN's estimate of the robot that saw `rgb`, its x, y the markers' where they
        agree. The markers are decoded once, for the pose and for the count; sub-pixel corner
        refinement does not change which decode, so the count and the ambiguity flag are the
        CNN estimator's."""
        pose, markers = self._marker_pose(rgb)
        fused, _ = fuse_poses(self.cnn.predict_batch([rgb]), pose[None], self.gate_m,
                              self.gate_deg)  # fmt: skip
        x, y, theta = fused[0]
        return Estimate(float(x), float(y), float(theta), markers, markers == 0)


def with_markers(estimator: Any, scene: Scene) -> FusedEstimator:
    """`estimator` (a CNN's, `PoseEstimator`) fused with `scene`'s analytic marker method,
    its camera standing as the model's training renders show it; ValueError for an
    estimator that is not a CNN's (a marker baseline has no CNN pose to correct)."""
    if not isinstance(estimator, PoseEstimator):
        raise ValueError(
            f"fusing with the markers needs a CNN model, not {type(estimator).__name__}"
        )
    return FusedEstimator(estimator, analytic(scene, estimator.attitude))
