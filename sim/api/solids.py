"""Moving one solid of a robot, or a free body, on the PyBullet bodies as SimTwo's
``dBodySet*`` calls move one ODE body.

A robot's solid is either the base of its multibody or a link of it. A base moves the whole
multibody rigidly (the links keep their joint angles). A link can only move along its own
joint: its joint coordinate is set to what brings it nearest the asked pose or velocity (a
slider's along its axis, a hinge's about it), so the joints always hold. ODE moves the one
body and lets the joints pull the others after it; the two agree whenever the asked state
is one the joints allow (CartPole's reset puts every solid back where it started). Units: m,
rad, m/s, rad/s, N; world frame.
"""

from __future__ import annotations

import numpy as np

from scenes import Pose3D, World
from scenes._pybullet import pb
from scenes.transforms import compose, inverse, pose_from, quat_from_matrix, rotation
from sim.physics import com_position, com_velocity

_EPS = 1e-12


def set_base_pose(client: int, body: int, pose: Pose3D) -> None:
    """Put a base's centre-of-mass frame at `pose`, keeping its velocities (PyBullet's reset
    zeroes them; ODE's dBodySetPosition and dBodySetRotation do not)."""
    lin, ang = pb.getBaseVelocity(body, physicsClientId=client)
    pb.resetBasePositionAndOrientation(body, pose.position, pose.quaternion,
                                       physicsClientId=client)  # fmt: skip
    pb.resetBaseVelocity(body, lin, ang, physicsClientId=client)


def base_pose(client: int, body: int) -> Pose3D:
    """A base's centre-of-mass frame in the world (ODE's body frame)."""
    pos, orn = pb.getBasePositionAndOrientation(body, physicsClientId=client)
    return Pose3D(position=tuple(pos), quaternion=tuple(orn))


def set_solid_pose(
    world: World,
    robot: int,
    solid: str,
    position: np.ndarray | None = None,
    turn: np.ndarray | None = None,
) -> None:
    """Move robot `robot`'s solid `solid` to `position` (m) and/or rotation matrix `turn`
    (body to world), as the joints allow (module docstring); velocities are kept."""
    c = world.client
    body, link = world.solid_link(robot, solid)
    now = world.solid_pose(robot, solid)
    target = pose_from(rotation(now) if turn is None else np.asarray(turn, float),
                       now.position if position is None else position)  # fmt: skip
    if link == -1:
        # The base moves by the transform that takes the solid from `now` to `target`.
        moved = compose(compose(target, inverse(now)), base_pose(c, body))
        set_base_pose(c, body, moved)
        return
    kind, axis, frame = _joint(c, body, link)
    q, dq = pb.getJointState(body, link, physicsClientId=c)[:2]
    offset = compose(inverse(frame), now)  # the solid in its link frame
    a = rotation(frame) @ axis  # the joint axis, world frame
    step = 0.0
    if kind == pb.JOINT_PRISMATIC and position is not None:
        origin = np.asarray(target.position) - rotation(frame) @ np.asarray(offset.position)
        step = float(np.dot(origin - np.asarray(frame.position), a))
    elif kind == pb.JOINT_REVOLUTE and turn is not None:
        rel = rotation(frame).T @ rotation(target) @ rotation(offset).T
        x, y, z, w = quat_from_matrix(rel)
        step = 2.0 * float(np.arctan2(np.dot((x, y, z), axis), w))  # the twist about the axis
    elif kind == pb.JOINT_REVOLUTE and position is not None:
        pivot = np.asarray(frame.position)
        step = _turn_about(a, np.asarray(now.position) - pivot, np.asarray(position) - pivot)
    pb.resetJointState(body, link, q + step, dq, physicsClientId=c)


def set_solid_velocity(
    world: World,
    robot: int,
    solid: str,
    linear: np.ndarray | None = None,
    angular: np.ndarray | None = None,
) -> None:
    """Give robot `robot`'s solid `solid` the centre-of-mass velocity `linear` (m/s) and/or
    angular velocity `angular` (rad/s), as the joints allow (module docstring)."""
    c = world.client
    body, link = world.solid_link(robot, solid)
    lin, ang = com_velocity(c, body, link)
    if link == -1:
        pb.resetBaseVelocity(body, lin if linear is None else linear,
                             ang if angular is None else angular, physicsClientId=c)  # fmt: skip
        return
    kind, axis, frame = _joint(c, body, link)
    q, dq = pb.getJointState(body, link, physicsClientId=c)[:2]
    a = rotation(frame) @ axis
    step = 0.0
    if kind == pb.JOINT_PRISMATIC and linear is not None:
        step = float(np.dot(np.asarray(linear) - lin, a))
    elif kind == pb.JOINT_REVOLUTE and angular is not None:
        step = float(np.dot(np.asarray(angular) - ang, a))
    elif kind == pb.JOINT_REVOLUTE and linear is not None:
        # The centre of mass moves at a × r per unit joint speed: the best joint speed.
        lever = np.cross(a, com_position(c, body, link) - np.asarray(frame.position))
        norm = float(np.dot(lever, lever))
        step = float(np.dot(np.asarray(linear) - lin, lever)) / norm if norm > _EPS else 0.0
    pb.resetJointState(body, link, q, dq + step, physicsClientId=c)


def _joint(client: int, body: int, link: int) -> tuple[int, np.ndarray, Pose3D]:
    """(PyBullet joint type, joint axis in the link frame, link frame in the world)."""
    info = pb.getJointInfo(body, link, physicsClientId=client)
    state = pb.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=client)
    frame = Pose3D(position=tuple(state[4]), quaternion=tuple(state[5]))
    return info[2], np.asarray(info[13], float), frame


def _turn_about(axis: np.ndarray, start: np.ndarray, end: np.ndarray) -> float:
    """The angle (rad) about unit `axis` that turns `start` nearest `end` (0 when either
    lies on the axis)."""
    u = start - axis * np.dot(start, axis)
    v = end - axis * np.dot(end, axis)
    if np.dot(u, u) < _EPS or np.dot(v, v) < _EPS:
        return 0.0
    return float(np.arctan2(np.dot(axis, np.cross(u, v)), np.dot(u, v)))
