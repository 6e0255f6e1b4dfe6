"""Robots, solids, shells, things and obstacles of SimTwo's script API on the PyBullet bodies
(`sim.api.bodies`, `sim.api.things`), and the worlds SimTwo's scenes need (`scenes.build`).

Expected values are worked out by hand from SimTwo's definitions (ODERobotsPublished.pas,
ODERobots.pas): ODE body positions are centres of mass, rotations map body to world, colours
are round(255·c), TColor is $BBGGRR, forces last one physics step.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import SIZE

import scenes
from scenes._pybullet import pb
from scenes.transforms import rot_x, rot_y, rot_z
from scenes.xmlvalues import rgb24_rgba
from sim.api.base import ScriptError
from sim.api.bodies import shape_size, sized
from sim.api.records import TPoint3D, TRGBAColor
from sim.simulator import Sim

COMPATIBILITY = ("CartPole", "RobotFactoryLite2022", "RobotFactoryPro2022", "base", "default")
PART = 1  # the bundled scene's first part: one solid, six shells (four feet, plate, tag)
DT = 0.001  # s, the scenes' physics step
G = 9.81  # m/s²


@pytest.fixture
def sim(bundled: scenes.Scene):
    with Sim(bundled, image_size=SIZE) as s:
        yield s


@pytest.fixture
def cartpole(simtwo_scenes):
    with Sim(scenes.load(simtwo_scenes / "CartPole"), image_size=SIZE) as s:
        yield s


def _close(p: TPoint3D, expected: tuple[float, float, float], tol: float = 1e-6) -> None:
    assert (p.x, p.y, p.z) == pytest.approx(expected, abs=tol)


def test_indices_are_case_sensitive_as_simtwo(sim: Sim) -> None:
    api = sim.api
    assert api.GetRobotIndex("Part1") == PART
    assert api.GetRobotIndex("part1") == -1
    assert api.GetSolidIndex(PART, "part_body") == 0
    assert api.GetSolidIndex(PART, "Part_Body") == -1
    assert api.GetSolidIndex(0, "WheelRight") == 2
    with pytest.raises(ScriptError, match="GetSolidPos"):
        api.GetSolidPos(PART, 1)
    with pytest.raises(ScriptError, match="GetShellTag"):
        api.GetShellTag(PART, 6)


def test_a_solid_moved_and_turned_reports_its_new_pose(sim: Sim) -> None:
    api = sim.api
    api.SetSolidPos(PART, 0, 0.3, -0.2, 0.5)
    _close(api.GetSolidPos(PART, 0), (0.3, -0.2, 0.5))
    assert (api.GetSolidX(PART, 0), api.GetSolidY(PART, 0), api.GetSolidZ(PART, 0)) == (
        pytest.approx((0.3, -0.2, 0.5), abs=1e-6)
    )
    turn = rot_z(math.radians(30)) @ rot_x(math.radians(10))
    api.SetSolidRotationMat(PART, 0, turn)
    assert api.GetSolidRotMat(PART, 0) == pytest.approx(turn, abs=1e-6)
    # the body turns about its own position; its +x axis is Rz(30°)·Rx(10°)·x = Rz(30°)·x
    _close(api.GetSolidPos(PART, 0), (0.3, -0.2, 0.5))
    assert api.GetSolidTheta(PART, 0) == pytest.approx(math.radians(30), abs=1e-6)
    api.SetSolidPosMat(PART, 0, np.array([[0.1], [0.2], [0.4]]))
    assert api.GetSolidPosMat(PART, 0) == pytest.approx(np.array([[0.1], [0.2], [0.4]]), abs=1e-6)
    # a shell rides on its body: body position + body rotation · the shell's offset
    plate = sim.scene.robots[PART].shells[4]
    expected = np.array([0.1, 0.2, 0.4]) + turn @ np.asarray(plate.pose.position)
    _close(api.GetShellPos(PART, 4), tuple(expected))


def test_velocities_set_are_read_back(sim: Sim) -> None:
    api = sim.api
    api.SetSolidLinearVel(PART, 0, 0.1, -0.2, 0.3)
    api.SetSolidAngularVel(PART, 0, 0.0, 0.5, -1.0)
    _close(api.GetSolidLinearVel(PART, 0), (0.1, -0.2, 0.3))
    assert (api.GetSolidVx(PART, 0), api.GetSolidVy(PART, 0), api.GetSolidVz(PART, 0)) == (
        pytest.approx((0.1, -0.2, 0.3), abs=1e-9)
    )
    assert api.GetSolidLinearVelMat(PART, 0).ravel() == pytest.approx([0.1, -0.2, 0.3])
    assert api.GetSolidAgularVelMat(PART, 0).ravel() == pytest.approx([0.0, 0.5, -1.0])
    # moving a body keeps its velocity, as ODE's dBodySetPosition does
    api.SetSolidPos(PART, 0, 0.0, 0.0, 1.0)
    _close(api.GetSolidLinearVel(PART, 0), (0.1, -0.2, 0.3))


def test_masses_and_centres_of_mass(sim: Sim) -> None:
    api = sim.api
    assert api.GetSolidMass(PART, 0) == pytest.approx(0.2 + 0.01)  # body and its plate
    _close(api.GetSolidCenterOfMass(PART, 0), (0.0, 0.0, 0.0))  # bodies are centred on it
    body, link = sim.world.solid_link(PART, "part_body")
    inertia = pb.getDynamicsInfo(body, link, physicsClientId=sim.world.client)[2]
    api.SetSolidMass(PART, 0, 0.5)
    assert api.GetSolidMass(PART, 0) == pytest.approx(0.5)
    # ODE's dBodySetMass with the old tensor keeps the inertia
    assert pb.getDynamicsInfo(body, link, physicsClientId=sim.world.client)[2] == (
        pytest.approx(inertia)
    )
    with pytest.raises(ScriptError, match="SetSolidMass"):
        api.SetSolidMass(PART, 0, 0.0)


def test_a_solid_force_acts_for_one_physics_step(sim: Sim) -> None:
    api = sim.api
    api.SetSolidPos(PART, 0, 0.0, 0.0, 1.0)  # in the air: no contact
    api.SetSolidForce(PART, 0, 5.0, 0.0, 0.0)
    api.SetSolidForce(PART, 0, 2.1, 0.0, 0.0)  # dBodySetForce: the last one counts
    sim.physics.step()
    v = api.GetSolidLinearVel(PART, 0)
    assert v.x == pytest.approx(2.1 * DT / 0.21, rel=1e-3)  # Δv = F·dt/m
    assert v.z == pytest.approx(-G * DT, rel=1e-3)
    sim.physics.step()  # no force any more: only gravity changes the velocity
    assert api.GetSolidLinearVel(PART, 0).x == pytest.approx(2.1 * DT / 0.21, rel=1e-3)


def test_colours_round_trip_and_show_in_a_render(sim: Sim) -> None:
    api = sim.api
    assert api.GetSolidColor(PART, 0) == TRGBAColor(0, 0, 80, 255)
    assert api.GetShellColor(PART, 4) == TRGBAColor(192, 192, 192, 255)
    x, y, z = api.GetSolidPos(PART, 0).x, api.GetSolidPos(PART, 0).y, 0.6
    above = scenes.Pose3D(position=(x, y, z), quaternion=(1.0, 0.0, 0.0, 0.0))  # looking down
    body = sim.world.solid_link(PART, "part_body")[0]

    def seen() -> np.ndarray:
        image, bodies = sim.world.render_with_bodies(above)
        return image[bodies == body].mean(axis=0)

    before = seen()
    assert before[2] > 2 * before[0]  # dark blue
    api.SetSolidColor(PART, 0, 200, 0, 0)
    assert api.GetSolidColor(PART, 0) == TRGBAColor(200, 0, 0, 255)
    after = seen()
    assert after[0] > 2 * after[2] and after[0] > before[0] + 50  # red now
    api.SetShellColor(PART, 4, 10, 20, 30)
    assert api.GetShellColor(PART, 4) == TRGBAColor(10, 20, 30, 255)


def test_tags_are_set_and_read_per_solid_and_shell(sim: Sim) -> None:
    api = sim.api
    assert api.GetShellTag(PART, 5) == ""  # no <tag> in the part file
    api.SetShellTag(PART, 5, "2")
    assert api.GetShellTag(PART, 5) == "2"
    assert api.GetShellTag(PART + 1, 5) == ""
    api.SetSolidTag(PART, 0, "blue")
    assert api.GetSolidTag(PART, 0) == "blue"
    assert api.GetSolidTag(0, 0) == ""


def test_sizes_as_simtwo_reports_them(sim: Sim) -> None:
    api = sim.api
    _close(api.GetSolidSize(PART, 0), sim.scene.robots[PART].solids[0].shape.size)
    wheel = sim.scene.robots[0].solids[1].shape  # a cylinder: (radius, radius, length)
    _close(api.GetSolidSize(0, 1), (wheel.radius, wheel.radius, wheel.size[2]))
    api.SetSolidSize(PART, 0, 0.1, 0.2, 0.3)
    _close(api.GetSolidSize(PART, 0), (0.1, 0.2, 0.3))


def test_set_robot_pos_places_at_once_stops_and_zeroes_the_joints(sim: Sim) -> None:
    api, physics = sim.api, sim.physics

    def drive(a) -> None:
        a.SetAxisVoltageRef(0, 0, 6.0)
        a.SetAxisVoltageRef(0, 1, 4.0)

    for _ in range(5):
        sim.step(drive)
    angles = [physics.joint(axis)[0] for axis in physics.axes[0]]
    assert all(abs(a) > 0.5 for a in angles)  # the wheels have turned
    seen = {}

    def place(a) -> None:
        a.SetRobotPos(0, 0.1, 0.2, 0.0, math.pi / 2)
        seen["pose"], seen["vel"] = a.GetRobotPos2D(0), a.GetRobotVel2D(0)

    sim.step(place)  # the pose is read back in the same call
    p0 = sim.scene.robots[0].origin  # the main body's zero position
    assert (seen["pose"].x, seen["pose"].y) == pytest.approx((p0[0] + 0.1, p0[1] + 0.2), abs=1e-6)
    assert seen["pose"].angle == pytest.approx(math.pi / 2, abs=1e-6)
    assert (seen["vel"].x, seen["vel"].y, seen["vel"].angle) == (0.0, 0.0, 0.0)

    # Straight after SetRobotPos: joints at 0, every body at rest, the encoder not reset.
    api.SetRobotPos(0, 0.1, 0.2, 0.0, math.pi / 2)
    for axis in physics.axes[0]:
        assert physics.joint(axis) == (0.0, 0.0)
    for i in range(3):
        _close(api.GetSolidLinearVel(0, i), (0.0, 0.0, 0.0), tol=0.0)
    last = [s.last_angle for s in physics.states[0]]
    residue = [s.odo_residue for s in physics.states[0]]
    physics.update_odometry()
    for axis, state, angle, rest in zip(physics.axes[0], physics.states[0], last, residue,
                                        strict=True):  # fmt: skip
        ppr = axis.drive.encoder_ppr
        assert state.odo_counts == math.floor((0.0 - angle) * ppr / (2 * math.pi) + rest)
        assert abs(state.odo_counts) > 10  # the jump back to angle 0


def test_things_are_added_moved_pushed_and_deleted(sim: Sim) -> None:
    api = sim.api
    assert api.GetThingsCount() == 0
    assert api.AddThingBox("box", 0.5, 0.2, 0.3, 0.5, 0.1, 0.1, 0.1, 0x0000FF) == 0
    assert api.AddThingSphere("ball", 0.2, 0.0, 0.0, 1.0, 0.05, 0xFF0000) == 1
    assert api.AddThingCylinder("can", 0.3, 1.0, 0.0, 1.0, 0.04, 0.12, 0x00FF00) == 2
    assert api.GetThingColor(0, 0) == TRGBAColor(255, 0, 0, 255)  # $BBGGRR: red low byte
    assert api.GetThingColor(1, 0) == TRGBAColor(0, 0, 255, 255)
    _close(api.GetThingSize(1), (0.05, 0.05, 0.05))
    _close(api.GetThingSize(2), (0.04, 0.04, 0.12))
    _close(api.GetThingPos(0), (0.2, 0.3, 0.5))
    assert api.GetThingRotMat(0) == pytest.approx(np.eye(3))
    with pytest.raises(ScriptError, match="AddThingBox"):
        api.AddThingBox("box", 0.5, 0.0, 0.0, 0.0, 0.1, 0.1, 0.1, 0)
    assert (api.GetThingIndex("ball"), api.GetThingIndex("Ball")) == (1, -1)

    api.SetThingPos(0, 1.0, 1.0, 1.0)
    _close(api.GetThingPos(0), (1.0, 1.0, 1.0))
    api.SetThingRotationMat(0, rot_y(0.3))
    assert api.GetThingRotMat(0) == pytest.approx(rot_y(0.3), abs=1e-6)
    api.SetThingSpeed(0, 0.5, 0.0, 0.0)
    api.SetThingAngularVel(0, 0.0, 0.0, 2.0)
    _close(api.GetThingSpeed(0), (0.5, 0.0, 0.0))
    _close(api.GetThingAngularVel(0), (0.0, 0.0, 2.0))
    assert api.GetThingAgularVelMat(0).ravel() == pytest.approx([0.0, 0.0, 2.0])
    api.SetThingPos(0, 1.0, 1.0, 1.0)  # SimTwo stops the travel, not the spin
    _close(api.GetThingSpeed(0), (0.0, 0.0, 0.0))
    _close(api.GetThingAngularVel(0), (0.0, 0.0, 2.0))

    # Forces add up for one step: Δv = ΣF·dt/m; gravity gives −g·dt.
    api.SetThingForce(1, 1.0, 0.0, 0.0)
    api.SetThingForce(1, 1.0, 0.0, 0.0)
    sim.physics.step()
    assert api.GetThingSpeed(1).x == pytest.approx(2.0 * DT / 0.2, rel=1e-3)
    assert api.GetThingSpeed(1).z == pytest.approx(-G * DT, rel=1e-3)
    # In free fall from rest, n semi-implicit Euler steps drop g·dt²·n(n+1)/2.
    api.SetThingPos(1, 0.0, 0.0, 1.0)
    api.SetThingSpeed(1, 0.0, 0.0, 0.0)
    for _ in range(100):
        sim.physics.step()
    assert api.GetThingPos(1).z == pytest.approx(1.0 - G * DT**2 * 100 * 101 / 2, abs=2e-4)

    assert api.DeleteThing("box") == 0
    assert api.DeleteThing("box") == -1
    assert api.GetThingsCount() == 2
    assert api.GetThingIndex("ball") == 0  # those after it moved down one index
    assert sim.world.thing_body(0) == sim.world.thing_body(api.GetThingIndex("ball"))
    api.SetThingColor(0, 0, 1, 2, 3)
    assert api.GetThingColor(0, 0) == TRGBAColor(1, 2, 3, 255)
    api.ClearThings()
    assert api.GetThingsCount() == 0


def test_a_resized_thing_keeps_its_place_and_motion(sim: Sim) -> None:
    api = sim.api
    api.AddThingBox("box", 0.5, 0.2, 0.3, 0.5, 0.1, 0.1, 0.1, 0x0000FF)
    api.SetThingSpeed(0, 0.0, 0.4, 0.0)
    api.SetThingSize(0, 0.2, 0.1, 0.05)
    _close(api.GetThingSize(0), (0.2, 0.1, 0.05))
    _close(api.GetThingPos(0), (0.2, 0.3, 0.5))
    _close(api.GetThingSpeed(0), (0.0, 0.4, 0.0))
    shape = pb.getCollisionShapeData(sim.world.thing_body(0), -1, physicsClientId=sim.world.client)
    assert shape[0][3] == pytest.approx((0.2, 0.1, 0.05))  # PyBullet's box: full extents
    assert api.GetThingColor(0, 0) == TRGBAColor(255, 0, 0, 255)


def test_relative_forces_turn_with_the_thing(sim: Sim) -> None:
    api = sim.api
    api.AddThingBox("box", 0.5, 0.0, 0.0, 1.0, 0.1, 0.1, 0.1, 0)
    api.SetThingRotationMat(0, rot_z(math.pi / 2))
    # 1 N along the box's +y (world −x) at 0.05 m along its +x (world +y): torque
    # (0, 0.05, 0) × (−1, 0, 0) = (0, 0, 0.05) N·m on Izz = m·(a² + b²)/12
    api.SetThingForceAtRelPos(0, 0.0, 1.0, 0.0, 0.05, 0.0, 0.0)
    sim.physics.step()
    izz = 0.5 * (0.1**2 + 0.1**2) / 12
    assert api.GetThingSpeed(0).x == pytest.approx(-1.0 * DT / 0.5, rel=1e-3)
    assert api.GetThingAngularVel(0).z == pytest.approx(0.05 * DT / izz, rel=1e-3)
    api.SetThingSpeed(0, 0.0, 0.0, 0.0)
    api.SetThingRelForce(0, 2.0, 0.0, 0.0)  # the box's +x is world +y
    sim.physics.step()
    assert api.GetThingSpeed(0).y == pytest.approx(2.0 * DT / 0.5, rel=1e-3)


def test_a_meshed_thing_is_drawn_as_its_mesh(sim: Sim, tmp_path) -> None:
    api = sim.api
    mesh = tmp_path / "tri.obj"
    mesh.write_text("v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nf 1 2 3\n")
    api.AddThingBox("box", 0.5, 0.0, 0.0, 1.0, 0.1, 0.1, 0.1, 0)
    api.SetThingSpeed(0, 0.1, 0.0, 0.0)
    api.MeshThing("box", str(mesh), "", 2.0, False)
    shapes = pb.getVisualShapeData(sim.world.thing_body(0), physicsClientId=sim.world.client)
    assert shapes[0][2] == pb.GEOM_MESH and shapes[0][3] == pytest.approx((2.0, 2.0, 2.0))
    _close(api.GetThingPos(0), (0.0, 0.0, 1.0))
    _close(api.GetThingSpeed(0), (0.1, 0.0, 0.0))
    api.MeshThing("nothing", str(mesh), "", 1.0, False)  # an unknown ID: nothing happens
    with pytest.raises(ScriptError, match="MeshThing"):
        api.MeshThing("box", str(tmp_path / "missing.obj"), "", 1.0, False)


def test_obstacles_are_found_moved_added_and_deleted(sim: Sim) -> None:
    api = sim.api
    name = sim.scene.obstacles[3].name
    assert api.GetObstacleIndex(name) == 3
    assert api.GetObstacleIndex(name.upper()) == -1
    api.SetObstaclePos(3, 0.5, -0.5, 0.2)
    _close(api.GetObstaclePos(3), (0.5, -0.5, 0.2))
    body = sim.world.obstacle_body_at(3)
    pos = pb.getBasePositionAndOrientation(body, physicsClientId=sim.world.client)[0]
    assert pos == pytest.approx((0.5, -0.5, 0.2))
    api.SetObstacleRotationMat(3, rot_z(math.pi / 2))
    assert api.GetObstacleRotMat(3) == pytest.approx(rot_z(math.pi / 2), abs=1e-6)
    _close(api.GetObstaclePos(3), (0.5, -0.5, 0.2))
    api.SetObstacleColor(3, 10, 200, 30)
    assert api.GetObstacleColor(3) == TRGBAColor(10, 200, 30, 255)

    count = len(sim.scene.obstacles)
    assert api.AddOBstacleBox("crate", 0.0, 0.0, 0.1, 0.2, 0.2, 0.2, 0x00FF00) == count
    assert api.GetObstacleColor(count) == TRGBAColor(0, 255, 0, 255)
    assert sim.world.obstacle_body_at(count) in sim.world.static_bodies()
    assert api.DeleteObstacle(name) == 3
    assert api.GetObstacleIndex("crate") == count - 1
    assert api.DeleteObstacle("nothing") == -1
    api.ClearObstacles()
    assert api.GetObstacleIndex("crate") == -1
    assert len(sim.world.static_bodies()) == 1  # the floor alone


def test_cartpole_builds_and_its_pendulum_falls(cartpole: Sim) -> None:
    api, world = cartpole.api, cartpole.world
    R = api.GetRobotIndex("InvPend")
    base, pend = api.GetSolidIndex(R, "Base"), api.GetSolidIndex(R, "Pend")
    slider = world.joint_link(R, "Slider")
    assert world.joint_link(R, "Pivot")[0] == slider[0]  # one multibody on the world
    start_base, start_pend = api.GetSolidPos(R, base), api.GetSolidPos(R, pend)
    upright = api.GetSolidRotMat(R, pend)
    # InvPend.xml, placed 0.1 m up: Base 1 kg at z = 0.3, Pend 0.1 kg at z = 0.82
    _close(api.GetRobotCenterOfMass(R), (0.0, 0.0, (1.0 * 0.3 + 0.1 * 0.82) / 1.1))
    # Pend turned +0.05 rad about y relative to Base: SimTwo's hinge angle measures body 1
    # (Base) relative to body 2 (Pend), −0.05.
    api.SetSolidRotationMat(R, pend, rot_y(0.05))
    pivot, _ = cartpole.physics.axis(R, 0)
    assert cartpole.physics.joint(pivot)[0] == pytest.approx(-0.05, abs=1e-6)
    for _ in range(25):  # 1 s: it falls to its stop at −15°
        cartpole.step()
    angle = cartpole.physics.joint(pivot)[0]
    assert -math.radians(15) - 0.01 < angle < -0.2
    # CartPole's own reset: every solid back where it started, at rest
    api.SetSolidPos(R, base, start_base.x, start_base.y, start_base.z)
    api.SetSolidPos(R, pend, start_pend.x, start_pend.y, start_pend.z)
    api.SetSolidRotationMat(R, pend, upright)
    for i in (base, pend):
        api.SetSolidAngularVel(R, i, 0.0, 0.0, 0.0)
        api.SetSolidLinearVel(R, i, 0.0, 0.0, 0.0)
    for axis in cartpole.physics.axes[R]:
        assert cartpole.physics.joint(axis) == pytest.approx((0.0, 0.0), abs=1e-6)
    _close(api.GetSolidPos(R, pend), (start_pend.x, start_pend.y, start_pend.z))


def test_a_robot_on_the_world_is_placed_with_its_anchor(cartpole: Sim) -> None:
    # CartPole's Base slides on the world: placing the robot (a render's set_robot_pose,
    # SimTwo's SetRobotPos) moves the slider's anchor with it.
    api, world = cartpole.api, cartpole.world
    R = api.GetRobotIndex("InvPend")
    start = world.start_pose(R)
    pose = scenes.Pose2D(start.x + 0.5, start.y - 0.2, start.theta + 0.3)
    world.set_robot_pose(R, pose)
    got = api.GetRobotPos2D(R)
    assert (got.x, got.y, got.angle) == pytest.approx((pose.x, pose.y, pose.theta), abs=1e-6)
    api.SetRobotPos(R, 0.25, 0.0, 0.0, 0.0)
    p0 = cartpole.scene.robots[R].origin
    _close(api.GetSolidPos(R, api.GetSolidIndex(R, "Base")), (p0[0] + 0.25, p0[1], p0[2]))
    for axis in cartpole.physics.axes[R]:
        assert cartpole.physics.joint(axis) == (0.0, 0.0)


@pytest.mark.parametrize("name", COMPATIBILITY)
def test_every_compatibility_scene_builds_and_steps(simtwo_scenes, name: str) -> None:
    scene = scenes.load(simtwo_scenes / name)
    with Sim(scene, image_size=SIZE) as s:
        s.step()
        assert s.time == pytest.approx(scene.environment.script_period)
        if scene.camera is not None:
            assert s.camera().shape == (SIZE[1], SIZE[0], 3)
        for R, robot in enumerate(scene.robots):
            for i in range(len(robot.solids)):
                assert all(map(math.isfinite, vars(s.api.GetSolidPos(R, i)).values()))


def test_frictions_are_set_in_one_place_and_kept_by_a_rebuild(tmp_path) -> None:
    # A scene thing with <surface mu='0.4'> and one without (SimTwo's default 0.95); the
    # static world 1 (PyBullet multiplies a contact's two); a rebuilt thing keeps its mu.
    (tmp_path / "scene.xml").write_text("<scene><things file='t.xml'/></scene>")
    (tmp_path / "t.xml").write_text("""<things>
  <cuboid><ID value='a'/><size x='0.1' y='0.1' z='0.1'/><pos x='0' y='0' z='0.05'/>
    <surface mu='0.4'/></cuboid>
  <cuboid><ID value='b'/><size x='0.1' y='0.1' z='0.1'/><pos x='1' y='0' z='0.05'/></cuboid>
