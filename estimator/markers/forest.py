"""The random forest on marker features (the paper's reference [2]).

Each image becomes one row per marker of the scene: the marker's translation (m) and rotation
(Rodrigues vector, rad) in OpenCV's camera frame from SOLVEPNP_IPPE_SQUARE, and a detected
flag (zeros when not seen), flattened: the paper's 49 × 7 matrix. A scikit-learn random forest
maps it to (x, y, cos θ, sin θ); θ is decoded with atan2.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from estimator.markers.pnp import Sighting, marker_in_camera

if TYPE_CHECKING:
    from sklearn.ensemble import RandomForestRegressor

COLUMNS = 7  # tx, ty, tz, rx, ry, rz, detected


def marker_features(
    sightings: list[Sighting], ids: list[int], sizes: dict[int, float], k: np.ndarray
) -> np.ndarray:
    """The flattened len(ids) × 7 feature row of one image (float32)."""
    import cv2

    row = np.zeros((len(ids), COLUMNS), dtype=np.float32)
    index = {marker_id: i for i, marker_id in enumerate(ids)}
    for s in sightings:
        i = index.get(s.id)
        if i is None:
            continue
        solutions = marker_in_camera(s, sizes[s.id], k)
        if not solutions:
            continue
        m = solutions[0][0]  # the smaller reprojection error, as a marker tracker reports it
        row[i, :3] = m[:3, 3]
        row[i, 3:6] = cv2.Rodrigues(m[:3, :3])[0].ravel()
        row[i, 6] = 1.0
    return row.ravel()


def fit_forest(
    features: np.ndarray, poses: np.ndarray, seed: int = 0, trees: int = 100
) -> RandomForestRegressor:
    """A RandomForestRegressor from feature rows (N, F) to poses (N, 3: x m, y m, θ rad)."""
    from sklearn.ensemble import RandomForestRegressor

    targets = np.c_[poses[:, :2], np.cos(poses[:, 2]), np.sin(poses[:, 2])]
    forest = RandomForestRegressor(n_estimators=trees, random_state=seed, n_jobs=-1)
    return forest.fit(features, targets)


def forest_poses(forest: RandomForestRegressor, features: np.ndarray) -> np.ndarray:
    """Poses (N, 3: x m, y m, θ rad) the forest predicts for feature rows (N, F)."""
    out = forest.predict(np.atleast_2d(features))
    theta = np.arctan2(out[:, 3], out[:, 2])
    return np.c_[out[:, :2], np.where(theta == -math.pi, math.pi, theta)]
