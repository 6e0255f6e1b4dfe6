"""The axes group of the script API (`sim.api.axes`) against SimTwo's definitions.

The scene is a 1 kg disc (radius 0.1 m, J = m·r²/2 = 0.005 kg·m²) on a vertical hinge above
a 50 kg base plate: a free wheel whose motor (Ri 1 Ω, Li 0, Ki 0.1 N·m/A, gear 1, Vmax 10 V,
no friction) accelerates it by I·Ki/J = 20·I rad/s². The controller values are worked out by
hand from SimTwo's discrete PID (``CalcPID``): Σe += e; u = Kp·e + Ki·Σe + Kd·(e − e_last)
+ Kf·ref, with the error taken back out of Σe and u clamped when |u| reaches Vmax.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from helpers import write

import scenes
from scenes.transforms import diff_angle, normalize_angle
from sim.api.base import ScriptError
from sim.api.records import TAxisPoint, TAxisState, TFrictionDef, TMotorControllerPars, TMotorPars
from sim.api.utilities import UtilitiesAPI
from sim.simulator import Sim

CONTROLLER = "mode='pidspeed' kp='0.5' ki='0.1' kd='0.2' kf='0.3' active='1' period='10'"

SPINNER = """<robot><solids>
  <cuboid><ID value='Base'/><mass value='50'/><size x='0.4' y='0.4' z='0.1'/>
    <pos x='0' y='0' z='0.05'/></cuboid>
  <cylinder><ID value='Disc'/><mass value='1'/><size x='0.1' y='0.1' z='0.02'/>
    <pos x='0' y='0' z='0.2'/></cylinder>
</solids><articulations><joint>
  <ID value='Spin'/><type value='{type}'/><connect B1='Disc' B2='Base'/>
  <pos x='0' y='0' z='0.2'/><axis x='0' y='0' z='1' wrap='{wrap}'/>
  <motor ri='1' li='0' ki='0.1' vmax='10' imax='100'/><gear ratio='1'/>
  <friction bv='0' fc='0'/><encoder ppr='1000'/><controller {controller}/>