</things>""")
    with Sim(scenes.load(tmp_path), image_size=SIZE) as s:
        api, world = s.api, s.world

        def mu(body: int) -> float:
            return pb.getDynamicsInfo(body, -1, physicsClientId=world.client)[1]

        assert [mu(world.thing_body(T)) for T in (0, 1)] == pytest.approx([0.4, 0.95])
        assert mu(world.static_bodies()[0]) == pytest.approx(1.0)
        api.SetThingSurfaceMu(1, 0.2, 0.0)
        api.SetThingSize(1, 0.2, 0.2, 0.2)
        assert mu(world.thing_body(1)) == pytest.approx(0.2)
        T = api.AddThingBox("c", 0.5, 2.0, 0.0, 0.05, 0.1, 0.1, 0.1, 0)
        assert mu(world.thing_body(T)) == pytest.approx(0.95)
        api.AddOBstacleBox("wall", 0.0, 2.0, 0.5, 0.1, 1.0, 1.0, 0)
        assert mu(world.static_bodies()[-1]) == pytest.approx(1.0)


def test_sizes_and_rgb24_colours_as_simtwo_reads_them() -> None:
    # TSolid.SetSize(x, y, z): box edges; cylinder radius x, length z; sphere radius x; and
    # GetSize reports (radius, radius, length) and the radius thrice.
    assert sized("cylinder", 0.1, 9.0, 0.3).size == (0.2, 0.2, 0.3)
    _close(shape_size(sized("cylinder", 0.1, 9.0, 0.3)), (0.1, 0.1, 0.3))
    _close(shape_size(sized("sphere", 0.25, 9.0, 9.0)), (0.25, 0.25, 0.25))
    _close(shape_size(sized("cuboid", 0.1, 0.2, 0.3)), (0.1, 0.2, 0.3))
    assert rgb24_rgba(0x0080FF) == (1.0, 128 / 255, 0.0, 1.0)  # $BBGGRR: red in the low byte
