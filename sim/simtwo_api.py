"""SimTwo's script functions in Python, with SimTwo's names and meanings (spec §4.6).

A route written as a SimTwo ``control.pas`` ports line by line: ``GetRobotPos2D(0)`` becomes
``api.GetRobotPos2D(0)``, ``SetAxisVoltageRef(0, 1, u)`` becomes
``api.SetAxisVoltageRef(0, 1, u)``. Units are SimTwo's: metres, radians, volts, seconds,
encoder counts. Only what a route script uses is here; anything else is an AttributeError.
The methods keep SimTwo's CamelCase names and argument names on purpose.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

from scenes.placement import set_robot_pos
from scenes.transforms import wrap_angle
from sim.physics import Physics

log = logging.getLogger("simtwo.script")


@dataclass(frozen=True)
class TState2D:
    """SimTwo's TState2D: x, y in m, angle in rad."""

    x: float
    y: float
    angle: float


class SimTwoAPI:
    """The functions a SimTwo script calls, over a `Physics`.

    `period` is the script period (s). Messages of WriteLn go to the log and to `lines`.
    """

    def __init__(self, physics: Physics, period: float) -> None:
        self._physics = physics
        self._period = period
        self.lines: list[str] = []

    # --- robots ---------------------------------------------------------------------

    def GetRobotIndex(self, ID: str) -> int:
        """Index of the robot called `ID` (case-insensitive), −1 if none."""
        for i, robot in enumerate(self._physics.world.scene.robots):
            if robot.name.lower() == ID.lower():
                return i
        return -1

    def GetRobotPos2D(self, R: int) -> TState2D:
        """Main body position (m) and heading (rad), world frame."""
        p = self._physics.robot_pose(R)
        return TState2D(p.x, p.y, p.theta)

    def GetRobotX(self, R: int) -> float:
        """Main body x, m, world frame."""
        return self._physics.robot_pose(R).x

    def GetRobotY(self, R: int) -> float:
        """Main body y, m, world frame."""
        return self._physics.robot_pose(R).y

    def GetRobotTheta(self, R: int) -> float:
        """Main body heading, rad, world frame, counter-clockwise from +x."""
        return self._physics.robot_pose(R).theta

    def GetRobotVel2D(self, R: int) -> TState2D:
        """(vx, vy) m/s and yaw rate rad/s of the main body, world frame."""
        v = self._physics.robot_velocity(R)
        return TState2D(v.x, v.y, v.theta)

    def SetRobotPos(self, R: int, x: float, y: float, z: float, teta: float) -> None:
        """Move robot R as SimTwo does: main body to P0 + (x, y, z), turned by teta rad."""
        robot = self._physics.world.scene.robots[R]
        self._physics.world.place_solids(R, set_robot_pos(robot, x, y, z, teta))

    # --- axes -----------------------------------------------------------------------

    def GetAxisIndex(self, R: int, ID: str, i: int) -> int:
        """SimTwo's index of the axis of joint `ID` (its second axis for i = 1), −1 if none."""
        for index, (name, part) in enumerate(self._physics.world.scene.robots[R].axes):
            if name.lower() == ID.lower() and part == i:
                return index
        return -1

    def SetAxisVoltageRef(self, R: int, i: int, aVoltage: float) -> None:
        """Motor voltage (V) until the next script call; SimTwo resets it to 0 before each."""
        self._physics.axis(R, i)[1].volts_ref = float(aVoltage)

    def SetAxisTorqueRef(self, R: int, i: int, aTorque: float) -> None:
        """Torque (N·m) added to the motor's until the next script call."""
        self._physics.axis(R, i)[1].torque_ref = float(aTorque)

    def GetAxisOdo(self, R: int, i: int) -> int:
        """Encoder counts during the last script period."""
        return self._physics.axis(R, i)[1].odo_counts

    def GetAxisPos(self, R: int, i: int) -> float:
        """Joint angle, rad."""
        return self._physics.joint(self._physics.axis(R, i)[0])[0]

    def GetAxisSpeed(self, R: int, i: int) -> float:
        """Joint speed, rad/s."""
        return self._physics.joint(self._physics.axis(R, i)[0])[1]

    def GetAxisI(self, R: int, i: int) -> float:
        """Motor current, A."""
        return self._physics.axis(R, i)[1].current

    def GetAxisU(self, R: int, i: int) -> float:
        """Motor voltage applied in the last step, V."""
        return self._physics.axis(R, i)[1].voltage

    # --- utilities ------------------------------------------------------------------

    def ScriptPeriod(self) -> float:
        """The script period, s."""
        return self._period

    def WriteLn(self, S: str) -> None:
        """A line for the script's output."""
        self.lines.append(str(S))
        log.info("%s", S)

    @staticmethod
    def NormalizeAngle(a: float) -> float:
        """`a` wrapped to (−π, π]."""
        return wrap_angle(a)

    @staticmethod
    def DiffAngle(a: float, b: float) -> float:
        """a − b wrapped to (−π, π]."""
        return wrap_angle(a - b)

    @staticmethod
    def ATan2(y: float, x: float) -> float:
        """The angle of (x, y), rad, in (−π, π]."""
        return math.atan2(y, x)

    @staticmethod
    def Sat(a: float, limit: float) -> float:
        """`a` clamped to ±limit."""
        return max(-limit, min(limit, a))

    @staticmethod
    def Dist(x: float, y: float) -> float:
        """√(x² + y²), in the unit of x and y."""
        return math.hypot(x, y)
