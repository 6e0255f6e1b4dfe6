"""Learning where the markers are from images of known robot pose.

The analytic baseline needs every marker's exact corners; this learns them instead, from the
training images alone (whose robot poses are known, as the CNN's are): each corner is
triangulated by linear least squares over every sighting of its marker, sightings that do not
fit are dropped, and the corners are solved again. New images are then located by PnP against
the learned map (`pnp.locate`).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from estimator.markers.pnp import Mount, Sighting, camera_in_world, marker_frame, square
from scenes import Pose2D

MIN_SIGHTINGS = 3
# Corners further from the best-fitting square than this share of its edge (RMS) are not one
# marker: a decoding error that happened to repeat (a real marker fits within 4 %).
MAX_SQUARE_MISFIT = 0.06
# A sighting whose corners miss the first triangulation by more than this many times the
# median miss (and by at least 1 px) is a bad detection, left out of the second solve.
OUTLIER_FACTOR = 3.0


def learn_map(
    observations: Iterable[tuple[Pose2D, list[Sighting]]],
    k: np.ndarray,
    mount: Mount,
) -> tuple[dict[int, np.ndarray], dict[int, int]]:
    """Marker corners (id → 4×3, world m) triangulated from images with known robot poses,
    and how many sightings each rests on. Markers seen fewer than MIN_SIGHTINGS times are left
    out, and so are those whose corners do not form a square (MAX_SQUARE_MISFIT). `k` is the
    camera matrix of the images (OpenCV convention)."""
    views: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}
    for pose, sightings in observations:
        p = k @ np.linalg.inv(camera_in_world(pose, mount))[:3]  # world → pixels, 3×4
        for s in sightings:
            views.setdefault(s.id, []).append((p, s.corners))
    corners, counts = {}, {}
    for marker_id, seen in views.items():
        if len(seen) < MIN_SIGHTINGS:
            continue
        points = _triangulate(seen)
        miss = np.array([_reprojection(p, uv, points) for p, uv in seen])
        keep = miss <= max(1.0, OUTLIER_FACTOR * float(np.median(miss)))
        if keep.sum() >= MIN_SIGHTINGS and not keep.all():
            seen = [v for v, k_ in zip(seen, keep, strict=True) if k_]
            points = _triangulate(seen)
        if _square_misfit(points) > MAX_SQUARE_MISFIT:
            continue
        corners[marker_id], counts[marker_id] = points, len(seen)
    return dict(sorted(corners.items())), dict(sorted(counts.items()))


def _triangulate(seen: list[tuple[np.ndarray, np.ndarray]], rounds: int = 3) -> np.ndarray:
    """4×3 corners from every view: linear least squares (DLT), then re-solved with each
    view's equations divided by the point's depth in it, which turns the algebraic error into
    the pixel error (far views no longer weigh more)."""
    out = np.empty((4, 3))
    for c in range(4):
        a = np.array([[uv[c][0] * p[2] - p[0], uv[c][1] * p[2] - p[1]] for p, uv in seen])
        depth_rows = np.array([p[2] for p, _ in seen])  # (views, 4)
        weights = np.ones(len(seen))
        for _ in range(rounds):
            rows = (a * weights[:, None, None]).reshape(-1, 4)
            point = np.linalg.lstsq(rows[:, :3], -rows[:, 3], rcond=None)[0]
            depth = depth_rows @ np.append(point, 1.0)
            weights = 1.0 / np.maximum(np.abs(depth), 1e-3)
        out[c] = point
    return out


def _reprojection(p: np.ndarray, uv: np.ndarray, points: np.ndarray) -> float:
    """RMS pixel distance between the corners seen and `points` projected by `p`."""
    h = np.c_[points, np.ones(4)] @ p.T
    return float(np.sqrt(np.mean(np.sum((h[:, :2] / h[:, 2:] - uv) ** 2, axis=1))))


def _square_misfit(points: np.ndarray) -> float:
    """RMS distance of 4 corners from the square fitted to them, as a share of its edge."""
    frame, size = marker_frame(points)
    fitted = square(size) @ frame[:3, :3].T + frame[:3, 3]
    return float(np.sqrt(np.mean(np.sum((fitted - points) ** 2, axis=1)))) / size
