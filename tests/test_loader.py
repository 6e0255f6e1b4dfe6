"""The loader's rules, each on a small scene written for the purpose (spec §1–§2)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from helpers import BAD_TEXTURES, write

import scenes
from scenes import xmlfiles
from scenes.transforms import rot_x, rot_z, rotation

BOX_ROBOT = """<?xml version="1.0" ?>
<robot>
  <defines><const name='local_len' value='scene_len * 2'/></defines>
  <solids>
    <cuboid>
      <ID value='Body'/>
      <mass value='1'/>
      <size x='local_len' y='0.1' z='0.02'/>
      <pos x='0' y='0' z='0.05'/>
    </cuboid>
  </solids>
</robot>
"""


def test_defines_scoping(tmp_path: Path) -> None:
    write(
        tmp_path,
        scene__xml="""<scene>
  <defines><const name='scene_len' value='0.1'/></defines>
  <robot><ID name='R'/><body file='robot.xml'/></robot>
  <obstacles file='obst.xml'/>
  <obstacle><body file='obst2.xml'/></obstacle>
</scene>""",
        robot__xml=BOX_ROBOT,
        obst__xml="""<obstacles>
  <defines><const name='leaky' value='0.3'/></defines>
  <cuboid><ID value='a'/><size x='LOCAL_LEN' y='1' z='1'/></cuboid>
</obstacles>""",
        obst2__xml="<obstacles><cuboid><ID value='b'/><size x='Leaky'/></cuboid></obstacles>",
    )
    s = scenes.load(tmp_path)
    assert s.robots[0].main_body.shape.size[0] == pytest.approx(0.2)  # scene const reaches it
    a, b = s.obstacles
    # Robot-file constants never leak out: LOCAL_LEN is unknown, x falls back to 1.
    assert a.shape.size[0] == 1.0
    assert b.shape.size[0] == pytest.approx(0.3)  # obstacle-file constants do leak
    assert "LOCAL_LEN" not in s.constants and s.constants["LEAKY"] == 0.3
    [w] = s.warnings
    assert (w.kind, w.file, w.line) == ("expression", "obst.xml", 3)
    assert "unknown constant 'LOCAL_LEN'" in w.message and "size x='LOCAL_LEN'" in w.message


def test_arg_is_a_default_the_scene_can_preempt(tmp_path: Path) -> None:
    robot = BOX_ROBOT.replace(
        "<const name='local_len' value='scene_len * 2'/>", "<arg name='local_len' value='0.5'/>"
    )
    write(
        tmp_path,
        scene__xml="""<scene>
  <robot><ID name='A'/><body file='robot.xml'/></robot>
  <robot><ID name='B'/><defines><const name='local_len' value='0.25'/></defines>
    <body file='robot.xml'/></robot>
  <robot><ID name='C'/><body file='robot.xml'/></robot>
</scene>""",
        robot__xml=robot,
    )
    s = scenes.load(tmp_path)
    # A: the arg's default. B: the robot element's defines (global) come first. C: still
    # defined globally after B, as in SimTwo.
    assert [r.main_body.shape.size[0] for r in s.robots] == [0.5, 0.25, 0.25]


def test_const_quirks_and_overrides(tmp_path: Path) -> None:
    write(
        tmp_path,
        scene__xml="""<scene>
  <defines>
    <const name='a' value='1'/>
    <const name='a' value='a + 1'/>
    <const value='5'/>
    <const name='b'/>
    <const name='c' value='1/0'/>
  </defines>
</scene>""",
    )
    s = scenes.load(tmp_path)
    # A later <const> overrides; one without a name re-uses the previous name; one without a
    # value, or whose value fails, takes the previous value.
    assert s.constants == {"A": 5.0, "B": 5.0, "C": 5.0}
    assert [(w.kind, w.line) for w in s.warnings] == [("expression", 7)]


def test_failed_expression_takes_the_default_and_warns(tmp_path: Path) -> None:
    write(
        tmp_path,
        scene__xml="<scene>\n<obstacles file='o.xml'/>\n</scene>",
        o__xml="""<obstacles>
  <cuboid>
    <size x='0.5' y='2 ^ 3' z='pi'/>
    <pos x='pi()' y='.5' z='1.'/>
  </cuboid>
