"""The scene's robots under physics: PyBullet dynamics with SimTwo's motor model per axis.

`Physics` takes a `scenes.World` (which already holds every robot as PyBullet multibodies
with SimTwo's masses and joint conventions) and adds what SimTwo's ODE world has: gravity,
1 ms steps (the scene's ``physics_dt``), contact friction from the ``<surface>`` tags (0.95
where none is given, spec §2.11), Coulomb joint friction as a velocity-0 joint motor of at
most ``fc`` N·m, and each axis driven by `sim.motor.motor_torque` every step.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import pybullet as pb

from scenes import Pose2D, World
from scenes.model import Drive
from scenes.transforms import heading, wrap_angle
from sim.motor import AxisState, motor_torque, update_odometry

DEFAULT_MU = 0.95  # SimTwo's contact friction where no geom has a <surface>
GRAVITY = -9.81  # m/s², z


@dataclass(frozen=True)
class Axis:
    """One driven joint: SimTwo's axis index `index` of robot `robot`, its PyBullet body and
    link, and its drive parameters."""

    robot: int
    index: int
    name: str
    body: int
    link: int
    drive: Drive


class Physics:
    """Dynamics of the world's robots; `step()` advances one physics step.

    Axis references (`AxisState.volts_ref`, `torque_ref`) are set by the caller, as a SimTwo
    script sets them; SimTwo's reset to 0 before each script call is the caller's too.
    """

    def __init__(self, world: World) -> None:
        self.world = world
        self.client = world.client
        self.dt = world.scene.environment.physics_dt
        self.time = 0.0  # s of simulated time
        # Called before each step (forces that PyBullet clears after every step: solenoids,
        # SetSolidForce) and after it (sensor measurements).
        self.before_step: list[Callable[[], None]] = []
        self.after_step: list[Callable[[], None]] = []
        pb.setGravity(0, 0, GRAVITY, physicsClientId=self.client)
        pb.setPhysicsEngineParameter(fixedTimeStep=self.dt, numSolverIterations=30,
                                     physicsClientId=self.client)  # fmt: skip
        self.axes: list[list[Axis]] = []
        self.states: list[list[AxisState]] = []
        for r, robot in enumerate(world.scene.robots):
            joints = {j.name: j for j in robot.joints}
            axes = []
            for index, (name, part) in enumerate(robot.axes):
                joint = joints[name]
                if part != 0 or joint.type not in ("Hinge", "Slider"):
                    continue  # Universal second axes and ball joints are not driven here
                body, link = world.joint_link(r, name)
                axes.append(Axis(r, index, name, body, link, joint.drive))
            self.axes.append(axes)
            self.states.append([AxisState() for _ in axes])
        self._set_friction()
        for axes in self.axes:
            for axis in axes:
                pb.setJointMotorControl2(axis.body, axis.link, pb.VELOCITY_CONTROL,
                                         targetVelocity=0.0, force=axis.drive.friction_fc,
                                         physicsClientId=self.client)  # fmt: skip
        self.update_odometry()

    def _set_friction(self) -> None:
        # PyBullet multiplies the two frictions of a contact: the static world gets 1 and
        # each robot link its own mu, so a wheel on the field has 0.95 and the slide pad 0.1.
        for body in self.world.static_bodies():
            for link in range(-1, pb.getNumJoints(body, physicsClientId=self.client)):
                pb.changeDynamics(body, link, lateralFriction=1.0, physicsClientId=self.client)
        for r, robot in enumerate(self.world.scene.robots):
            for solid in robot.solids:
                mus = [s.surface.mu for s in robot.shells if s.body == solid.name]
                mus = [m for m in (solid.surface.mu, *mus) if m >= 0]
                body, link = self.world.solid_link(r, solid.name)
                pb.changeDynamics(body, link, lateralFriction=min(mus) if mus else DEFAULT_MU,
                                  physicsClientId=self.client)  # fmt: skip

    def axis(self, robot: int, index: int) -> tuple[Axis, AxisState]:
        """Axis `index` (SimTwo's numbering) of robot `robot` and its state."""
        for axis, state in zip(self.axes[robot], self.states[robot], strict=True):
            if axis.index == index:
                return axis, state
        raise IndexError(f"robot {robot} has no driven axis {index}")

    def joint(self, axis: Axis) -> tuple[float, float]:
        """(angle rad, speed rad/s) of an axis now."""
        pos, vel, *_ = pb.getJointState(axis.body, axis.link, physicsClientId=self.client)
        return pos, vel

    def step(self) -> None:
        """One physics step of dt seconds: motor torques from the references, then PyBullet."""
        for axes, states in zip(self.axes, self.states, strict=True):
            for axis, state in zip(axes, states, strict=True):
                angle, omega = self.joint(axis)
                torque = motor_torque(axis.drive, state, omega, angle, self.dt)
                pb.setJointMotorControl2(axis.body, axis.link, pb.TORQUE_CONTROL, force=torque,
                                         physicsClientId=self.client)  # fmt: skip
        for hook in self.before_step:
            hook()
        pb.stepSimulation(physicsClientId=self.client)
        self.time += self.dt
        for hook in self.after_step:
            hook()

    def update_odometry(self) -> None:
        """Encoder counts of every axis since the last call (SimTwo does this before each
        script call)."""
        for axes, states in zip(self.axes, self.states, strict=True):
            for axis, state in zip(axes, states, strict=True):
                update_odometry(axis.drive, state, self.joint(axis)[0])

    def reset_references(self) -> None:
        """Voltage and torque references to 0, as SimTwo does before each script call."""
        for states in self.states:
            for state in states:
                state.volts_ref = 0.0
                state.torque_ref = 0.0

    def robot_pose(self, robot: int) -> Pose2D:
        """GetRobotPos2D: the main body's position (m) and heading (rad), world frame."""
        solid = self.world.scene.robots[robot].main_body.name
        pose = self.world.solid_pose(robot, solid)
        return Pose2D(pose.position[0], pose.position[1], wrap_angle(heading(pose)))

    def robot_velocity(self, robot: int) -> Pose2D:
        """GetRobotVel2D: the main body's (vx, vy) m/s and yaw rate rad/s, world frame."""
        body, link = self.world.solid_link(robot, self.world.scene.robots[robot].main_body.name)
        if link == -1:
            lin, ang = pb.getBaseVelocity(body, physicsClientId=self.client)
        else:
            state = pb.getLinkState(body, link, computeLinkVelocity=True,
                                    physicsClientId=self.client)  # fmt: skip
            lin, ang = state[6], state[7]
        return Pose2D(lin[0], lin[1], ang[2])
