"""Finding the ArUco markers of a scene in its textures (DICT_5X5_1000).

A marker is wherever a textured cuboid face shows a decodable marker: the wall marker
plates and the markers printed in the field's floor texture alike. Each face is sampled
as it looks from outside with SimTwo's object-linear mapping, so the marker list follows
the scene's XML and textures rather than a hand-written table.
"""

from __future__ import annotations

import cv2
import numpy as np

from scenes.model import Marker, Obstacle
from scenes.textures import read_texture, sample_grid, texture_coords
from scenes.transforms import rotation

ARUCO_DICTIONARY = cv2.aruco.DICT_5X5_1000
_MARGIN_PX = 24
_PROBE_M = 0.002  # how far in front of a face to test whether something covers it


def aruco_detector() -> cv2.aruco.ArucoDetector:
    """The project's ArUco detector: DICT_5X5_1000, OpenCV's default parameters."""
    return cv2.aruco.ArucoDetector(
        cv2.aruco.getPredefinedDictionary(ARUCO_DICTIONARY), cv2.aruco.DetectorParameters()
    )


def decoded_ids(gray: np.ndarray, detector: cv2.aruco.ArucoDetector) -> list[int]:
    """Sorted IDs of the markers the detector decodes in a grey image."""
    _, ids, _ = detector.detectMarkers(gray)
    return [] if ids is None else sorted({int(i) for i in ids.ravel()})


def precise_aruco_detector() -> cv2.aruco.ArucoDetector:
    """The detector for marker geometry: DICT_5X5_1000 with sub-pixel corner refinement."""
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    return cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(ARUCO_DICTIONARY), params)


def find_markers(obstacles: tuple[Obstacle, ...] | list[Obstacle]) -> list[Marker]:
    """Every ArUco marker on a textured cuboid face of the static obstacles, sorted by ID.

    A marker decoded on a face that another obstacle covers (it faces into a wall) is
    reported on the opposite face, which is the one seen from the field and shows it
    mirrored (spec §6.4).
    """
    detector = precise_aruco_detector()
    found: list[Marker] = []
    for ob in obstacles:
        tex = ob.look.texture
        if ob.shape.kind != "cuboid" or tex is None or tex.path is None or tex.scale == 0:
            continue  # (scale 0 paints one texel all over: no marker)
        image = read_texture(tex.path)
        if image is None:  # the loader has warned about it already
            continue
        others = [o for o in obstacles if o is not ob]
        for side in (1, -1):
            for marker_id, corners in _face_markers(detector, image, tex.scale, ob, side):
                found.append(_marker(ob, side, marker_id, corners, others))
    return sorted(found, key=lambda m: m.id)


def _face_markers(
    detector: cv2.aruco.ArucoDetector, image: np.ndarray, scale: float, ob: Obstacle, side: int
) -> list[tuple[int, np.ndarray]]:
    """Markers on the +z (side 1) or -z (side -1) face: (id, 4×3 object-frame corners)."""
    sx, sy, sz = ob.shape.size
    h, w = image.shape[:2]
    res = 1.0 / (abs(scale) * max(h, w))  # metres per texel
    res = min(res, max(sx, sy) / 400)  # small textures: sample finer so corners are precise
    ncol, nrow = int(np.ceil(sy / res)), int(np.ceil(sx / res))
    cols = np.arange(ncol + 2 * _MARGIN_PX)
    rows = np.arange(nrow + 2 * _MARGIN_PX)
    # Seen from outside, the +z face has object +y to the right and +x down; the -z face
    # is its mirror image (object +y to the left).
    ys = side * (-sy / 2 + (cols - _MARGIN_PX + 0.5) * res)
    xs = -sx / 2 + (rows - _MARGIN_PX + 0.5) * res
    s, t = texture_coords(xs, ys, scale)  # t follows the rows (x), s the columns (y)
    face = cv2.cvtColor(sample_grid(image, s, t), cv2.COLOR_RGB2GRAY)
    face[np.abs(xs) > sx / 2, :] = 255
    face[:, np.abs(ys) > sy / 2] = 255
    corners, ids, _ = detector.detectMarkers(face)
    out = []
    for c, marker_id in zip(corners or (), [] if ids is None else ids.ravel(), strict=True):
        px = c.reshape(4, 2).astype(np.float64)
        y = side * (-sy / 2 + (px[:, 0] - _MARGIN_PX + 0.5) * res)
        x = -sx / 2 + (px[:, 1] - _MARGIN_PX + 0.5) * res
        z = np.full(4, side * sz / 2)
        out.append((int(marker_id), np.stack([x, y, z], axis=1)))
    return out


def _covered(point: np.ndarray, obstacles: list[Obstacle]) -> bool:
    for ob in obstacles:
        local = rotation(ob.pose).T @ (point - np.asarray(ob.pose.position))
        half = np.asarray(ob.shape.size) / 2
        if ob.shape.kind == "cuboid":
            hit = bool(np.all(np.abs(local) <= half))
        elif ob.shape.kind == "cylinder":
            hit = bool(np.hypot(local[0], local[1]) <= half[0] and abs(local[2]) <= half[2])
        else:
            hit = bool(np.linalg.norm(local) <= half[0])
        if hit:
            return True
    return False


def _marker(
    ob: Obstacle, side: int, marker_id: int, corners: np.ndarray, others: list[Obstacle]
) -> Marker:
    r = rotation(ob.pose)
    p = np.asarray(ob.pose.position)
    normal = r @ np.array([0.0, 0.0, float(side)])
    world = corners @ r.T + p
    center = world.mean(axis=0)
    mirrored = False
    if _covered(center + _PROBE_M * normal, others):
        # The decoding face faces into something: the field sees the other face, mirrored.
        flipped = corners * np.array([1.0, 1.0, -1.0])
        other = flipped @ r.T + p
        if not _covered(other.mean(axis=0) - _PROBE_M * normal, others):
            world, normal, mirrored = other, -normal, True
            center = world.mean(axis=0)
    size = float(np.mean(np.linalg.norm(world - np.roll(world, -1, axis=0), axis=1)))
    return Marker(
        id=marker_id,
        corners=tuple(tuple(float(v) for v in c) for c in world),
        center=tuple(float(v) for v in center),
        normal=tuple(float(v) for v in normal),
        size=size,
        mirrored=mirrored,
        obstacle=ob.name,
        source=ob.source,
    )