</obstacles>""",
    )
    s = scenes.load(tmp_path)
    ob = s.obstacles[0]
    assert ob.shape.size == (0.5, 1.0, 1.0)
    assert ob.pose.position == pytest.approx((math.pi, 0.5, 0.0))
    assert [(w.kind, w.file, w.line) for w in s.warnings] == [("expression", "o.xml", 3)] * 2 + [
        ("expression", "o.xml", 4)
    ]
    with pytest.raises(scenes.SceneError, match=r"o\.xml:3: \[Expression error\]"):
        scenes.load(tmp_path, strict=True)


def test_expressions_nested_past_the_stack_are_expression_errors(tmp_path: Path) -> None:
    deep, long = "(" * 2000 + "1" + ")" * 2000, "+".join(["1"] * 5000)
    write(
        tmp_path,
        scene__xml="<scene>\n<obstacles file='o.xml'/>\n</scene>",
        o__xml=f"""<obstacles>
  <cuboid>
    <size x='{deep}' y='{long}' z='0.5'/>
  </cuboid>
</obstacles>""",
    )
    s = scenes.load(tmp_path)
    assert s.obstacles[0].shape.size == (1.0, 1.0, 0.5)  # SimTwo's defaults, as for any error
    assert [(w.kind, w.file, w.line) for w in s.warnings] == [("expression", "o.xml", 3)] * 2
    assert all("nested too deeply" in w.message for w in s.warnings)


def test_obstacle_groups_rotate_as_simtwo_does(tmp_path: Path) -> None:
    write(
        tmp_path,
        scene__xml="""<scene>
  <obstacle><ID name='g_'/><pos x='1' y='2' z='0'/><rot_deg x='0' y='0' z='90'/>
    <body file='o.xml'/></obstacle>
</scene>""",
        o__xml="""<obstacles>
  <cuboid><ID value='plate'/><size x='0.1' y='0.2' z='0.01'/>
    <pos x='0.5' y='0' z='0.1'/><rot_deg x='90' y='0' z='0'/></cuboid>
  <cylinder><radius value='0.3'/><size z='0.2'/><pos x='0.04' y='0' z='0'/></cylinder>
</obstacles>""",
    )
    plate, cyl = scenes.load(tmp_path).obstacles
    assert plate.name == "g_plate"
    # Position: R_o·p_l + p_o. Rotation: R_l·R_o, the reverse of the usual order.
    assert plate.pose.position == pytest.approx((1.0, 2.5, 0.1))
    expected = rot_x(math.pi / 2) @ rot_z(math.pi / 2)
    np.testing.assert_allclose(rotation(plate.pose), expected, atol=1e-12)
    assert not np.allclose(rotation(plate.pose), rot_z(math.pi / 2) @ rot_x(math.pi / 2))
    # An obstacle cylinder is max(radius, size x) wide: 1 m with the default size x.
    assert cyl.shape.size == pytest.approx((2.0, 2.0, 0.2))
    assert cyl.name == "g_Obstacle at (0.0, 0.0, 0.0)"


SHELL_ROBOT = """<robot>
  <solids>
    <cuboid><ID value='Base'/><mass value='1'/><size x='0.2' y='0.1' z='0.02'/>
      <pos x='0.1' y='0' z='0.05'/></cuboid>
    <cylinder><ID value='Wheel'/><mass value='0.1'/><size x='0.03' z='0.01'/>
      <pos x='0.1' y='0.07' z='0.03'/><rot_deg x='90' y='0' z='0'/></cylinder>
  </solids>
  <shells>
    <camera><ID value='cam'/><size x='0.01' y='0.01' z='0.01'/><pos x='0.05' y='0' z='0.1'/>
      <rot_deg x='90' y='0' z='-90'/><focal length='40'/></camera>
    <sphere><ID value='weight'/><mass value='1'/><radius value='0.01'/>
      <pos x='-0.1' y='0' z='0'/></sphere>
    <cuboid><ID value='after'/><size x='0.01' y='0.01' z='0.01'/><pos x='0' y='0' z='0'/></cuboid>
  </shells>
  <articulations>
    <joint><ID value='axle'/><type value='Hinge'/><connect B1='Wheel' B2='Base'/>
      <pos x='0.1' y='0' z='0.03'/><axis x='0' y='1' z='0'/></joint>
  </articulations>
