"""Robots, solids and shells (SimTwo's ``GetRobot*``, ``GetSolid*``, ``GetShell*`` groups),
on the PyBullet bodies of the world. Metres, radians, kilograms, world frame."""

from __future__ import annotations

from scenes.placement import set_robot_pos
from sim.api.base import APIBase
from sim.api.records import TState2D


class BodiesAPI(APIBase):
    """Robot poses and velocities; solids and shells by index."""

    def GetRobotIndex(self, ID: str) -> int:
        """Index of the robot called `ID` (case-insensitive), −1 if none."""
        for i, robot in enumerate(self.scene.robots):
            if robot.name.lower() == ID.lower():
                return i
        return -1

    def GetRobotPos2D(self, R: int) -> TState2D:
        """Main body position (m) and heading (rad), world frame."""
        p = self.physics.robot_pose(self._robot("GetRobotPos2D", R))
        return TState2D(p.x, p.y, p.theta)

    def GetRobotX(self, R: int) -> float:
        """Main body x, m, world frame."""
        return self.physics.robot_pose(self._robot("GetRobotX", R)).x

    def GetRobotY(self, R: int) -> float:
        """Main body y, m, world frame."""
        return self.physics.robot_pose(self._robot("GetRobotY", R)).y

    def GetRobotTheta(self, R: int) -> float:
        """Main body heading, rad, world frame, counter-clockwise from +x."""
        return self.physics.robot_pose(self._robot("GetRobotTheta", R)).theta

    def GetRobotVel2D(self, R: int) -> TState2D:
        """(vx, vy) m/s and yaw rate rad/s of the main body, world frame."""
        v = self.physics.robot_velocity(self._robot("GetRobotVel2D", R))
        return TState2D(v.x, v.y, v.theta)

    def SetRobotPos(self, R: int, x: float, y: float, z: float, teta: float) -> None:
        """Move robot R as SimTwo does: main body to P0 + (x, y, z), turned by teta rad."""
        robot = self.scene.robots[self._robot("SetRobotPos", R)]
        self.world.place_solids(R, set_robot_pos(robot, x, y, z, teta))