</joint></articulations></robot>"""


def _spinner(folder: Path, controller: str = CONTROLLER, type: str = "Hinge",
             wrap: int = 1) -> Sim:  # fmt: skip
    robot = SPINNER.format(controller=controller, type=type, wrap=wrap)
    folder.mkdir(parents=True, exist_ok=True)
    write(folder, scene__xml="<scene><robot><ID name='S'/><body file='s.xml'/></robot></scene>",
          s__xml=robot)  # fmt: skip
    return Sim(scenes.load(folder), image_size=(64, 48))


def _steps(sim: Sim, n: int) -> None:
    for _ in range(n):
        sim.physics.step()


def test_pidspeed_outputs_follow_simtwos_discrete_pid(tmp_path: Path) -> None:
    with _spinner(tmp_path) as sim:
        api = sim.api
        api.SetAxisSpeedRef(0, 0, 5.0)
        _steps(sim, 9)  # the controller's first output comes after one 10 ms period
        assert (api.GetAxisU(0, 0), api.GetAxisI(0, 0)) == (0.0, 0.0)
        assert api.GetAxisSpeed(0, 0) == pytest.approx(0.0, abs=1e-9)
        _steps(sim, 1)
        # e1 = 5 − 0: u1 = 0.5·5 + 0.1·5 + 0.2·(5 − 0) + 0.3·5 = 5.5 V
        assert api.GetAxisU(0, 0) == pytest.approx(5.5)
        assert sim.physics.states[0][0].pid.error_sum == pytest.approx(5.0)
        # The current wants 5.5 A but moves 0.5 A a step; ω after step 10 is 20·0.5·1 ms
        assert api.GetAxisI(0, 0) == pytest.approx(0.5)
        _steps(sim, 1)
        assert api.GetAxisI(0, 0) == pytest.approx(1.0)
        omega10 = 20 * 0.5 * 1e-3
        assert api.GetAxisSpeed(0, 0) == pytest.approx(0.05 * omega10, rel=0.02)  # filtered
        _steps(sim, 9)  # step 20: the second output, from the filtered speed f20 it saw
        e1, e2 = 5.0, 5.0 - api.GetAxisSpeed(0, 0)
        assert e2 < 5.0
        u2 = 0.5 * e2 + 0.1 * (e1 + e2) + 0.2 * (e2 - e1) + 0.3 * 5.0
        assert api.GetAxisU(0, 0) == pytest.approx(u2, rel=1e-9)
        assert sim.physics.states[0][0].pid.error_sum == pytest.approx(e1 + e2, rel=1e-9)


def test_pid_saturates_at_vmax_without_winding_up(tmp_path: Path) -> None:
    ctrl = "mode='pidspeed' kp='10' ki='0.1' kd='0.2' kf='0.3' active='1' period='10'"
    with _spinner(tmp_path, ctrl) as sim:
        api, pid = sim.api, sim.physics.states[0][0].pid
        api.SetAxisSpeedRef(0, 0, 5.0)
        _steps(sim, 10)
        # u1 = 10·5 + 0.1·5 + 0.2·5 + 0.3·5 = 53 V ≥ 10 V: clamped, e1 taken back out of Σe
        assert api.GetAxisU(0, 0) == 10.0
        assert pid.error_sum == 0.0
        _steps(sim, 20)  # still far below 5 rad/s: saturated, Σe stays empty
        assert api.GetAxisU(0, 0) == 10.0
        assert pid.error_sum == 0.0
        # Controller off: the voltage reference is the script's, clamped to Vmax
        api.SetMotorControllerState(0, 0, False)
        api.SetAxisVoltageRef(0, 0, 100.0)
        _steps(sim, 1)
        assert api.GetAxisU(0, 0) == 10.0


def test_pidposition_reaches_the_reference_by_the_shortest_angle(tmp_path: Path) -> None:
    ctrl = "mode='pidposition' kp='10' ki='0' kd='100' kf='0' active='1' period='10'"
    with _spinner(tmp_path / "a", ctrl) as sim:
        api = sim.api
        api.SetAxisPosRef(0, 0, 1.0)
        for _ in range(50):  # 2 s; the position reference outlives the script's calls
            sim.step()
        assert api.GetAxisPosRef(0, 0) == 1.0
        assert api.GetAxisPos(0, 0) == pytest.approx(1.0, abs=1e-3)
        assert api.GetAxisSpeed(0, 0) == pytest.approx(0.0, abs=1e-2)
        # An unlimited wrapping hinge turns the short way: 2π − 0.5 is reached at −0.5
        api.SetAxisPosRef(0, 0, 2 * math.pi - 0.5)
        for _ in range(50):
            sim.step()
        assert api.GetAxisPos(0, 0) == pytest.approx(-0.5, abs=1e-3)
    with _spinner(tmp_path / "b", ctrl, wrap=0) as sim:
        sim.api.SetAxisPosRef(0, 0, 2 * math.pi - 0.5)
        for _ in range(3):
            sim.step()
        assert sim.api.GetAxisPos(0, 0) > 0.05  # no wrap: the long way, error 2π − 0.5


def test_the_controller_state_toggles_and_speed_refs_need_it(tmp_path: Path) -> None:
    ctrl = "mode='pidspeed' kp='0.5' ki='0.1' kd='0' kf='0.3' active='0' period='10'"
    with _spinner(tmp_path, ctrl) as sim:
        api = sim.api

        def speed(a) -> None:
            a.SetAxisSpeedRef(0, 0, 5.0)

        assert api.GetMotorControllerState(0, 0) is False
        sim.step(speed)
        assert api.GetAxisU(0, 0) == 0.0  # no effect
        assert api.GetAxisSpeed(0, 0) == pytest.approx(0.0, abs=1e-9)
        api.SetMotorControllerState(0, 0, True)
        assert api.GetMotorControllerState(0, 0) is True
        sim.step(speed)
        assert api.GetAxisU(0, 0) > 0 and api.GetAxisSpeed(0, 0) > 0
        assert sim.physics.states[0][0].pid.error_sum > 0
        api.SetMotorControllerState(0, 0, False)
        assert sim.physics.states[0][0].pid.error_sum == 0.0  # switching clears Σe
        sim.step(speed)
        assert api.GetAxisU(0, 0) == 0.0  # references reset, no controller: 0 V


def test_the_hinge_angle_wraps_while_the_encoder_keeps_counting(tmp_path: Path) -> None:
    with _spinner(tmp_path, "active='0'") as sim:
        api = sim.api
        axis = sim.physics.axes[0][0]
        counts = 0
        for _ in range(100):  # 2 V: about 20 rad/s at the end, under π per 40 ms period
            sim.step(lambda a: a.SetAxisVoltageRef(0, 0, 2.0))
            counts += api.GetAxisOdo(0, 0)
            pos = api.GetAxisPos(0, 0)
            assert -math.pi < pos <= math.pi
            assert pos == pytest.approx(math.remainder(sim.physics.joint(axis)[0], math.tau))
            assert api.GetAxisPosDeg(0, 0) == pytest.approx(math.degrees(pos))
        sim.physics.update_odometry()
        counts += api.GetAxisOdo(0, 0)
        turned = sim.physics.joint(axis)[0]  # PyBullet's angle does not wrap
        assert turned > 6 * math.pi
        assert abs(counts - turned * 1000 / math.tau) <= 1


def test_axis_indices_are_case_sensitive_and_undriven_axes_are_named(tmp_path: Path) -> None:
    with _spinner(tmp_path / "h") as sim:
        api = sim.api
        assert api.GetAxisIndex(0, "Spin", 0) == 0
        assert api.GetAxisIndex(0, "spin", 0) == -1
        assert api.GetAxisIndex(0, "Spin", 1) == -1
        with pytest.raises(ScriptError, match=r"GetAxisPos: no axis 1 \(there are 1\)"):
            api.GetAxisPos(0, 1)
        with pytest.raises(ScriptError, match="GetAxisIndex: no robot 3"):
            api.GetAxisIndex(3, "Spin", 0)
    with _spinner(tmp_path / "u", type="Universal") as sim:
        api = sim.api
        assert (api.GetAxisIndex(0, "Spin", 0), api.GetAxisIndex(0, "Spin", 1)) == (0, 1)
        with pytest.raises(ScriptError, match=r"GetAxisPos: .*second axis of Universal"):
            api.GetAxisPos(0, 1)
        with pytest.raises(ScriptError, match=r"SetAxisVoltageRef: .*not simulated"):
            api.SetAxisVoltageRef(0, 0, 1.0)


def test_motor_controller_and_friction_pars_round_trip(tmp_path: Path) -> None:
    with _spinner(tmp_path) as sim:
        api = sim.api
        assert api.GetMotorPars(0, 0) == TMotorPars(1.0, 0.0, 0.1, 10.0, 100.0, 1.0, False, True)
        pars = TMotorPars(2.0, 1e-3, 0.2, 12.0, 3.0, 5.0, True, True)
        api.SetMotorPars(0, 0, pars)
        assert api.GetMotorPars(0, 0) == pars
        api.SetMotorControllerPars(0, 0, 1.0, 2.0, 3.0, 4.0)  # SimTwo's order: Ki, Kd, Kp, Kf
        assert api.GetMotorControllerPars(0, 0) == TMotorControllerPars(1.0, 2.0, 3.0, 4.0)
        c = sim.physics.axes[0][0].drive.controller
        assert (c.ki, c.kd, c.kp, c.kf) == (1.0, 2.0, 3.0, 4.0)
        assert api.GetMotorControllerMode(0, 0) == "PIDSpeed"
        for mode, name in (("PidPosition", "PIDPosition"), ("statefeedback", "State")):
            api.SetMotorControllerMode(0, 0, mode)
            assert api.GetMotorControllerMode(0, 0) == name
        with pytest.raises(ScriptError, match="Invalid SetMotorControllerMode parameter: pid"):
            api.SetMotorControllerMode(0, 0, "pid")
        api.SetFrictionDef(0, 0, 0.01, 0.02, 0.5)
        assert api.GetFrictionDef(0, 0) == TFrictionDef(0.01, 0.02, 0.0)
        api.SetMotorActive(0, 0, False)
        assert api.IsMotorActive(0, 0) is False
        assert api.GetMotorPars(0, 0).active is False


def test_references_readings_and_energy(tmp_path: Path) -> None:
    with _spinner(tmp_path, "active='0'") as sim:
        api = sim.api

        def refs(a) -> None:
            a.SetAxisStateRef(0, 0, TAxisState(1.2, 3.0, 0.0, 0.0, 0.0))
            a.SetAxisVoltageRef(0, 0, 2.0)
            a.SetAxisTorqueRef(0, 0, 0.01)

        sim.step(refs)
        assert api.GetAxisStateRef(0, 0) == TAxisState(1.2, 3.0, 0.0, 0.0, 0.0)
        assert api.GetAxisPosRefDeg(0, 0) == pytest.approx(math.degrees(1.2))
        assert api.GetAxisSpeedRefDeg(0, 0) == pytest.approx(math.degrees(3.0))
        # SimTwo's axis torque is the torque reference, the last torque it adds
        assert api.GetAxisTorque(0, 0) == 0.01
        assert api.GetAxisTWPower(0, 0) == pytest.approx(0.01 * api.GetAxisSpeed(0, 0))
        i, u = api.GetAxisI(0, 0), api.GetAxisU(0, 0)
        assert api.GetAxisState(0, 0) == TAxisState(api.GetAxisPos(0, 0), api.GetAxisSpeed(0, 0),
                                                    0.01, u, i)  # fmt: skip
        assert api.GetAxisUIPower(0, 0) == pytest.approx(i * u * 1e-3)
        assert api.GetAxisSpeedDeg(0, 0) == pytest.approx(math.degrees(api.GetAxisSpeed(0, 0)))
        assert api.GetAxisEnergy(0, 0) > 0
        api.ResetAxisEnergy(0, 0)
        assert api.GetAxisEnergy(0, 0) == 0.0
        assert api.GetAxisMotorSpeed(0, 0) == 0.0  # SimTwo's rotor model is disabled
        sim.step()  # SimTwo resets speed, voltage and torque references, keeps the position
        assert (api.GetAxisPosRef(0, 0), api.GetAxisSpeedRef(0, 0)) == (1.2, 0.0)
        assert (api.GetAxisU(0, 0), api.GetAxisTorque(0, 0)) == (0.0, 0.0)
        api.SetMotorActive(0, 0, False)
        sim.step(lambda a: a.SetAxisVoltageRef(0, 0, 2.0))
        assert api.GetAxisI(0, 0) == 0.0  # a motor that is off draws no current


def test_the_spring_pulls_to_its_zero(tmp_path: Path) -> None:
    with _spinner(tmp_path, "active='0'") as sim:
        api = sim.api
        api.SetAxisSpring(0, 0, 0.05, 0.5)  # N·m/rad, rad
        api.SetFrictionDef(0, 0, 0.01, 0.0, 0.0)  # with the back-EMF's 0.01: ζ ≈ 0.6
        for _ in range(100):
            sim.step()
        assert api.GetAxisPos(0, 0) == pytest.approx(0.5, abs=1e-3)


def test_belt_speeds_are_kept_per_solid(tmp_path: Path) -> None:
    with _spinner(tmp_path) as sim:
        api = sim.api
        assert api.GetBeltSpeed(0, 1) == 0.5  # every SimTwo solid starts at 0.5 m/s
        api.SetBeltSpeed(0, 1, -0.2)
        assert (api.GetBeltSpeed(0, 1), api.GetBeltSpeed(0, 0)) == (-0.2, 0.5)
        with pytest.raises(ScriptError, match="SetBeltSpeed: no solid 2"):
            api.SetBeltSpeed(0, 2, 1.0)


WAYPOINTS = """<joint_waypoints>
  <state ID='a' final_time='1'>
    <joint ID='Spin' theta='30' w='1'/>
    <joint ID='Spin' axis='2' theta='60'/>
    <joint ID='spin' theta='10'/>
  </state>
  <state ID='b' final_time='2'><joint ID='Spin' axis='2' theta='90'/></state>