</robot>"""


def test_robot_placement_and_centre_of_mass_shift(tmp_path: Path) -> None:
    write(
        tmp_path,
        scene__xml="""<scene><robot><pos x='1' y='0' z='0'/><rot_deg x='30' y='0' z='90'/>
  <body file='Bot.XML'/></robot></scene>""",
        bot__xml=SHELL_ROBOT,  # the scene says Bot.XML: names are matched without case
    )
    s = scenes.load(tmp_path)
    r = s.robots[0]
    assert r.name == "robot0"  # SimTwo's default ID
    # The 1 kg shell at x = -0.1 moves the body origin to the centre of mass: -0.05 in x.
    p0 = np.array([0.05, 0.0, 0.05])
    assert r.origin == pytest.approx(tuple(p0))
    base, wheel = r.solids
    assert base.shape_offset == pytest.approx((0.05, 0.0, 0.0))
    # Main body ends at P0 + pos; rot_deg x is ignored; everything turns about the main body.
    assert base.pose.position == pytest.approx((1.05, 0.0, 0.05))
    np.testing.assert_allclose(rotation(base.pose), rot_z(math.pi / 2), atol=1e-12)
    assert wheel.pose.position == pytest.approx((1.05 - 0.07, 0.05, 0.03))
    np.testing.assert_allclose(
        rotation(wheel.pose), rot_z(math.pi / 2) @ rot_x(math.pi / 2), atol=1e-12
    )
    shells = {sh.name: sh for sh in r.shells}
    # Shells before the shift keep their place (so move in the new frame); later ones are
    # given relative to the new origin.
    assert shells["cam"].pose.position == pytest.approx((0.1, 0.0, 0.1))  # 0.05 from -0.05
    assert shells["weight"].pose.position == pytest.approx((-0.05, 0.0, 0.0))
    assert shells["after"].pose.position == (0.0, 0.0, 0.0)
    assert s.camera is not None and s.camera.focal_length == 40
    [axle] = r.joints
    assert axle.anchor == pytest.approx((1.05, 0.05, 0.03))
    assert axle.axis == pytest.approx((-1.0, 0.0, 0.0), abs=1e-12)
    assert scenes.start_pose(r) == scenes.Pose2D(1.05, 0.0, pytest.approx(math.pi / 2))


def test_set_robot_pos_and_poses_at(tmp_path: Path) -> None:
    write(tmp_path, scene__xml="<scene><robot><body file='bot.xml'/></robot></scene>",
          bot__xml=SHELL_ROBOT)  # fmt: skip
    r = scenes.load(tmp_path).robots[0]
    # SetRobotPos: main body to P0 + (x, y, z), rotated about itself.
    poses = scenes.set_robot_pos(r, 0.5, -0.5, 0.0, math.pi)
    assert poses[0].position == pytest.approx((0.55, -0.5, 0.05))
    assert poses[1].position == pytest.approx((0.5, -0.57, 0.03))
    # poses_at: GetRobotPos2D afterwards reports exactly the pose asked for.
    target = scenes.Pose2D(0.3, 0.2, -2.0)
    main = scenes.poses_at(r, target)[0]
    assert main.position[:2] == pytest.approx((0.3, 0.2))
    np.testing.assert_allclose(rotation(main), rot_z(-2.0), atol=1e-12)


def test_unknown_tags_and_missing_files_are_warnings(tmp_path: Path) -> None:
    write(
        tmp_path,
        scene__xml="""<?xml version="1.0" ?>
<scene>
  <noobstacles file='o.xml'/>
  <robot><body file='bot.xml'/></robot>
  <robot><body file='ghost.xml'/></robot>
  <things file='nothing.xml'/>
