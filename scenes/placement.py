"""Where a robot's solids go when SimTwo places it (spec §1.3, SetRobotPos)."""

from __future__ import annotations

from typing import Literal, get_args

import numpy as np

from scenes.model import CameraMount, Pose2D, Pose3D, Robot, Scene
from scenes.transforms import compose, heading, pose_from, rot_z, rotation, wrap_angle, yaw

# How a world holds a robot: as its scene file places it, or as it rests on the floor.
Attitude = Literal["placed", "rest"]
ATTITUDES: tuple[Attitude, ...] = get_args(Attitude)


def start_pose(robot: Robot) -> Pose2D:
    """The robot's pose at the scene's start, as GetRobotPos2D reports it."""
    body = robot.main_body.pose
    return Pose2D(body.position[0], body.position[1], wrap_angle(heading(body)))


def _file_frame(robot: Robot) -> list[tuple[np.ndarray, np.ndarray]]:
    """Each solid's (rotation, origin) in the robot file's frame, before placement."""
    back = rot_z(-robot.placement_yaw)
    p0, t = np.asarray(robot.origin), np.asarray(robot.placement)
    return [
        (back @ rotation(s.pose), back @ (np.asarray(s.pose.position) - p0 - t) + p0)
        for s in robot.solids
    ]


def set_robot_pos(robot: Robot, x: float, y: float, z: float, theta: float) -> list[Pose3D]:
    """World poses of every solid after SimTwo's ``SetRobotPos(R, x, y, z, theta)``.

    SimTwo rotates the robot by `theta` (rad) about its main body and moves the main body
    to P0 + (x, y, z), where P0 is the main body's zero position in the robot file
    (`Robot.origin`). Units: m and rad, world frame.
    """
    return _place(robot, _file_frame(robot), np.array([x, y, z]), theta)


def poses_at(robot: Robot, pose: Pose2D) -> list[Pose3D]:
    """World poses of every solid with the main body at `pose` (GetRobotPos2D = `pose`).

    The robot keeps the height it has in the scene; only x, y and the heading change.
    This is SetRobotPos with the offset P0 taken out, so labels and renders agree.
    """
    frames = _file_frame(robot)
    theta = pose.theta - yaw(frames[0][0])  # frames[0]: the main body
    p0 = robot.origin
    t = np.array([pose.x - p0[0], pose.y - p0[1], robot.placement[2]])
    return _place(robot, frames, t, theta)


def _place(
    robot: Robot, frames: list[tuple[np.ndarray, np.ndarray]], t: np.ndarray, theta: float
) -> list[Pose3D]:
    p0 = np.asarray(robot.origin)
    rz = rot_z(theta)
    return [pose_from(rz @ r, placed(p, p0, rz, t)) for r, p in frames]


def placed(point: np.ndarray, origin: np.ndarray, turn: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Where SimTwo's placement takes a point (spec §1.3): turned by rotation `turn` about
    the main body's zero position `origin`, then moved by `t` (m, world frame)."""
    return turn @ (point - origin) + origin + t


def camera_mount(scene: Scene) -> CameraMount:
    """The scene's robot camera; ValueError when the scene has none."""
    if scene.camera is None:
        raise ValueError(f"scene {scene.folder} has no <camera> shell")
    return scene.camera


def camera_start_pose(scene: Scene) -> Pose3D:
    """World pose of the robot camera at the scene's start (local +z forward, +y up)."""
    mount = camera_mount(scene)
    body = scene.robots[mount.robot].solid(mount.body)
    return compose(body.pose, mount.pose)
