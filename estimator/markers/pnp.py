"""Robot poses from ArUco markers by geometry: detection, per-marker PnP, fusion.

Frames: the world is SimTwo's (z up, m). The camera frame is the scene's (optical axis local
+z, image up local +y, `scenes.camera`); OpenCV's (x right, y down, z forward) is that frame
turned 180° about its optical axis. `Mount` is the camera frame in the frame of the robot's
`Pose2D` (the main body's floor position and heading), so a camera pose in the world gives the
robot pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from scenes import Pose2D
from scenes.markers import precise_aruco_detector
from scenes.transforms import matrix_from_quat, wrap_angle

# OpenCV's camera axes in the scene's camera frame (and back: it is its own inverse).
_CV = np.diag([-1.0, -1.0, 1.0])
# A camera pose whose robot stands further than this off the floor, or tilts more, is the
# wrong one of a marker's two PnP solutions (or a bad detection).
MAX_RISE_M = 0.05
MAX_TILT_DEG = 15.0


@dataclass(frozen=True)
class Sighting:
    """One decoded marker in an image: its ID and its 4 corners (px, ArUco order, OpenCV
    pixel convention: the centre of the top-left pixel is (0, 0))."""

    id: int
    corners: np.ndarray  # (4, 2)

    @property
    def area_px(self) -> float:
        """Apparent area (px²), a proxy for how well the marker pins the pose."""
        return float(abs(cv2.contourArea(self.corners.astype(np.float32))))


@dataclass(frozen=True)
class Mount:
    """The camera in the robot's floor frame: rotation (3×3, camera axes as columns) and
    position (m); see the module's docstring."""

    rotation: np.ndarray
    position: np.ndarray

    def matrix(self) -> np.ndarray:
        return _rigid(self.rotation, self.position)

    def to_dict(self) -> dict:
        return {"rotation": self.rotation.tolist(), "position": self.position.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> Mount:
        r, p = np.asarray(d["rotation"], dtype=float), np.asarray(d["position"], dtype=float)
        if r.shape != (3, 3) or p.shape != (3,):
            raise ValueError(f"mount: expected a 3×3 rotation and a 3-vector, got {r.shape} "
                             f"and {p.shape}")  # fmt: skip
        return cls(r, p)


def mount_in_robot(scene, attitude: str = "rest") -> Mount:
    """The scene's camera mounting, as its robot stands with `attitude` (`scenes.World`)."""
    from scenes.world import World

    with World(scene, width=64, height=48, attitude=attitude) as world:
        world.set_robot_pose(world.camera_robot, Pose2D(0.0, 0.0, 0.0))
        cam = world.camera_pose()
    return Mount(matrix_from_quat(cam.quaternion), np.asarray(cam.position, dtype=float))


def detect(rgb: np.ndarray, detector: cv2.aruco.ArucoDetector | None = None) -> list[Sighting]:
    """The markers decoded in an RGB uint8 image, with sub-pixel corners."""
    gray = cv2.cvtColor(np.asarray(rgb), cv2.COLOR_RGB2GRAY)
    corners, ids, _ = (detector or precise_aruco_detector()).detectMarkers(gray)
    if ids is None:
        return []
    return [Sighting(int(i), c.reshape(4, 2).astype(np.float64))
            for c, i in zip(corners, ids.ravel(), strict=True)]  # fmt: skip


def square(size: float) -> np.ndarray:
    """A marker's corners (4×3, m) in its own frame, in the order SOLVEPNP_IPPE_SQUARE wants."""
    h = size / 2
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


def marker_frame(corners: np.ndarray) -> tuple[np.ndarray, float]:
    """The 4×4 frame of a marker with these world corners (4×3, ArUco order), fitted in the
    least-squares sense (Kabsch), and its edge length (m)."""
    corners = np.asarray(corners, dtype=float)
    size = float(np.mean(np.linalg.norm(corners - np.roll(corners, -1, axis=0), axis=1)))
    local = square(size)
    cw, cl = corners.mean(axis=0), local.mean(axis=0)
    u, _, vt = np.linalg.svd((local - cl).T @ (corners - cw))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return _rigid(r, cw - r @ cl), size


def marker_in_camera(
    sighting: Sighting, size: float, k: np.ndarray
) -> list[tuple[np.ndarray, float]]:
    """Both IPPE_SQUARE solutions for one marker: (4×4 marker frame in OpenCV's camera frame,
    reprojection error px), best first."""
    ok, rvecs, tvecs, errs = cv2.solvePnPGeneric(
        square(size), sighting.corners, k, None, flags=cv2.SOLVEPNP_IPPE_SQUARE
    )
    if not ok:
        return []
    out = [(_rigid(cv2.Rodrigues(r)[0], t.ravel()), float(e))
           for r, t, e in zip(rvecs, tvecs, np.ravel(errs), strict=True)]  # fmt: skip
    return sorted(out, key=lambda s: s[1])


def camera_in_world(pose: Pose2D, mount: Mount) -> np.ndarray:
    """OpenCV's camera frame in the world (4×4) for a robot at `pose`: the inverse of
    `robot_pose`."""
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    robot = _rigid(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), (pose.x, pose.y, 0.0))
    cam = robot @ mount.matrix()
    cam[:3, :3] = cam[:3, :3] @ _CV
    return cam


