"""Axes: references, motor and controller settings, readings (SimTwo's ``SetAxis*``,
``GetAxis*``, ``*Motor*`` groups). Radians (metres for sliders), volts, amperes, N·m."""

from __future__ import annotations

from sim.api.base import APIBase


class AxesAPI(APIBase):
    """Axis `i` of robot `R`, in SimTwo's axis order (`scenes.Robot.axes`)."""

    def GetAxisIndex(self, R: int, ID: str, i: int) -> int:
        """SimTwo's index of the axis of joint `ID` (its second axis for i = 1), −1 if none."""
        for index, (name, part) in enumerate(self.scene.robots[R].axes):
            if name.lower() == ID.lower() and part == i:
                return index
        return -1

    def SetAxisVoltageRef(self, R: int, i: int, aVoltage: float) -> None:
        """Motor voltage (V) until the next script call; SimTwo resets it to 0 before each."""
        self.physics.axis(R, i)[1].volts_ref = float(aVoltage)

    def SetAxisTorqueRef(self, R: int, i: int, aTorque: float) -> None:
        """Torque (N·m) added to the motor's until the next script call."""
        self.physics.axis(R, i)[1].torque_ref = float(aTorque)

    def GetAxisOdo(self, R: int, i: int) -> int:
        """Encoder counts during the last script period."""
        return self.physics.axis(R, i)[1].odo_counts

    def GetAxisPos(self, R: int, i: int) -> float:
        """Joint angle, rad."""
        return self.physics.joint(self.physics.axis(R, i)[0])[0]

    def GetAxisSpeed(self, R: int, i: int) -> float:
        """Joint speed, rad/s."""
        return self.physics.joint(self.physics.axis(R, i)[0])[1]

    def GetAxisI(self, R: int, i: int) -> float:
        """Motor current, A."""
        return self.physics.axis(R, i)[1].current

    def GetAxisU(self, R: int, i: int) -> float:
        """Motor voltage applied in the last step, V."""
        return self.physics.axis(R, i)[1].voltage
