"""Every SimTwo scene folder of the compatibility suite loads as spec §5 describes it."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import scenes


def _warnings(scene: scenes.Scene) -> list[tuple[str, str, int | None]]:
    return [(w.kind, w.file, w.line) for w in scene.warnings]


def test_pro2022(pro2022: scenes.Scene) -> None:
    s = pro2022
    assert [r.name for r in s.robots] == ["AGV", "Part1", "Part2", "Part3", "Part4"]
    assert len(s.obstacles) == 41
    groups = {o.group for o in s.obstacles}
    assert groups == {
        "field", "incoming_whareouse_", "output_whareouse_", "Machines_A_", "Machines_B_"
    }  # fmt: skip
    agv = s.robot("AGV")
    assert [b.name for b in agv.solids] == ["BasePlate", "WheelLeft", "WheelRight"]
    assert [b.name for b in agv.shells] == ["camera", "Solenoid", "slide pad"]
    assert agv.axes == (("LeftAxis", 0), ("RightAxis", 0))
    assert [x.name for x in agv.sensors] == [
        "Line0", "Line1", "Line2", "Line3", "Line4", "solenoid1", "MicroSwitch"
    ]  # fmt: skip
    assert s.camera is not None and s.camera.robot == 0 and s.camera.focal_length == 30
    assert s.warnings == ()
    # Constants: expressions and const-from-const, plus those the obstacle files add.
    assert s.constants["MACHINE_POS_X"] == pytest.approx(0.3475)
    assert s.constants["PART_POS_X"] == pytest.approx(0.47)
    assert s.constants["MARKER_SIZE"] == pytest.approx(0.055)
    assert s.environment.light_position == (-1.2, -2.6, 7.5)
    assert s.environment.script_period == pytest.approx(0.04)
    assert s.environment.shadows and s.environment.sky_dome


def test_pro2022_joints(pro2022: scenes.Scene) -> None:
    agv = pro2022.robot("AGV")
    left = agv.joints[0]
    assert (left.type, left.body1, left.body2) == ("Hinge", "WheelLeft", "BasePlate")
    assert left.axis == pytest.approx((-1.0, 0.0, 0.0), abs=1e-12)  # robot y, turned 90°
    d = left.drive
    assert (d.motor.ri, d.motor.li, d.motor.ki, d.motor.vmax, d.motor.imax) == (
        6.1, 3.4e-3, 0.2585, 8.2, 3.0
    )  # fmt: skip
    assert (d.gear_ratio, d.friction_bv, d.friction_fc, d.encoder_ppr) == (1, 0.0012, 0.0169, 360)
    assert d.controller.mode == "pidspeed" and not d.controller.active
    assert d.controller.period == pytest.approx(0.010)
    assert d.controller.kf == pytest.approx(0.05)


def test_lite2022(simtwo_scenes: Path) -> None:
    s = scenes.load(simtwo_scenes / "RobotFactoryLite2022")
    assert s.camera is None and s.markers == ()
    agv = s.robot("AGV")
    assert agv.axes == (("RightAxis", 0), ("LeftAxis", 0))  # the other way round
    assert agv.joints[0].drive.encoder_ppr == 3840
    assert len(s.obstacles) == 20
    # 12 track lines; 9 of them carry a clone (hv-flipped copy): 21 shapes.
    assert len(s.tracks) == 21
    sheet = s.tracks[0]
    assert sheet.color == (1.0, 1.0, 1.0, 1.0) and sheet.tags == ("white",)
    # rgb24='0000FF' is red: SimTwo reads $BBGGRR.
    assert s.tracks[1].color[:3] == (1.0, 0.0, 0.0)
    assert s.warnings == ()


def test_base(simtwo_scenes: Path) -> None:
    s = scenes.load(simtwo_scenes / "base")
    classic = s.robot("Classic")
    assert [b.name for b in classic.solids] == ["1", "W0", "W1", "W2"]
    assert [w.omni for w in classic.wheels] == [False, False, True]
    assert [j.drive.motor.active for j in classic.joints] == [True, True, False]
    # Wheel at azimuth -90°: at (0, -0.09, r) from the body, hinged about (-cos a, -sin a, 0).
    w0 = classic.solid("W0")
    assert w0.pose.position == pytest.approx((0.0, -1.09, 0.04), abs=1e-9)
    assert classic.joints[0].axis == pytest.approx((0.0, 1.0, 0.0), abs=1e-9)
    assert classic.joints[0].drive.controller.period == pytest.approx(0.010)
    belt = s.robot("Conveyor Belt")
    assert belt.main_body.kind == "belt"
    assert belt.main_body.look.texture.path.name == "ConveyorBelt256.jpg"
    assert [t.name for t in s.things] == ["Ball", "T1", "T2", "T3", "C1"]
    assert len(s.obstacles) == 4
    assert _warnings(s) == [("missing-file", "scene.xml", 26)]
    assert "track.xml" in s.warnings[0].message


def test_default_missing_robot_is_a_warning(simtwo_scenes: Path) -> None:
    s = scenes.load(simtwo_scenes / "default")
    # Omni3.xml is missing, so robot 0 is the belt (SimTwo counts loaded robots only).
    assert [r.name for r in s.robots] == ["belt"]
    assert _warnings(s) == [("missing-file", "scene.xml", 4)]
    assert "Omni3.xml" in s.warnings[0].message
    # <arg belt_length> keeps its default: the scene's <noconst> is disabled.
    assert s.robots[0].main_body.shape.size[0] == pytest.approx(1.5)
    # The things element's <defines> reach the things file.
    assert s.things[0].shape.size == pytest.approx((0.2, 0.2, 0.2))
    assert [x.kind for x in s.sensors] == ["inductive", "IRSharp", "ranger2d"]
    ranger = s.sensors[2]
    # Two <beam> children combine: length from the first, angle and rays from the second.
    assert ranger.beam.length == 1 and ranger.beam.rays == 768
    assert ranger.beam.angle == pytest.approx(math.radians(270))
    assert ranger.noise is not None and ranger.noise["stdev"] == pytest.approx(0.002)
    assert len(s.tracks) == 6 and {t.kind for t in s.tracks} == {"arc"}


def test_cartpole(simtwo_scenes: Path) -> None:
    s = scenes.load(simtwo_scenes / "CartPole")
    assert [r.name for r in s.robots] == ["InvPend", "Camera"]
    pend = s.robot("InvPend")
    pivot, slider = pend.joints
    assert pivot.type == "Hinge" and pivot.limits == pytest.approx(
        (math.radians(-15), math.radians(15))
    )
    assert slider.type == "Slider" and slider.body2 is None and slider.limits == (-1.4, 1.4)
    assert pend.solid("Pend").shape.size == pytest.approx((0.02, 0.02, 1.0))
    assert s.camera is not None and s.camera.robot == 1  # the last camera loaded wins
    assert len(s.obstacles) == 1  # the others are commented out
    assert sorted(w.message for w in s.warnings) == sorted(
        ["<things> file 'things.xml' not found", "<track> file 'track.xml' not found"]
    )
    assert all(w.kind == "missing-file" and w.file == "scene.xml" for w in s.warnings)


@pytest.mark.parametrize("name", ["RobotFactoryPro2022", "RobotFactoryLite2022", "base", "default",
                                  "CartPole"])  # fmt: skip
def test_every_scene_builds_a_world(simtwo_scenes: Path, name: str) -> None:
    scene = scenes.load(simtwo_scenes / name)
    with scenes.World(scene, width=64, height=48) as world:
        assert len(world.static_bodies()) + sum(len(r.solids) for r in scene.robots) > 1
        for i, robot in enumerate(scene.robots):
            bodies = world.robot_bodies(i)
            assert bool(bodies) == bool(robot.solids), robot.name
            for solid in robot.solids:  # every solid is a part of one of its robot's bodies
                assert world.solid_link(i, solid.name)[0] in bodies, (robot.name, solid.name)
        if scene.camera is not None:
            image = world.render()
            assert image.shape == (48, 64, 3) and image.dtype.name == "uint8"
