"""Axes: references, motor and controller settings, readings, belts, joint waypoints and
trajectory points (SimTwo's ``SetAxis*``, ``GetAxis*``, ``*Motor*``, ``*JointWayPoint*`` and
``*AxisTrajPoint*`` groups; ``ODERobotsPublished.pas``).

Units are SimTwo's: radians (metres for sliders), rad/s, volts, amperes, N·m (N), joules.
Axis `i` of robot `R` is in SimTwo's axis order (`scenes.Robot.axes`). An index SimTwo does
not have, or an axis the sim does not drive (a Universal joint's), is a `ScriptError` naming
the function; the waypoint and trajectory lists, which SimTwo only stores, exist for every
axis.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

from sim.api import waypoints
from sim.api.base import APIBase, ScriptError
from sim.api.records import (
    TAxisPoint,
    TAxisState,
    TFrictionDef,
    TMotorControllerPars,
    TMotorPars,
)
from sim.motor import MODE_NAMES, MODES, AxisState
from sim.physics import Axis

DEFAULT_BELT_SPEED = 0.5  # m/s: every SimTwo solid's BeltSpeed until a script sets it


class AxesAPI(APIBase):
    """Axis `i` of robot `R`, in SimTwo's axis order (`scenes.Robot.axes`)."""

    def _setup_axes(self) -> None:
        robots = self.scene.robots
        # What SimTwo stores and never simulates: per robot, per axis.
        self._waypoints: list[list[list[TAxisPoint]]] = [[[] for _ in r.axes] for r in robots]
        self._waypoint_ids: list[list[str]] = [[] for _ in robots]
        self._traj: list[list[list[TAxisPoint]]] = [[[] for _ in r.axes] for r in robots]
        self._belt_speeds: dict[tuple[int, int], float] = {}

    # --- index checks -----------------------------------------------------------------

    def _axis_index(self, fn: str, R: int, i: int) -> int:
        """i when robot R has a SimTwo axis i, else ScriptError naming `fn`."""
        return self._index(fn, "axis", i, len(self.scene.robots[self._robot(fn, R)].axes))

    def _axis(self, fn: str, R: int, i: int) -> tuple[Axis, AxisState]:
        """The driven axis i of robot R and its state, else ScriptError naming `fn`."""
        self._axis_index(fn, R, i)
        try:
            return self.physics.axis(R, i)
        except IndexError as e:
            raise ScriptError(f"{fn}: {e}") from None

    def _waypoint_list(self, fn: str, R: int, i: int) -> list[TAxisPoint]:
        """Axis i's waypoints (the list itself), indices checked first."""
        i = self._axis_index(fn, R, i)
        return self._waypoints[R][i]

    def _traj_list(self, fn: str, R: int, i: int) -> list[TAxisPoint]:
        """Axis i's trajectory points (the list itself), indices checked first."""
        i = self._axis_index(fn, R, i)
        return self._traj[R][i]

    # --- references -------------------------------------------------------------------

    def SetAxisSpeedRef(self, R: int, i: int, aSpeed: float) -> None:
        """Speed reference (rad/s, m/s for sliders) for the pidspeed and state controllers,
        until the next script call (SimTwo resets it to 0 before each)."""
        self._axis("SetAxisSpeedRef", R, i)[1].speed_ref = float(aSpeed)

    def SetAxisPosRef(self, R: int, i: int, aPos: float) -> None:
        """Position reference (rad, m for sliders) for the pidposition and state controllers;
        kept across script calls."""
        self._axis("SetAxisPosRef", R, i)[1].pos_ref = float(aPos)

    def SetAxisStateRef(self, R: int, i: int, aState: TAxisState) -> None:
        """Position and speed references from aState.pos and aState.vel."""
        state = self._axis("SetAxisStateRef", R, i)[1]
        state.pos_ref, state.speed_ref = float(aState.pos), float(aState.vel)

    def SetAxisVoltageRef(self, R: int, i: int, aVoltage: float) -> None:
        """Motor voltage (V) until the next script call; SimTwo resets it to 0 before each.
        An active controller overwrites it every controller period."""
        self._axis("SetAxisVoltageRef", R, i)[1].volts_ref = float(aVoltage)

    def SetAxisTorqueRef(self, R: int, i: int, aTorque: float) -> None:
        """Torque (N·m, N for sliders) added to the motor's until the next script call."""
        self._axis("SetAxisTorqueRef", R, i)[1].torque_ref = float(aTorque)

    def GetAxisStateRef(self, R: int, i: int) -> TAxisState:
        """The references: pos = position reference, vel = speed reference; the rest 0."""
        state = self._axis("GetAxisStateRef", R, i)[1]
        return TAxisState(state.pos_ref, state.speed_ref, 0.0, 0.0, 0.0)

    def GetAxisPosRef(self, R: int, i: int) -> float:
        """Position reference, rad (m for sliders)."""
        return self._axis("GetAxisPosRef", R, i)[1].pos_ref

    def GetAxisSpeedRef(self, R: int, i: int) -> float:
        """Speed reference, rad/s (m/s for sliders)."""
        return self._axis("GetAxisSpeedRef", R, i)[1].speed_ref

    def GetAxisPosRefDeg(self, R: int, i: int) -> float:
        """Position reference, degrees."""
        return math.degrees(self._axis("GetAxisPosRefDeg", R, i)[1].pos_ref)

    def GetAxisSpeedRefDeg(self, R: int, i: int) -> float:
        """Speed reference, degrees/s."""
        return math.degrees(self._axis("GetAxisSpeedRefDeg", R, i)[1].speed_ref)

    # --- readings ---------------------------------------------------------------------

    def GetAxisOdo(self, R: int, i: int) -> int:
        """Encoder counts during the last script period."""
        return self._axis("GetAxisOdo", R, i)[1].odo_counts

    def GetAxisState(self, R: int, i: int) -> TAxisState:
        """pos (GetAxisPos), vel (GetAxisSpeed), Torque (GetAxisTorque), Vm (GetAxisU) and
        Im (GetAxisI) at once."""
        axis, state = self._axis("GetAxisState", R, i)
        return TAxisState(self.physics.position(axis), state.filt_speed, state.torque,
                          state.voltage, state.current)  # fmt: skip

    def GetAxisPos(self, R: int, i: int) -> float:
        """Joint position as ODE reports it: a hinge angle wrapped to (−π, π], rad; a slider
        position, m. GetAxisOdo keeps counting across the wrap."""
        return self.physics.position(self._axis("GetAxisPos", R, i)[0])

    def GetAxisPosDeg(self, R: int, i: int) -> float:
        """GetAxisPos in degrees, (−180, 180] for hinges."""
        return math.degrees(self.physics.position(self._axis("GetAxisPosDeg", R, i)[0]))

    def GetAxisSpeed(self, R: int, i: int) -> float:
        """Joint speed, rad/s (m/s for sliders), filtered as SimTwo filters it every physics
        step: f ← 0.05·ω + 0.95·f."""
        return self._axis("GetAxisSpeed", R, i)[1].filt_speed

    def GetAxisSpeedDeg(self, R: int, i: int) -> float:
        """GetAxisSpeed in degrees/s."""
        return math.degrees(self._axis("GetAxisSpeedDeg", R, i)[1].filt_speed)

    def GetAxisTorque(self, R: int, i: int) -> float:
        """SimTwo's axis torque, N·m: the last torque its loop added to the joint in the last
        physics step, which is the torque reference (SimTwo adds the motor's torque first)."""
        return self._axis("GetAxisTorque", R, i)[1].torque

    def GetAxisI(self, R: int, i: int) -> float:
        """Motor current, A."""
        return self._axis("GetAxisI", R, i)[1].current

    def GetAxisU(self, R: int, i: int) -> float:
        """Motor voltage applied in the last step, V (the last one while the motor is off)."""
        return self._axis("GetAxisU", R, i)[1].voltage

    def GetAxisUIPower(self, R: int, i: int) -> float:
        """SimTwo's electrical "power": I·V·dt of the last physics step, J."""
        return self._axis("GetAxisUIPower", R, i)[1].power

    def GetAxisTWPower(self, R: int, i: int) -> float:
        """GetAxisTorque × GetAxisSpeed, W."""
        state = self._axis("GetAxisTWPower", R, i)[1]
        return state.torque * state.filt_speed

    def GetAxisEnergy(self, R: int, i: int) -> float:
        """Electrical energy drawn (the positive I·V·dt summed) since the last reset, J."""
        return self._axis("GetAxisEnergy", R, i)[1].energy

    def ResetAxisEnergy(self, R: int, i: int) -> None:
        """GetAxisEnergy back to 0."""
        self._axis("ResetAxisEnergy", R, i)[1].energy = 0.0

    def GetAxisMotorSpeed(self, R: int, i: int) -> float:
        """The rotor model's speed, rad/s: SimTwo's rotor model is disabled, so its rotor
        state stays 0, and so does this."""
        self._axis("GetAxisMotorSpeed", R, i)
        return 0.0

    def GetAxisMotorPos(self, R: int, i: int) -> float:
        """The rotor model's angle, rad: 0, as GetAxisMotorSpeed."""
        self._axis("GetAxisMotorPos", R, i)
        return 0.0

    def GetAxisMotorPosDeg(self, R: int, i: int) -> float:
        """GetAxisMotorPos in degrees: 0."""
        self._axis("GetAxisMotorPosDeg", R, i)
        return 0.0

    def GetAxisIndex(self, R: int, ID: str, i: int) -> int:
        """SimTwo's index of axis i (0, or 1 for a Universal's second) of the joint called
        `ID`, compared case-sensitively as SimTwo compares it; −1 if none."""
        for index, (name, part) in enumerate(
            self.scene.robots[self._robot("GetAxisIndex", R)].axes
        ):
            if name == ID and part == i:
                return index
        return -1

    # --- motor, controller, friction, spring ------------------------------------------

    def SetMotorPars(self, R: int, i: int, aMotorPars: TMotorPars) -> None:
        """Motor parameters: Ri Ω, Li H, Ki N·m/A, Vmax V, Imax A, GearRatio, simple, active.
        As in SimTwo, the controller's output limit stays the Vmax the robot file gave."""
        axis = self._axis("SetMotorPars", R, i)[0]
        p = aMotorPars
        motor = replace(axis.drive.motor, ri=float(p.Ri), li=float(p.Li), ki=float(p.Ki),
                        vmax=float(p.Vmax), imax=float(p.Imax), simple=bool(p.simple),
                        active=bool(p.active))  # fmt: skip
        axis.drive = replace(axis.drive, motor=motor, gear_ratio=float(p.GearRatio))

    def GetMotorPars(self, R: int, i: int) -> TMotorPars:
        """The motor parameters (SetMotorPars)."""
        d = self._axis("GetMotorPars", R, i)[0].drive
        m = d.motor
        return TMotorPars(m.ri, m.li, m.ki, m.vmax, m.imax, d.gear_ratio, m.simple, m.active)

    def SetMotorControllerPars(self, R: int, i: int, nKi: float, nKd: float, nKp: float,
                               nKf: float) -> None:  # fmt: skip
        """The controller gains, in SimTwo's order (Ki, Kd, Kp, Kf); clears the error sum."""
        axis, state = self._axis("SetMotorControllerPars", R, i)
        ctrl = replace(axis.drive.controller, ki=float(nKi), kd=float(nKd), kp=float(nKp),
                       kf=float(nKf))  # fmt: skip
        axis.drive = replace(axis.drive, controller=ctrl)
        state.pid.error_sum = 0.0

    def GetMotorControllerPars(self, R: int, i: int) -> TMotorControllerPars:
        """The controller gains (Ki, Kd, Kp, Kf)."""
        c = self._axis("GetMotorControllerPars", R, i)[0].drive.controller
        return TMotorControllerPars(c.ki, c.kd, c.kp, c.kf)

    def SetMotorControllerMode(self, R: int, i: int, newMode: str) -> None:
        """'pidspeed', 'pidposition' or 'state' ('statefeedback'), any case; clears the
        error sum. Any other name is an error, as in SimTwo."""
        axis, state = self._axis("SetMotorControllerMode", R, i)
        mode = MODES.get(str(newMode).lower())
        if mode is None:
            raise ScriptError(
                f"SetMotorControllerMode: Invalid SetMotorControllerMode parameter: {newMode}"
            )
        axis.drive = replace(axis.drive, controller=replace(axis.drive.controller, mode=mode))
        state.pid.error_sum = 0.0

    def GetMotorControllerMode(self, R: int, i: int) -> str:
        """'PIDSpeed', 'PIDPosition' or 'State' (SimTwo's names for the modes)."""
        return MODE_NAMES[self._axis("GetMotorControllerMode", R, i)[0].drive.controller.mode]

    def SetMotorControllerState(self, R: int, i: int, newState: bool) -> None:
        """Switch the axis controller on or off; clears the error sum."""
        axis, state = self._axis("SetMotorControllerState", R, i)
        ctrl = replace(axis.drive.controller, active=bool(newState))
        axis.drive = replace(axis.drive, controller=ctrl)
        state.pid.error_sum = 0.0

    def GetMotorControllerState(self, R: int, i: int) -> bool:
        """Whether the axis controller is on."""
        return self._axis("GetMotorControllerState", R, i)[0].drive.controller.active

    def SetMotorActive(self, R: int, i: int, nState: bool) -> None:
        """Switch the motor on or off (off: no current, and the controller does not run)."""
        axis = self._axis("SetMotorActive", R, i)[0]
        axis.drive = replace(axis.drive, motor=replace(axis.drive.motor, active=bool(nState)))

    def IsMotorActive(self, R: int, i: int) -> bool:
        """Whether the motor is on."""
        return self._axis("IsMotorActive", R, i)[0].drive.motor.active

    def SetFrictionDef(self, R: int, i: int, nBv: float, nFc: float,
                       nCoulombLimit: float) -> None:  # fmt: skip
        """Viscous Bv (N·m·s/rad) and Coulomb Fc (N·m). As in SimTwo, Fc is only stored: the
        joint's Coulomb friction stays the one it was made with; nCoulombLimit is ignored."""
        axis = self._axis("SetFrictionDef", R, i)[0]
        axis.drive = replace(axis.drive, friction_bv=float(nBv), friction_fc=float(nFc))

    def GetFrictionDef(self, R: int, i: int) -> TFrictionDef:
        """Bv and Fc as last set; CoulombLimit 0 (SimTwo no longer keeps one)."""
        d = self._axis("GetFrictionDef", R, i)[0].drive
        return TFrictionDef(d.friction_bv, d.friction_fc, 0.0)

    def SetAxisSpring(self, R: int, i: int, k: float, ZeroPos: float) -> None:
        """Spring torque −k·(θ − ZeroPos): k N·m/rad, ZeroPos rad (the robot file's is in
        degrees; this one is not)."""
        axis = self._axis("SetAxisSpring", R, i)[0]
        axis.drive = replace(axis.drive, spring_k=float(k), spring_zero=float(ZeroPos))

    # --- belts ------------------------------------------------------------------------

    def SetBeltSpeed(self, R: int, i: int, nSpeed: float) -> None:
        """Surface speed (m/s) of robot R's solid i (a solid index, as in SimTwo). Stored
        only: the PyBullet world does not move a belt's surface (an approximation)."""
        self._robot("SetBeltSpeed", R)
        self._index("SetBeltSpeed", "solid", i, len(self.scene.robots[R].solids))
        self._belt_speeds[(R, i)] = float(nSpeed)

    def GetBeltSpeed(self, R: int, i: int) -> float:
        """Surface speed of robot R's solid i, m/s (SimTwo's default 0.5)."""
        self._robot("GetBeltSpeed", R)
        self._index("GetBeltSpeed", "solid", i, len(self.scene.robots[R].solids))
        return self._belt_speeds.get((R, i), DEFAULT_BELT_SPEED)

    # --- joint waypoints (stored; the script follows them itself) ----------------------

    def LoadJointWayPoints(self, r: int, JointPointsFileName: str) -> None:
        """Replace robot r's waypoints with a ``<joint_waypoints>`` file's (SimTwo's format,
        `sim.api.waypoints`); a relative name is in the scene folder. An unreadable file
        leaves them empty, as in SimTwo."""
        robot = self.scene.robots[self._robot("LoadJointWayPoints", r)]
        points, ids = waypoints.load(self._scene_path(JointPointsFileName), robot)
        self._waypoints[r], self._waypoint_ids[r] = points, ids

    def SaveJointWayPoints(self, r: int, JointPointsFileName: str) -> None:
        """Write robot r's waypoints as SimTwo writes them (`sim.api.waypoints`)."""
        robot = self.scene.robots[self._robot("SaveJointWayPoints", r)]
        try:
            waypoints.save(self._scene_path(JointPointsFileName), robot, self._waypoints[r],
                           self._waypoint_ids[r])  # fmt: skip
        except IndexError as e:
            raise ScriptError(f"SaveJointWayPoints: {e}") from None

    def _scene_path(self, name: str) -> Path:
        # SimTwo runs in the scene folder: relative names are there.
        return self.scene.folder / name

    def CountJointWayPoints(self, R: int, i: int) -> int:
        """Number of waypoints of axis i."""
        return len(self._waypoint_list("CountJointWayPoints", R, i))

    def GetJointWayPoint(self, R: int, i: int, idx: int) -> TAxisPoint:
        """Waypoint idx of axis i: pos (rad), speed, final_time (s)."""
        points = self._waypoint_list("GetJointWayPoint", R, i)
        return points[self._index("GetJointWayPoint", "waypoint", idx, len(points))]

    def SetJointWayPoint(self, R: int, i: int, idx: int, apos: float, aspeed: float,
                         atime: float) -> None:  # fmt: skip
        """Replace waypoint idx of axis i."""
        points = self._waypoint_list("SetJointWayPoint", R, i)
        idx = self._index("SetJointWayPoint", "waypoint", idx, len(points))
        points[idx] = TAxisPoint(float(apos), float(aspeed), float(atime))

    # --- trajectory points (stored; the script follows them itself) --------------------

    def GetAxisTrajPoint(self, R: int, i: int, idx: int) -> TAxisPoint:
        """Trajectory point idx of axis i."""
        points = self._traj_list("GetAxisTrajPoint", R, i)
        return points[self._index("GetAxisTrajPoint", "trajectory point", idx, len(points))]

    def SetAxisTrajPoint(self, R: int, i: int, idx: int, LP: TAxisPoint) -> None:
        """Replace trajectory point idx of axis i."""
        points = self._traj_list("SetAxisTrajPoint", R, i)
        idx = self._index("SetAxisTrajPoint", "trajectory point", idx, len(points))
        points[idx] = TAxisPoint(float(LP.pos), float(LP.speed), float(LP.final_time))

    def AddAxisTrajPoint(self, R: int, i: int, LP: TAxisPoint) -> None:
        """Append a trajectory point to axis i."""
        points = self._traj_list("AddAxisTrajPoint", R, i)
        points.append(TAxisPoint(float(LP.pos), float(LP.speed), float(LP.final_time)))

    def DelAxisTrajPoint(self, R: int, i: int, idx: int) -> None:
        """Remove trajectory point idx of axis i; an idx out of range does nothing, as in
        SimTwo."""
        points = self._traj_list("DelAxisTrajPoint", R, i)
        if 0 <= idx < len(points):
            del points[idx]

    def CountAxisTrajPoints(self, R: int, i: int) -> int:
        """Number of trajectory points of axis i."""
        return len(self._traj_list("CountAxisTrajPoints", R, i))

    def ClearAxisTrajPoints(self, R: int, i: int) -> None:
        """Remove every trajectory point of axis i."""
        self._traj_list("ClearAxisTrajPoints", R, i).clear()