def robot_pose(world_cv: np.ndarray, mount: Mount) -> tuple[Pose2D, float, float]:
    """The robot pose of a camera at `world_cv` (4×4, OpenCV's camera frame in the world), with
    how far its floor frame is off the floor (m) and tilted (degrees)."""
    cam = world_cv.copy()
    cam[:3, :3] = world_cv[:3, :3] @ _CV
    robot = cam @ np.linalg.inv(mount.matrix())
    r = robot[:3, :3]
    tilt = math.degrees(math.acos(float(np.clip(r[2, 2], -1.0, 1.0))))
    return (
        Pose2D(float(robot[0, 3]), float(robot[1, 3]), math.atan2(r[1, 0], r[0, 0])),
        abs(float(robot[2, 3])),
        tilt,
    )


def locate(
    sightings: list[Sighting],
    corners: dict[int, np.ndarray],
    k: np.ndarray,
    mount: Mount,
    fusion: str = "joint",
) -> Pose2D | None:
    """The robot pose from the markers seen, against a map of their world corners (id → 4×3,
    m); None when no mapped marker gives a plausible pose.

    Each marker is solved alone with SOLVEPNP_IPPE_SQUARE; of its two solutions the one whose
    robot stands on the floor is kept. fusion ``mean``: those poses averaged, weighted by the
    markers' apparent areas (θ on the circle); ``joint``: one PnP over every corner of those
    markers, refined from the best single-marker solution.
    """
    if fusion not in FUSIONS:
        raise ValueError(f"fusion {fusion!r}: expected one of {', '.join(FUSIONS)}")
    found = []  # (sighting, world_cv, pose, weight)
    for s in sightings:
        if s.id not in corners:
            continue
        frame, size = marker_frame(corners[s.id])
        best = None
        for cv_marker, _err in marker_in_camera(s, size, k):
            world_cv = frame @ np.linalg.inv(cv_marker)
            pose, rise, tilt = robot_pose(world_cv, mount)
            score = rise / MAX_RISE_M + tilt / MAX_TILT_DEG
            if rise <= MAX_RISE_M and tilt <= MAX_TILT_DEG and (best is None or score < best[0]):
                best = (score, world_cv, pose)
        if best is not None:
            found.append((s, best[1], best[2], s.area_px))
    if not found:
        return None
    if fusion == "mean" or len(found) == 1:
        w = np.array([f[3] for f in found])
        xy = np.array([(f[2].x, f[2].y) for f in found])
        th = np.array([f[2].theta for f in found])
        x, y = (w[:, None] * xy).sum(axis=0) / w.sum()
        theta = math.atan2(float((w * np.sin(th)).sum()), float((w * np.cos(th)).sum()))
        return Pose2D(float(x), float(y), wrap_angle(theta))
    world = np.concatenate([np.asarray(corners[f[0].id], dtype=float) for f in found])
    image = np.concatenate([f[0].corners for f in found])
    start = np.linalg.inv(max(found, key=lambda f: f[3])[1])  # world in OpenCV's camera frame
    rvec, tvec = cv2.Rodrigues(start[:3, :3])[0], start[:3, 3].copy()
    ok, rvec, tvec = cv2.solvePnP(world, image, k, None, rvec, tvec, useExtrinsicGuess=True,
                                  flags=cv2.SOLVEPNP_ITERATIVE)  # fmt: skip
    if not ok:
        return None
    cv_world = _rigid(cv2.Rodrigues(rvec)[0], tvec.ravel())
    pose, rise, tilt = robot_pose(np.linalg.inv(cv_world), mount)
    if rise > MAX_RISE_M or tilt > MAX_TILT_DEG:
        return None
    return Pose2D(pose.x, pose.y, wrap_angle(pose.theta))


FUSIONS = ("joint", "mean")


def _rigid(r: np.ndarray, t: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = r, np.ravel(t)
    return m
