"""Rotations and rigid transforms in SimTwo's conventions (right-handed, z up, radians)."""

from __future__ import annotations

import math

import numpy as np

from scenes.model import Pose3D, Quat, Vec3


def rot_x(a: float) -> np.ndarray:
    """Rotation by `a` radians about the x axis (maps body vectors to the parent frame)."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    """Rotation by `a` radians about the y axis."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    """Rotation by `a` radians about the z axis."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_xyz(rx: float, ry: float, rz: float) -> np.ndarray:
    """SimTwo's ``rot_deg`` rotation (already in radians): R = Rz(rz)·Ry(ry)·Rx(rx).

    Extrinsic x, then y, then z: the same as PyBullet's ``getQuaternionFromEuler``.
    """
    return rot_z(rz) @ rot_y(ry) @ rot_x(rx)


def rot_ray(rx: float, ry: float, rz: float) -> np.ndarray:
    """SimTwo's rotation of a ray sensor's ``rot_deg`` (radians): Rx·Ry·Rz·Ry(90°).

    It maps ODE's ray axis (local +z) so that with all angles 0 the ray points along the
    body's +x; note the order differs from solids' (spec §2.6).
    """
    return rot_x(rx) @ rot_y(ry) @ rot_z(rz) @ rot_y(math.pi / 2)


def quat_from_matrix(m: np.ndarray) -> Quat:
    """Unit quaternion (x, y, z, w) of a rotation matrix, with w >= 0."""
    m = np.asarray(m, dtype=float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        w, x, y, z = (
            0.25 * s,
            (m[2, 1] - m[1, 2]) / s,
            (m[0, 2] - m[2, 0]) / s,
            (m[1, 0] - m[0, 1]) / s,
        )
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        w, x, y, z = (
            (m[2, 1] - m[1, 2]) / s,
            0.25 * s,
            (m[0, 1] + m[1, 0]) / s,
            (m[0, 2] + m[2, 0]) / s,
        )
    elif m[1, 1] > m[2, 2]:
        s = math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        w, x, y, z = (
            (m[0, 2] - m[2, 0]) / s,
            (m[0, 1] + m[1, 0]) / s,
            0.25 * s,
            (m[1, 2] + m[2, 1]) / s,
        )
    else:
        s = math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        w, x, y, z = (
            (m[1, 0] - m[0, 1]) / s,
            (m[0, 2] + m[2, 0]) / s,
            (m[1, 2] + m[2, 1]) / s,
            0.25 * s,
        )
    q = np.array([x, y, z, w])
    q /= np.linalg.norm(q)
    if q[3] < 0:
        q = -q
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


def matrix_from_quat(q: Quat) -> np.ndarray:
    """Rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def pose_from(rotation: np.ndarray, position: np.ndarray | Vec3) -> Pose3D:
    """A `Pose3D` from a rotation matrix and a position (m)."""
    p = np.asarray(position, dtype=float)
    return Pose3D(
        position=(float(p[0]), float(p[1]), float(p[2])), quaternion=quat_from_matrix(rotation)
    )


def rotation(pose: Pose3D) -> np.ndarray:
    """Rotation matrix of a pose (frame axes as columns, in the parent frame)."""
    return matrix_from_quat(pose.quaternion)


def compose(parent: Pose3D, child: Pose3D) -> Pose3D:
    """Pose of `child` (given in `parent`'s frame) in the frame `parent` is given in."""
    r = rotation(parent)
    return pose_from(r @ rotation(child), r @ np.asarray(child.position) + parent.position)


def inverse(pose: Pose3D) -> Pose3D:
    """The frame `pose` is given in, expressed in `pose`'s frame: compose(pose, inverse(pose))
    is the identity."""
    r = rotation(pose).T
    return pose_from(r, -r @ np.asarray(pose.position))


def frame_along(axis: np.ndarray) -> np.ndarray:
    """A rotation whose local z axis is `axis` (a unit vector); its x and y are arbitrary."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, axis)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(axis, x), axis])


def transform_point(pose: Pose3D, point: Vec3 | np.ndarray) -> np.ndarray:
    """A point given in `pose`'s frame, expressed in the frame `pose` is given in."""
    return rotation(pose) @ np.asarray(point, dtype=float) + np.asarray(pose.position)


def yaw(r: np.ndarray) -> float:
    """Heading (rad, CCW from the parent's +x) of a rotation's local +x axis."""
    return math.atan2(r[1, 0], r[0, 0])


def heading(pose: Pose3D) -> float:
    """Heading (rad, CCW from world +x) of the local +x axis, as SimTwo's GetRobotTheta."""
    return yaw(rotation(pose))


def wrap_angle(a: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    w = math.remainder(a, math.tau)
    return math.pi if w == -math.pi else w


def wrap_angles(a: np.ndarray) -> np.ndarray:
    """Angles (rad, any shape) wrapped to (-pi, pi], as wrap_angle; NaN stays NaN."""
    w = np.remainder(np.asarray(a, dtype=float) + math.pi, math.tau) - math.pi
    return np.where(w == -math.pi, math.pi, w)


def simtwo_fmod(x: float, d: float) -> float:
    """SimTwo's ``Utils.FMod``: Frac(x / d)·d, the remainder with the sign of x (computed as
    SimTwo computes it, so that the Pascal host's Utils and this agree to the bit)."""
    q = x / d
    return (q - math.trunc(q)) * d


def normalize_angle(a: float) -> float:
    """`a` (rad) wrapped to [−π, π), as SimTwo's ``Utils.NormalizeAngle``: +π and −π both
    give −π."""
    w = simtwo_fmod(a + math.pi, math.tau)
    return w + math.pi if w < 0 else w - math.pi


def diff_angle(a1: float, a2: float) -> float:
    """a1 − a2 (rad) wrapped to [−π, π], as SimTwo's ``Utils.DiffAngle``: the remainder of
    the difference keeps its sign and is moved by 2π only when beyond π, so both ends stay
    (DiffAngle(π, 0) = π, DiffAngle(0, π) = −π). SimTwo's pidposition controller takes its
    shortest-angle error this way."""
    d = a1 - a2
    if d < 0:
        d = -simtwo_fmod(-d, math.tau)
        return d + math.tau if d < -math.pi else d
    d = simtwo_fmod(d, math.tau)
    return d - math.tau if d > math.pi else d