</scene>""",
        bot__xml=SHELL_ROBOT.replace("<shells>", "<nshells/><shells>"),
    )
    s = scenes.load(tmp_path)
    got = [(w.kind, w.file, w.line) for w in s.warnings]
    assert got == [
        ("unknown-tag", "scene.xml", 3),
        ("unknown-tag", "bot.xml", 8),
        ("missing-file", "scene.xml", 5),
        ("missing-file", "scene.xml", 6),
    ]
    assert str(s.warnings[0]) == "scene.xml:3: Tag <noobstacles> not recognised"
    assert len(s.robots) == 1


def test_tolerated_xml_quirks(tmp_path: Path) -> None:
    # A blank line before the declaration and '--' inside comments, as SimTwo accepts.
    write(
        tmp_path,
        scene__xml="\n\n<?xml version='1.0' ?>\n<scene>\n<!-------->\n<!-- a -- b -->\n"
        "<bogus/>\n</scene>\n",
    )
    s = scenes.load(tmp_path)
    assert [(w.file, w.line) for w in s.warnings] == [("scene.xml", 7)]


def test_malformed_xml_names_file_and_line(tmp_path: Path) -> None:
    (tmp_path / "scene.xml").write_text("<scene>\n  <robot>\n</scene>\n")
    with pytest.raises(scenes.SceneError, match=r"scene\.xml:3: malformed XML"):
        scenes.load(tmp_path)


def test_malformed_included_file_names_that_file(tmp_path: Path) -> None:
    write(
        tmp_path,
        scene__xml="<scene>\n<obstacles file='o.xml'/>\n</scene>",
        o__xml="<obstacles>\n<cuboid>\n<size x='1' y='1' z='1'>\n</cuboid>\n</obstacles>",
    )
    with pytest.raises(scenes.SceneError, match=r"o\.xml:4: malformed XML"):
        scenes.load(tmp_path)


def test_folder_without_scene_xml(tmp_path: Path) -> None:
    with pytest.raises(scenes.SceneError, match=r"has no scene\.xml"):
        scenes.load(tmp_path)
    with pytest.raises(scenes.SceneError, match="no such scene"):
        scenes.load(tmp_path / "nope")


def test_root_element_must_be_scene(tmp_path: Path) -> None:
    write(tmp_path, scene__xml="<robot/>")
    with pytest.raises(scenes.SceneError, match=r"scene\.xml:1: root element is <robot>"):
        scenes.load(tmp_path)


BILLION_LAUGHS = """<?xml version="1.0"?>
<!DOCTYPE lolz [
 <!ENTITY lol "lol">
 <!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
 <!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">
 <!ENTITY lol4 "&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;">
 <!ENTITY lol5 "&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;">
 <!ENTITY lol6 "&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;">
 <!ENTITY lol7 "&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;">
 <!ENTITY lol8 "&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;">
 <!ENTITY lol9 "&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;">
]>
<scene><defines><const name='&lol9;' value='1'/></defines></scene>
"""


def test_billion_laughs_is_refused_before_parsing(tmp_path: Path, monkeypatch) -> None:
    write(tmp_path, scene__xml=BILLION_LAUGHS)

    def parse(*args, **kwargs):
        raise AssertionError("the document reached the XML parser")

    monkeypatch.setattr(xmlfiles.etree, "fromstring", parse)  # nothing gets expanded
    with pytest.raises(scenes.SceneError, match=r"scene\.xml:2: DTDs are not allowed"):
        scenes.load(tmp_path)


def test_external_entities_are_refused(tmp_path: Path) -> None:
    (tmp_path / "secret.txt").write_text("secret")
    write(
        tmp_path,
        scene__xml='<?xml version="1.0"?>\n<!DOCTYPE s [<!ENTITY x SYSTEM "secret.txt">]>\n'
        "<scene><robot><ID name='&x;'/></robot></scene>",
    )
    with pytest.raises(scenes.SceneError, match="DTDs are not allowed"):
        scenes.load(tmp_path)


def test_unknown_expression_names_fall_back(tmp_path: Path) -> None:
    write(
        tmp_path,
        scene__xml="""<scene><robot><pos x='nowhere' y='0.5*HALF' z='0'/>
  <body file='bot.xml'/></robot></scene>""",
        bot__xml=SHELL_ROBOT,
    )
    s = scenes.load(tmp_path)
    assert s.robots[0].placement == (0.0, 0.0, 0.0)
    assert [w.kind for w in s.warnings] == ["expression", "expression"]
    assert "unknown constant 'nowhere'" in s.warnings[0].message


def test_missing_texture_is_a_warning(tmp_path: Path) -> None:
    write(tmp_path, scene__xml="<scene><obstacles file='o.xml'/></scene>", o__xml=BAD_TEXTURES)
    (tmp_path / "broken.png").write_bytes(b"\x89PNG not really")
    s = scenes.load(tmp_path)
    assert [(w.kind, w.file, w.line) for w in s.warnings] == [
        ("missing-file", "o.xml", 2),
        ("missing-file", "o.xml", 4),
    ]
    assert "gone.png" in s.warnings[0].message and "cannot be decoded" in s.warnings[1].message
    assert all(o.look.texture.path is None for o in s.obstacles)


def test_load_string_resolves_files_in_the_folder(tmp_path: Path) -> None:
    write(tmp_path, bot__xml=SHELL_ROBOT)
    s = scenes.load_string("<scene><robot><body file='bot.xml'/></robot></scene>", tmp_path)
    assert len(s.robots) == 1 and s.warnings == ()


def test_content_hash_follows_included_files(tmp_path: Path) -> None:
    write(tmp_path, scene__xml="<scene><robot><body file='bot.xml'/></robot></scene>",
          bot__xml=SHELL_ROBOT)  # fmt: skip
    first = scenes.load(tmp_path).content_hash
    assert scenes.load(tmp_path).content_hash == first
    write(tmp_path, bot__xml=SHELL_ROBOT.replace("0.2", "0.3"))
    assert scenes.load(tmp_path).content_hash != first


def test_ray_sensors_use_simtwos_ray_rotation(simtwo_scenes: Path) -> None:
    # default/sensors.xml: IRSharp with rot_deg 0/45/-90 points along -y (Rx·Ry·Rz·Ry(90°)).
    sharp = scenes.load(simtwo_scenes / "default").sensors[1]
    assert sharp.name == "Sharp80"
    np.testing.assert_allclose(rotation(sharp.pose)[:, 2], (0, -1, 0), atol=1e-12)


JOINT_ROBOT = """<robot>
  <kind value='Camera'/>
  <solids>
    <cuboid><ID value='Base'/><size x='0.2' y='0.1' z='0.02'/>
      <pos x='0.3' y='0.2' z='0.05'/></cuboid>
    <cuboid><ID value='Arm'/><size x='0.1' y='0.02' z='0.02'/>
      <pos x='0.3' y='0.2' z='0.2'/></cuboid>
  </solids>
  <wheels><wheel><axis angle='0'/><tyre radius='0.05' centerdist='0.1'/></wheel></wheels>
  <articulations>
    <default><draw radius='0.005' rgb24='0000FF'/></default>
    <joint><ID value='j1'/><type value='Hinge'/><connect B1='world' B2='Arm'/><draw height='0.2'/>
      <limits Min='-400' Max='30'/></joint>
    <joint><ID value='j2'/><type value='Hinge'/><connect B1='Arm' B2='Base'/>
      <limits Min='-400' Max='400'/></joint>
  </articulations>