</joint_waypoints>"""


def test_joint_waypoints_load_and_save_as_simtwo_does(tmp_path: Path) -> None:
    with _spinner(tmp_path, type="Universal") as sim:  # waypoints exist for every axis
        api = sim.api
        (tmp_path / "wp.xml").write_text(WAYPOINTS)
        api.LoadJointWayPoints(0, "wp.xml")  # relative to the scene folder
        a30, a60, a90 = (math.radians(d) for d in (30, 60, 90))
        # axis 0 is named only in 'a': 'b' repeats its waypoint at 2 s; 'spin' is no joint
        assert [api.GetJointWayPoint(0, 0, k) for k in range(2)] == [
            TAxisPoint(a30, 1.0, 1.0), TAxisPoint(a30, 1.0, 2.0)]  # fmt: skip
        assert [api.GetJointWayPoint(0, 1, k) for k in range(2)] == [
            TAxisPoint(a60, 0.0, 1.0), TAxisPoint(a90, 0.0, 2.0)]  # fmt: skip
        assert api.CountJointWayPoints(0, 0) == 2
        api.SetJointWayPoint(0, 1, 1, a90, 0.5, 2.0)
        with pytest.raises(ScriptError, match="GetJointWayPoint: no waypoint 2"):
            api.GetJointWayPoint(0, 0, 2)
        api.SaveJointWayPoints(0, "out.xml")
        states = ET.parse(tmp_path / "out.xml").getroot().findall("state")
        assert [(s.get("ID"), s.get("final_time")) for s in states] == [("a", "1"), ("b", "2")]
        # SimTwo writes degrees, the axis only when it is the second, and leaves out an axis
        # whose waypoint repeats its previous one
        assert [j.attrib for j in states[1]] == [{"ID": "Spin", "axis": "2", "theta": "90",
                                                  "w": f"{math.degrees(0.5):.15g}"}]  # fmt: skip
        api.LoadJointWayPoints(0, "out.xml")
        # SimTwo reads w back without converting it: the speed comes back × 180/π
        assert api.GetJointWayPoint(0, 0, 0).speed == pytest.approx(math.degrees(1.0))
        api.LoadJointWayPoints(0, "missing.xml")
        assert api.CountJointWayPoints(0, 0) == 0


def test_axis_trajectory_points_are_a_list_per_axis(tmp_path: Path) -> None:
    with _spinner(tmp_path) as sim:
        api = sim.api
        for k in range(3):
            api.AddAxisTrajPoint(0, 0, TAxisPoint(float(k), 0.1 * k, 1.0 + k))
        assert api.CountAxisTrajPoints(0, 0) == 3
        api.SetAxisTrajPoint(0, 0, 1, TAxisPoint(5.0, 0.0, 9.0))
        api.DelAxisTrajPoint(0, 0, 0)
        api.DelAxisTrajPoint(0, 0, 7)  # out of range: nothing, as in SimTwo
        assert [api.GetAxisTrajPoint(0, 0, k) for k in range(2)] == [
            TAxisPoint(5.0, 0.0, 9.0), TAxisPoint(2.0, 0.2, 3.0)]  # fmt: skip
        with pytest.raises(ScriptError, match="GetAxisTrajPoint: no trajectory point 2"):
            api.GetAxisTrajPoint(0, 0, 2)
        api.ClearAxisTrajPoints(0, 0)
        assert api.CountAxisTrajPoints(0, 0) == 0


def test_angle_helpers_are_simtwos_utils() -> None:
    # Utils.pas: NormalizeAngle = FMod(a + π, 2π) ∓ π, so [−π, π) (π and −π give −π);
    # DiffAngle keeps the remainder's sign and moves it by 2π only beyond π, so ±π stay.
    # The script API's helpers and the pidposition controller use the same pair.
    for wrap in (normalize_angle, UtilitiesAPI.NormalizeAngle):
        assert wrap(math.pi) == pytest.approx(-math.pi, abs=1e-12)
        assert wrap(-math.pi) == pytest.approx(-math.pi, abs=1e-12)
        assert wrap(7.0) == pytest.approx(7.0 - 2 * math.pi, abs=1e-12)
        assert wrap(-3 * math.pi / 2) == pytest.approx(math.pi / 2, abs=1e-12)
    for diff in (diff_angle, UtilitiesAPI.DiffAngle):
        assert diff(math.pi, 0.0) == pytest.approx(math.pi, abs=1e-12)
        assert diff(0.0, math.pi) == pytest.approx(-math.pi, abs=1e-12)
        assert diff(3.0, -3.0) == pytest.approx(6.0 - 2 * math.pi, abs=1e-12)
        assert diff(0.1, 2 * math.pi - 0.1) == pytest.approx(0.2, abs=1e-12)
        assert diff(-7.0, 0.0) == pytest.approx(-7.0 + 2 * math.pi, abs=1e-12)


def test_a_controller_mode_simtwos_loader_does_not_know_keeps_pidspeed(tmp_path: Path) -> None:
    # The robot file's StateFeedback is SetMotorControllerMode's name, not the loader's: the
    # joint keeps its pidspeed, which GetMotorControllerMode reports; the script may set it.
    with _spinner(tmp_path, controller="mode='StateFeedback' active='1'") as sim:
        assert sim.api.GetMotorControllerMode(0, 0) == "PIDSpeed"
        sim.api.SetMotorControllerMode(0, 0, "StateFeedback")
        assert sim.api.GetMotorControllerMode(0, 0) == "State"