</robot>"""


def test_wheels_joints_and_draw_follow_simtwo(tmp_path: Path) -> None:
    write(
        tmp_path,
        scene__xml="<scene><robot><body file='r.xml'/></robot></scene>",
        r__xml=JOINT_ROBOT,
    )
    r = scenes.load(tmp_path).robots[0]
    # <wheels>: (d·cos a, d·sin a, radius) in the robot file's frame, not around the body.
    assert r.solid("W0").pose.position == pytest.approx((0.1, 0.0, 0.05))
    j1, j2 = (j for j in r.joints if j.name in ("j1", "j2"))
    # The named solid is body 1, the world body 2, whichever way the XML writes it.
    assert (j1.body1, j1.body2) == ("Arm", None)
    # A joint's <draw> updates the defaults attribute by attribute: red, 5 mm, 0.2 m tall.
    assert j1.draw == (0.005, 0.2, (1.0, 0.0, 0.0, 1.0))
    # Each hinge stop beyond ±180° is dropped on its own.
    assert j1.limits == (-math.inf, pytest.approx(math.radians(30)))
    assert j2.limits is None
    assert r.kind == ""  # only omni3, omni4, wheelchair, humanoid and belt are kept


def test_degenerate_values_warn_and_do_not_crash(tmp_path: Path) -> None:
    long_name = "x" * 300 + ".xml"
    write(
        tmp_path,
        scene__xml=f"""\ufeff
<?xml version="1.0"?>
<scene>
  <obstacles file='o.xml'/>
  <obstacles file='{long_name}'/>
</scene>""",
        o__xml="""<obstacles>
  <sphere><ID value='dot'/><size radius='0.05'/></sphere>
  <cuboid><ID value='tile'/><size x='0.1' y='0.1' z='0.01'/>
    <color_rgb r='1_0' g='٣' b='20'/><texture name='t.png' scale='0'/></cuboid>
</obstacles>""",
    )
    import cv2

    cv2.imwrite(str(tmp_path / "t.png"), np.full((8, 8, 3), 255, np.uint8))
    s = scenes.load(tmp_path)
    dot, tile = s.obstacles
    assert dot.shape.size == (0.0, 0.0, 0.0)  # SimTwo's obstacle spheres read <radius> only
    assert tile.look.color[:3] == (128 / 255, 128 / 255, 20 / 255)  # not integers: defaults
    kinds = [(w.kind, w.line) for w in s.warnings]
    assert kinds == [("ignored", 2), ("expression", 4), ("expression", 4), ("missing-file", 5)]


def test_bad_config_values_are_warnings(tmp_path: Path) -> None:
    write(
        tmp_path,
        scene__xml="<scene/>",
        params__cfg="Light.Position\t0\t0\t0\nFloor.Diffuse.Color\tnan\t0\t0\n",
        config_Params__ini="[Config]\nEditUDPPort_Text=inf\nEditScriptPeriod_Text=-3\n",
    )
    s = scenes.load(tmp_path)
    assert s.environment == scenes.Environment()  # SimTwo's form defaults stay
    assert [w.file for w in s.warnings] == ["params.cfg", "params.cfg", "config_Params.ini",
                                            "config_Params.ini"]  # fmt: skip


MODE_ROBOT = """<robot><solids>
  <cuboid><ID value='Base'/><size x='0.2' y='0.2' z='0.1'/><pos x='0' y='0' z='0.05'/></cuboid>
  <cylinder><ID value='Disc'/><size x='0.05' y='0.05' z='0.02'/><pos x='0' y='0' z='0.2'/>
  </cylinder></solids><articulations>{joints}</articulations></robot>"""
MODE_JOINT = """<joint><ID value='J{i}'/><type value='Hinge'/><connect B1='Disc' B2='Base'/>
  <pos x='0' y='0' z='0.2'/><axis x='0' y='0' z='1'/>{controllers}</joint>"""


def test_controller_modes_are_read_as_simtwo_compares_them(tmp_path: Path) -> None:
    # Viewer.pas compares <controller mode> as written with pidspeed, pidposition and state;
    # any other name (SetMotorControllerMode's StateFeedback, another case) keeps the mode
    # the joint had, and a <controller> without a mode resets it to pidspeed.
    cases = [
        ("<controller mode='state'/>", "state"),
        ("<controller mode='pidposition'/><controller mode='StateFeedback'/>", "pidposition"),
        ("<controller mode='PIDPosition'/>", "pidspeed"),
        ("<controller mode='state'/><controller/>", "pidspeed"),
        # a hinge's second-axis controller is <controller2>: not this axis'
        ("<controller mode='state'/><controller2 mode='pidposition'/>", "state"),
    ]
    joints = "".join(MODE_JOINT.format(i=i, controllers=c) for i, (c, _) in enumerate(cases))
    write(tmp_path, scene__xml="<scene><robot><body file='r.xml'/></robot></scene>",
          r__xml=MODE_ROBOT.format(joints=joints))  # fmt: skip
    s = scenes.load(tmp_path)
    modes = [j.drive.controller.mode for j in s.robots[0].joints]
    assert modes == [mode for _, mode in cases]
    assert [w.line for w in s.warnings] == [6, 7]  # StateFeedback, PIDPosition
    assert all("keeps mode" in w.message for w in s.warnings)
