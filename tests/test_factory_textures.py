"""Tests of the bundled RobotAtFactory 4.0 scene: its textures, its files and its scene model.

The textures are checked against the generator (scenes/factory_textures.py); the geometry is
checked on the scene model that `scenes.load` reads from the folder, against the RobotAtFactory
layout of spec §6 (with this scene's file and obstacle names). World frame: origin at the field
centre, z up; metres, radians, seconds.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest
from lxml import etree

import scenes
from scenes import factory_textures as ft
from scenes.model import Controller, Drive, Environment, Motor, Obstacle, Robot
from scenes.placement import camera_start_pose
from scenes.transforms import rot_ray, rot_x, rot_xyz, rot_y, rot_z, rotation

SCENE = scenes.BUNDLED_SCENE
XML_FILES = ("scene.xml", "field.xml", "agv.xml", "part.xml", "warehouse_in.xml",
             "warehouse_out.xml", "machine_a.xml", "machine_b.xml")  # fmt: skip

X, Y, Z = np.eye(3)
DEG = math.pi / 180
WALL_BLUE = (30 / 255, 144 / 255, 1.0, 1.0)
WHITE = (1.0, 1.0, 1.0, 1.0)


@pytest.fixture(scope="module")
def scene() -> scenes.Scene:
    return scenes.load(scenes.BUNDLED_SCENE)


def rgba(r: int, g: int, b: int) -> tuple[float, float, float, float]:
    """An XML ``color_rgb`` (0..255) as the model's RGBA in [0, 1]."""
    return (r / 255, g / 255, b / 255, 1.0)


def world_box(obstacle: Obstacle) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper world corners of an axis-aligned obstacle (world extents |R|·size)."""
    centre = np.asarray(obstacle.pose.position)
    half = np.abs(rotation(obstacle.pose)) @ np.asarray(obstacle.shape.size) / 2
    return centre - half, centre + half


def in_body_frame(pose: scenes.Pose3D, point) -> np.ndarray:
    """A world point expressed in the frame of `pose`."""
    return rotation(pose).T @ (np.asarray(point, dtype=float) - np.asarray(pose.position))


# ---------------------------------------------------------------------------------------------
# Files


def parse_xml(name: str) -> etree._Element:
    """Parse one scene file with a strict parser (our own files must be well-formed)."""
    parser = etree.XMLParser(remove_comments=True, recover=False, resolve_entities=False)
    return etree.parse(str(SCENE / name), parser).getroot()


@pytest.mark.parametrize("name", XML_FILES)
def test_xml_is_strictly_well_formed(name: str) -> None:
    root = parse_xml(name)
    expected_root = {"scene.xml": "scene", "agv.xml": "robot", "part.xml": "robot"}
    assert root.tag == expected_root.get(name, "obstacles")
    text = (SCENE / name).read_text(encoding="ascii")
    assert text.startswith('<?xml version="1.0" ?>\n')


_FILE_TAGS = ("body", "obstacle", "obstacles", "things", "track", "sensors", "tools")


def _referenced_files() -> Iterator[tuple[str, str]]:
    """Yield (xml file, referenced file name) for every file and texture reference."""
    for name in XML_FILES:
        for element in parse_xml(name).iter():
            if element.tag in _FILE_TAGS and element.get("file"):
                yield name, element.get("file")
            if element.tag == "texture":
                yield name, element.get("name")


def test_referenced_files_exist_with_exact_case() -> None:
    present = set(os.listdir(SCENE))
    references = list(_referenced_files())
    assert len(references) == 27  # 5 obstacle files, 5 robot bodies, 17 textures
    missing = [(xml, ref) for xml, ref in references if ref not in present]
    assert missing == []


def test_loaded_scene_finds_every_file_under_its_exact_name(scene: scenes.Scene) -> None:
    # The loader resolves names case-insensitively, as SimTwo on Windows does; the bundled
    # scene must not depend on that.
    present = set(os.listdir(SCENE))
    textures = [o.look.texture for o in scene.obstacles if o.look.texture is not None]
    assert len(textures) == 17
    for texture in textures:
        assert texture.path is not None and texture.path.name == texture.name, texture.name
        assert texture.name in present
    assert [r.file for r in scene.robots] == ["agv.xml"] + ["part.xml"] * 4
    assert {r.file for r in scene.robots} <= present


def test_every_xml_file_in_the_folder_is_checked() -> None:
    assert sorted(p.name for p in SCENE.glob("*.xml")) == sorted(XML_FILES)


def test_params_cfg_is_simtwos_settings_grid() -> None:
    rows = (SCENE / "params.cfg").read_text(encoding="ascii").split("\n")
    assert rows[-1] == ""
    rows = rows[:-1]
    assert len(rows) == 128
    assert all(len(row.split("\t")) == 4 for row in rows)
    settings = {row.split("\t")[0]: row.split("\t")[1:] for row in rows if row.split("\t")[0]}
    assert settings == {
        "Camera.Position": ["0.5", "-2.7", "2.2"],
        "Light.Position": ["-1.2", "-2.6", "7.5"],
        "Light.Attenuation": ["1", "", ""],
        "Floor.Diffuse.Color": ["0", "0.451", "0"],
    }


def test_config_params_ini() -> None:
    lines = (SCENE / "config_Params.ini").read_text(encoding="ascii").splitlines()
    assert lines[0] == "[Config]"
    settings = dict(line.split("=", 1) for line in lines[1:])
    assert settings["CBShadows_Checked"] == "1"
    assert settings["CBSkyDome_Checked"] == "1"
    assert settings["CBGrid_Checked"] == "0"
    assert settings["CBAxis_Checked"] == "0"
    assert settings["EditScriptPeriod_Text"] == "40"
    assert settings["EditOde_dt_Text"] == "1"
    assert settings["EditUDPPort_Text"] == "9808"


# ---------------------------------------------------------------------------------------------
# The loaded scene


def test_bundled_scene_loads_without_warnings(scene: scenes.Scene) -> None:
    assert scene.warnings == ()
    assert scene.folder == scenes.BUNDLED_SCENE


def test_environment(scene: scenes.Scene) -> None:
    env = scene.environment
    assert env.light_position == pytest.approx((-1.2, -2.6, 7.5))
    assert env.floor_color == pytest.approx((0.0, 0.451, 0.0))
    assert env.shadows is True
    assert env.sky_dome is True
    assert env.script_period == pytest.approx(0.040)  # s
    assert env.physics_dt == pytest.approx(0.001)  # s
    assert env.udp_port == 9808
    assert isinstance(env, Environment)


def test_scene_constants(scene: scenes.Scene) -> None:
    # scene.xml's constants, then the ones field.xml adds (spec §6.1, this scene's names).
    assert scene.constants == pytest.approx(
        {
            "BASE_HEIGHT": 0.002,
            "WALL_HEIGHT": 0.065,
            "WALL_THICKNESS": 0.02,
            "CELL_X": 0.15,
            "CELL_Y": 0.08,
            "MARKER_SIZE": 0.055,
            "MARKER_THICKNESS": 0.001,
            "MARKER_Z": 0.0995,
            "WAREHOUSE_POS_X": 0.47,
            "WAREHOUSE_POS_Y": 0.54,
            "MACHINE_POS_X": 0.3475,
            "MACHINE_POS_Y": 0.075,
            "PART_POS_Z": 0.0021,
            "FIELD_X": 1.68,
            "FIELD_Y": 1.18,
            "FIELD_HEIGHT": 0.001,
        },
        abs=1e-15,
    )


def test_scene_has_only_obstacles_and_robots(scene: scenes.Scene) -> None:
    assert (scene.things, scene.tracks, scene.sensors) == ((), (), ())


# ---------------------------------------------------------------------------------------------
# Textures


def _detector() -> cv2.aruco.ArucoDetector:
    """The project's detector with sub-pixel corners, for sub-millimetre floor positions."""
    detector = scenes.aruco_detector()
    params = detector.getDetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    detector.setDetectorParameters(params)
    return detector


def _read_grey(path: Path) -> np.ndarray:
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert image is not None and image.dtype == np.uint8 and image.ndim == 2, path.name
    return image


def _detected_floor_markers() -> dict[int, np.ndarray]:
    """Decode the committed floor texture; map ID -> ArUco corners 0..3 in world metres."""
    image = _read_grey(SCENE / ft.FLOOR_TEXTURE_NAME)
    assert image.shape == (ft.FLOOR_TEXTURE_PX, ft.FLOOR_TEXTURE_PX)
    corners, ids, _ = _detector().detectMarkers(image)
    assert ids is not None
    found: dict[int, np.ndarray] = {}
    for marker_corners, marker_id in zip(corners, ids.ravel(), strict=True):
        assert int(marker_id) not in found, f"marker {marker_id} decoded twice"
        pixels = marker_corners.reshape(4, 2).astype(np.float64)
        found[int(marker_id)] = np.array([ft.texture_to_world(u, r) for u, r in pixels])
    return found


def test_floor_texture_decodes_exactly_the_33_floor_markers() -> None:
    expected = {m.marker_id for m in ft.FLOOR_MARKERS}
    assert len(expected) == 33
    assert expected == set(range(27)) | set(range(30, 36))
    assert set(_detected_floor_markers()) == expected


def test_floor_markers_sit_where_simtwo_renders_them() -> None:
    found = _detected_floor_markers()
    for marker in ft.FLOOR_MARKERS:
        world = found[marker.marker_id]
        centre_error = np.hypot(*(world.mean(axis=0) - (marker.x, marker.y)))
        assert centre_error < 0.0005, f"marker {marker.marker_id}: {centre_error * 1e3:.2f} mm"
        x_axis = world[1] - world[0]
        assert x_axis[0] > 0 and abs(x_axis[1]) < 0.02 * x_axis[0], marker.marker_id
        y_axis = world[0] - world[3]
        assert y_axis[1] > 0 and abs(y_axis[0]) < 0.02 * y_axis[1], marker.marker_id
        side = np.linalg.norm(x_axis)
        assert side == pytest.approx(ft.FLOOR_MARKER_SIDE_M, abs=0.001), marker.marker_id


def test_world_texture_mapping_round_trips() -> None:
    assert ft.texture_to_world(*ft.world_to_texture(-0.84, 0.59)) == pytest.approx((-0.84, 0.59))
    # The spec's formula, texel (u, r) = (0, 0) shows world (x, y) of the image's top-left.
    x, y = ft.texture_to_world(0, 0)
    assert (x, y) == pytest.approx(((0.5 / 1920 - 0.5) / 0.595,) * 2)


def test_cell_outlines_are_printed_and_keep_clear_of_the_markers() -> None:
    image = _read_grey(SCENE / ft.FLOOR_TEXTURE_NAME)
    # Open front edge of the incoming warehouse, middle of its second cell.
    u, r = ft.world_to_texture(-0.545, 0.50)
    assert image[round(r), round(u)] < 128
    # Every marker keeps a white margin: no ink from 1 texel outside its black square to
    # 1 texel inside the clearance (square rings, Chebyshev distance from the centre).
    texel = 1 / (ft.FLOOR_TEXTURE_PX * ft.FLOOR_TEXTURE_SCALE)
    half = ft.FLOOR_MARKER_SIDE_M / 2
    rows, cols = np.mgrid[0 : image.shape[0], 0 : image.shape[1]]
    x, y = ft.texture_to_world(cols, rows)
    for m in ft.FLOOR_MARKERS:
        distance = np.maximum(np.abs(x - m.x), np.abs(y - m.y))
        ring = (distance > half + texel) & (distance < half + ft.MARKER_CLEARANCE_M - texel)
        assert image[ring].min() == 255, f"ink next to marker {m.marker_id}"


def test_wall_marker_pngs_decode_as_their_ids() -> None:
    names = sorted(p.name for p in SCENE.glob("aruco_5x5_1000_*.png"))
    assert names == [ft.wall_marker_file_name(i) for i in ft.WALL_MARKER_IDS]
    margin = ft.WALL_MARKER_CELL_PX * 2
    for name in names:
        image = _read_grey(SCENE / name)
        side = ft.MARKER_CELLS * ft.WALL_MARKER_CELL_PX
        assert image.shape == (side, side)
        assert set(np.unique(image)) <= {0, 255}
        assert (image[0, :] == 0).all() and (image[:, -1] == 0).all()  # black border, no margin
        padded = cv2.copyMakeBorder(image, *[margin] * 4, cv2.BORDER_CONSTANT, value=255)
        corners, ids, _ = _detector().detectMarkers(padded)
        assert ids is not None and ids.ravel().tolist() == [int(name[-6:-4])], name
        # Canonical orientation: ArUco corner 0 is the image's top-left.
        assert corners[0].reshape(4, 2)[0] == pytest.approx((margin, margin), abs=1.5)


def test_regenerated_textures_are_byte_identical(tmp_path: Path, capsys) -> None:
    assert ft.main([str(tmp_path)]) == 0
    capsys.readouterr()
    written = sorted(p.name for p in tmp_path.iterdir())
    assert written == sorted(p.name for p in SCENE.glob("*.png"))
    for name in written:
        assert (tmp_path / name).read_bytes() == (SCENE / name).read_bytes(), name


# ---------------------------------------------------------------------------------------------
# Markers the loader finds in the textures

MARKER_SIZE = 0.055  # edge of a wall marker plate = its black square (m)
MARKER_THICKNESS = 0.001

# Wall markers (spec §6.4): obstacle, plate (cuboid) centre, then the world directions of the
# visible face's outward normal, of the texture's right (ArUco corner 0 -> 1) and of its up
# (corner 3 -> 0). 50-61 read as in RobotFactoryPro2022; 62-65 are the half-turned copy of
# 50-53, seen un-mirrored from the field (Pro2022 shows them mirrored).
WALL_MARKERS = {
    50: ("warehouse_in_marker_50", (-0.695, +0.5695, 0.0995), -Y, +Z, -X),
    51: ("warehouse_in_marker_51", (-0.545, +0.5695, 0.0995), -Y, +Z, -X),
    52: ("warehouse_in_marker_52", (-0.395, +0.5695, 0.0995), -Y, +Z, -X),
    53: ("warehouse_in_marker_53", (-0.245, +0.5695, 0.0995), -Y, +Z, -X),
    54: ("machine_b_marker_54", (+0.358, +0.000, 0.0995), +X, -Z, +Y),
    55: ("machine_b_marker_55", (+0.358, +0.150, 0.0995), +X, -Z, +Y),
    56: ("machine_a_marker_56", (-0.337, -0.150, 0.0995), +X, -Z, +Y),
    57: ("machine_a_marker_57", (-0.337, +0.000, 0.0995), +X, -Z, +Y),
    58: ("machine_b_marker_58", (+0.337, +0.000, 0.0995), -X, -Z, -Y),
    59: ("machine_b_marker_59", (+0.337, +0.150, 0.0995), -X, -Z, -Y),
    60: ("machine_a_marker_60", (-0.358, -0.150, 0.0995), -X, -Z, -Y),
    61: ("machine_a_marker_61", (-0.358, +0.000, 0.0995), -X, -Z, -Y),
    62: ("warehouse_out_marker_62", (+0.695, -0.5695, 0.0995), +Y, +Z, +X),
    63: ("warehouse_out_marker_63", (+0.545, -0.5695, 0.0995), +Y, +Z, +X),
    64: ("warehouse_out_marker_64", (+0.395, -0.5695, 0.0995), +Y, +Z, +X),
    65: ("warehouse_out_marker_65", (+0.245, -0.5695, 0.0995), +Y, +Z, +X),
}
# Detected corners are good to a few µm; allow 0.05 mm.
CORNER_TOL = 5e-5


def _obstacle(scene: scenes.Scene, name: str) -> Obstacle:
    (found,) = [o for o in scene.obstacles if o.name == name]
    return found


def test_markers_are_the_floor_and_wall_markers(scene: scenes.Scene) -> None:
    ids = [m.id for m in scene.markers]
    assert ids == sorted({m.marker_id for m in ft.FLOOR_MARKERS} | set(WALL_MARKERS))
    assert len(ids) == 33 + 16


def test_floor_markers_in_the_loaded_scene(scene: scenes.Scene) -> None:
    for expected in ft.FLOOR_MARKERS:
        m = scene.marker(expected.marker_id)
        assert (m.obstacle, m.mirrored) == ("field_floor", False), m.id
        np.testing.assert_allclose(m.normal, Z, atol=1e-12)
        corners = np.asarray(m.corners)
        # On the field top (z = 0.001), within 0.5 mm of the table in factory_textures.py.
        np.testing.assert_allclose(corners[:, 2], 0.001, atol=1e-12)
        np.testing.assert_allclose(m.center, corners.mean(axis=0), atol=1e-12)
        error = np.hypot(m.center[0] - expected.x, m.center[1] - expected.y)
        assert error < 0.0005, f"marker {m.id}: {error * 1e3:.2f} mm"
        assert m.size == pytest.approx(ft.FLOOR_MARKER_SIDE_M, abs=0.001), m.id
        # Printed upright: corner 0 -> 1 along world +x, corner 3 -> 0 along world +y.
        x_axis, y_axis = corners[1] - corners[0], corners[0] - corners[3]
        np.testing.assert_allclose(x_axis / np.linalg.norm(x_axis), X, atol=0.02)
        np.testing.assert_allclose(y_axis / np.linalg.norm(y_axis), Y, atol=0.02)


@pytest.mark.parametrize("marker_id", sorted(WALL_MARKERS))
def test_wall_marker_in_the_loaded_scene(scene: scenes.Scene, marker_id: int) -> None:
    name, centre, normal, right, up = WALL_MARKERS[marker_id]
    m = scene.marker(marker_id)
    assert m.obstacle == name
    assert m.mirrored is False  # 62-65 included: their visible face is the +z face
    np.testing.assert_allclose(m.normal, normal, atol=1e-12)
    # The corners lie on the visible face, half a plate thickness in front of the centre.
    face_centre = np.asarray(centre) + normal * MARKER_THICKNESS / 2
    np.testing.assert_allclose(m.center, face_centre, atol=CORNER_TOL)
    assert m.size == pytest.approx(MARKER_SIZE, abs=CORNER_TOL)
    h = MARKER_SIZE / 2
    # ArUco order: top-left, top-right, bottom-right, bottom-left of the un-mirrored view.
    signs = ((-1, 1), (1, 1), (1, -1), (-1, -1))
    expected = [face_centre + h * (sx * right + sy * up) for sx, sy in signs]
    np.testing.assert_allclose(m.corners, expected, atol=CORNER_TOL)


@pytest.mark.parametrize("marker_id", sorted(WALL_MARKERS))
def test_wall_marker_plate(scene: scenes.Scene, marker_id: int) -> None:
    name, centre, normal, right, up = WALL_MARKERS[marker_id]
    plate = _obstacle(scene, name)
    assert plate.shape.kind == "cuboid"
    np.testing.assert_allclose(plate.pose.position, centre, atol=1e-9)
    np.testing.assert_allclose(plate.shape.size, (MARKER_SIZE, MARKER_SIZE, MARKER_THICKNESS))
    # The plate's +z face (the un-mirrored texture face) is the visible one.
    r = rotation(plate.pose)
    np.testing.assert_allclose(r @ Z, normal, atol=1e-12)
    np.testing.assert_allclose(r @ Y, right, atol=1e-12)
    np.testing.assert_allclose(r @ -X, up, atol=1e-12)
    # One texture period = the 55 mm plate, so the whole 7 x 7-cell marker shows.
    texture = plate.look.texture
    assert texture is not None and texture.name == ft.wall_marker_file_name(marker_id)
    assert texture.scale == pytest.approx(1 / MARKER_SIZE)
    assert plate.look.color == pytest.approx(WHITE)
    # The back face lies on the face of the marker support, the front face 1 mm proud of it,
    # and the plate sits within the support's extent along the other two axes.
    plate_lo, plate_hi = world_box(plate)
    support_lo, support_hi = world_box(_obstacle(scene, plate.group + "marker_support"))
    axis = int(np.argmax(np.abs(normal)))
    if normal[axis] > 0:
        assert plate_lo[axis] == pytest.approx(support_hi[axis], abs=1e-12)
    else:
        assert plate_hi[axis] == pytest.approx(support_lo[axis], abs=1e-12)
    others = [k for k in range(3) if k != axis]
    assert (support_lo[others] <= plate_lo[others] + 1e-12).all()
    assert (plate_hi[others] <= support_hi[others] + 1e-12).all()


def test_outgoing_marker_rotation_derivation(scene: scenes.Scene) -> None:
    # SimTwo's obstacle rotation is R_local · R_group (spec §1.3).
    group = rot_z(180 * DEG)
    pro2022 = rot_xyz(90 * DEG, 0, 0) @ group
    ours = rot_xyz(-90 * DEG, 0, 0) @ group
    # Pro2022's rot_deg x=90 leaves the +z face pointing into the wall (-y): mirrored view.
    np.testing.assert_allclose(pro2022 @ Z, -Y, atol=1e-12)
    # x=-90 under SimTwo's order equals the intended Rz(180)·Rx(90) ...
    np.testing.assert_allclose(ours, group @ rot_x(90 * DEG), atol=1e-12)
    # ... and is the rotation the loader gives the outgoing warehouse's plates.
    for marker_id in range(62, 66):
        plate = _obstacle(scene, WALL_MARKERS[marker_id][0])
        np.testing.assert_allclose(rotation(plate.pose), ours, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# Walls and field (spec §6.5)

WALLS = {
    # obstacle name: world centre, world size
    "field_floor": ((0, 0, 0.0005), (1.68, 1.18, 0.001)),
    **{
        f"warehouse_in_side_wall_{k}": ((x, 0.54, 0.0325), (0.02, 0.08, 0.065))
        for k, x in enumerate((-0.77, -0.62, -0.47, -0.32, -0.17))
    },
    "warehouse_in_back_wall": ((-0.47, 0.58, 0.0345), (0.62, 0.02, 0.065)),
    "warehouse_in_marker_support": ((-0.47, 0.58, 0.0995), (0.62, 0.02, 0.065)),
    **{
        f"warehouse_out_side_wall_{k}": ((x, -0.54, 0.0325), (0.02, 0.08, 0.065))
        for k, x in enumerate((0.77, 0.62, 0.47, 0.32, 0.17))
    },
    "warehouse_out_back_wall": ((0.47, -0.58, 0.0345), (0.62, 0.02, 0.065)),
    "warehouse_out_marker_support": ((0.47, -0.58, 0.0995), (0.62, 0.02, 0.065)),
    **{
        f"machine_a_side_wall_{k}": ((-0.3475, y, 0.0345), (0.18, 0.02, 0.065))
        for k, y in enumerate((0.075, -0.075, -0.225))
    },
    "machine_a_back_wall": ((-0.3475, -0.075, 0.0345), (0.02, 0.30, 0.065)),
    "machine_a_marker_support": ((-0.3475, -0.075, 0.0995), (0.02, 0.32, 0.065)),
    **{
        f"machine_b_side_wall_{k}": ((0.3475, y, 0.0345), (0.18, 0.02, 0.065))
        for k, y in enumerate((0.225, 0.075, -0.075))
    },
    "machine_b_back_wall": ((0.3475, 0.075, 0.0345), (0.02, 0.30, 0.065)),
    "machine_b_marker_support": ((0.3475, 0.075, 0.0995), (0.02, 0.32, 0.065)),
}


def test_obstacles_are_the_walls_field_and_markers(scene: scenes.Scene) -> None:
    names = [o.name for o in scene.obstacles]
    assert len(names) == len(set(names))
    assert set(names) == set(WALLS) | {name for name, *_ in WALL_MARKERS.values()}
    assert all(o.shape.kind == "cuboid" for o in scene.obstacles)
    groups = {"field_", "warehouse_in_", "warehouse_out_", "machine_a_", "machine_b_"}
    assert {o.group for o in scene.obstacles} == groups
    assert all(o.name.startswith(o.group) for o in scene.obstacles)


@pytest.mark.parametrize("name", sorted(WALLS))
def test_wall_geometry_matches_pro2022(scene: scenes.Scene, name: str) -> None:
    obstacle = _obstacle(scene, name)
    centre, size = WALLS[name]
    np.testing.assert_allclose(obstacle.pose.position, centre, atol=1e-9)
    lo, hi = world_box(obstacle)
    np.testing.assert_allclose(hi - lo, size, atol=1e-9)
    # Walls only turn about z, so their boxes are axis-aligned.
    np.testing.assert_allclose(rotation(obstacle.pose) @ Z, Z, atol=1e-12)
    expected = WHITE if name == "field_floor" else WALL_BLUE
    assert obstacle.look.color == pytest.approx(expected)
    if name != "field_floor":
        assert obstacle.look.texture is None


def test_field_texture(scene: scenes.Scene) -> None:
    texture = _obstacle(scene, "field_floor").look.texture
    assert texture is not None
    assert texture.name == ft.FLOOR_TEXTURE_NAME
    assert texture.path == SCENE / ft.FLOOR_TEXTURE_NAME
    assert texture.scale == ft.FLOOR_TEXTURE_SCALE


# ---------------------------------------------------------------------------------------------
# Robots (spec §6.6)


def test_robot_placements(scene: scenes.Scene) -> None:
    placements = [
        (r.name, r.file, *np.round(r.placement, 9), round(r.placement_yaw / DEG, 9))
        for r in scene.robots
    ]
    assert placements == [
        ("AGV", "agv.xml", -0.725, -0.4, 0.0, 90.0),
        ("Part1", "part.xml", -0.69, 0.535, 0.0021, 0.0),
        ("Part2", "part.xml", -0.54, 0.535, 0.0021, 0.0),
        ("Part3", "part.xml", -0.4, 0.535, 0.0021, 0.0),
        ("Part4", "part.xml", -0.3025, 0.0, 0.0021, 90.0),
    ]


# The slide pad's 0.02 kg at (-0.055, 0, -0.008) from the 1 kg plate's centre moves the
# BasePlate body origin to the common centre of mass (spec §2.3, §6.6).
AGV_COM_SHIFT = 0.02 * np.array([-0.055, 0.0, -0.008]) / 1.02


def _agv(scene: scenes.Scene) -> Robot:
    return scene.robot("AGV")


def test_agv_start_pose(scene: scenes.Scene) -> None:
    agv = _agv(scene)
    pose = scenes.start_pose(agv)
    assert (pose.x, pose.y, pose.theta) == pytest.approx((-0.72608, -0.4, math.pi / 2), abs=1e-4)
    np.testing.assert_allclose(AGV_COM_SHIFT, (-0.001078, 0, -0.000157), atol=1e-6)
    plate = agv.main_body
    np.testing.assert_allclose(plate.shape_offset, -AGV_COM_SHIFT, atol=1e-12)
    # P0: the body origin in the robot file (plate centre (0, 0, 0.0165) + shift).
    np.testing.assert_allclose(agv.origin, np.add((0, 0, 0.0165), AGV_COM_SHIFT), atol=1e-12)
    # The main body ends at P0 + pos, turned 90 degrees (facing +y).
    np.testing.assert_allclose(plate.pose.position, (-0.72608, -0.4, 0.01634), atol=1e-5)
    np.testing.assert_allclose(plate.pose.position, np.add(agv.origin, agv.placement), atol=1e-12)
    np.testing.assert_allclose(rotation(plate.pose), rot_z(math.pi / 2), atol=1e-12)
    # The plate's own centre.
    plate_centre = np.asarray(plate.pose.position) + rotation(plate.pose) @ plate.shape_offset
    np.testing.assert_allclose(plate_centre, (-0.72608, -0.39892, 0.0165), atol=1e-5)


def test_agv_solids(scene: scenes.Scene) -> None:
    agv = _agv(scene)
    assert [(s.name, s.kind) for s in agv.solids] == [
        ("BasePlate", "cuboid"),
        ("WheelLeft", "cylinder"),
        ("WheelRight", "cylinder"),
    ]
    plate, left, right = agv.solids
    assert plate.shape.size == pytest.approx((0.14, 0.105, 0.003))
    assert plate.mass == 1
    assert plate.look.color == pytest.approx(rgba(200, 200, 200))
    assert plate.canvas is not None
    assert (plate.canvas.width, plate.canvas.height) == (256, 256)
    for wheel, side in ((left, 1), (right, -1)):
        assert wheel.shape.radius == pytest.approx(0.0325)
        assert wheel.shape.size == pytest.approx((0.065, 0.065, 0.006))  # axis along local z
        assert wheel.mass == pytest.approx(0.05)
        assert wheel.look.color == pytest.approx(rgba(200, 200, 0))
        # At (0, ±0.0675, 0.0325) in the robot file, turned by rot_deg x=90 (axis along y).
        in_plate = in_body_frame(plate.pose, wheel.pose.position)
        np.testing.assert_allclose(in_plate + agv.origin, (0, side * 0.0675, 0.0325), atol=1e-12)
        relative = rotation(plate.pose).T @ rotation(wheel.pose)
        np.testing.assert_allclose(relative, rot_x(90 * DEG), atol=1e-12)
        # The wheels touch z = 0 at the start (1 mm inside the field cuboid).
        assert wheel.pose.position[2] - wheel.shape.radius == pytest.approx(0, abs=1e-12)
    # Left is the robot's left: world -x when facing +y.
    assert left.pose.position[0] < plate.pose.position[0] < right.pose.position[0]


def test_agv_shells(scene: scenes.Scene) -> None:
    agv = _agv(scene)
    assert [(s.name, s.shape.kind, s.is_camera) for s in agv.shells] == [
        ("camera", "cuboid", True),
        ("Solenoid", "cylinder", False),
        ("slide pad", "sphere", False),
    ]
    camera, solenoid, pad = agv.shells
    assert {s.body for s in agv.shells} == {"BasePlate"}
    offset = agv.main_body.shape_offset
    # Shell poses are in the BasePlate body frame; these three were declared relative to the
    # plate's own centre and move with it when the pad re-centres the body.
    np.testing.assert_allclose(np.subtract(camera.pose.position, offset), (0.05, 0, 0.1))
    np.testing.assert_allclose(rotation(camera.pose), rot_xyz(120 * DEG, 0, 90 * DEG), atol=1e-12)
    assert camera.shape.size == pytest.approx((0.02, 0.02, 0.04))
    assert camera.mass == 0
    assert camera.look.color == pytest.approx(rgba(50, 140, 200))
    np.testing.assert_allclose(np.subtract(solenoid.pose.position, offset), (0.08, 0, 0))
    np.testing.assert_allclose(rotation(solenoid.pose), rot_y(90 * DEG), atol=1e-12)
    assert solenoid.shape.radius == pytest.approx(0.015)
    assert solenoid.shape.size[2] == pytest.approx(0.01)
    assert solenoid.mass == 0
    assert solenoid.surface.mu == pytest.approx(0.1)
    np.testing.assert_allclose(np.subtract(pad.pose.position, offset), (-0.055, 0, -0.008))
    assert pad.shape.radius == pytest.approx(0.008)
    assert pad.mass == pytest.approx(0.02)
    assert (pad.surface.mu, pad.surface.softness) == pytest.approx((0.1, 0.1))


def test_agv_camera_mount(scene: scenes.Scene) -> None:
    mount = scene.camera
    assert mount is not None
    assert (mount.robot, mount.body, mount.name) == (0, "BasePlate", "camera")
    assert mount.focal_length == 30
    assert mount.decimation == 4 and isinstance(mount.decimation, int)
    camera_shell = _agv(scene).shells[0]
    np.testing.assert_allclose(mount.pose.position, camera_shell.pose.position, atol=1e-15)
    np.testing.assert_allclose(rotation(mount.pose), rotation(camera_shell.pose), atol=1e-15)
    # At the start: eye 0.05 m ahead of and 0.1 m above the plate centre, looking along +y
    # and 30 degrees down (spec §6.6).
    eye = camera_start_pose(scene)
    np.testing.assert_allclose(eye.position, (-0.72608, -0.34892, 0.1165), atol=1e-5)
    r = rotation(eye)
    s = math.sqrt(3) / 2
    np.testing.assert_allclose(r @ Z, (0, s, -0.5), atol=1e-12)  # forward
    np.testing.assert_allclose(r @ Y, (0, 0.5, s), atol=1e-12)  # image up
    np.testing.assert_allclose(r @ -X, (1, 0, 0), atol=1e-12)  # image right


def test_agv_joints(scene: scenes.Scene) -> None:
    agv = _agv(scene)
    assert [j.name for j in agv.joints] == ["LeftAxis", "RightAxis"]
    assert agv.axes == (("LeftAxis", 0), ("RightAxis", 0))
    plate = agv.main_body
    drive = Drive(
        motor=Motor(ri=6.1, li=3.4e-3, ki=0.2585, vmax=8.2, imax=3.0, active=True),
        gear_ratio=1.0,
        encoder_ppr=360,
        encoder_mean=0.0,
        encoder_stdev=0.0,
        controller=Controller(
            mode="pidspeed", kp=1.0, ki=0.0, kd=0.0, kf=0.05, period=0.010, active=False
        ),
        friction_bv=0.0012,
        friction_fc=0.0169,
        spring_k=0.0,
        spring_zero=0.0,
    )
    for joint, wheel in zip(agv.joints, ("WheelLeft", "WheelRight"), strict=True):
        assert joint.type == "Hinge"
        assert (joint.body1, joint.body2) == (wheel, "BasePlate")
        assert (joint.limits, joint.drive2) == (None, None)
        assert joint.drive == drive
        # Anchor (0, 0, 0.0325) and axis (0, 1, 0) in the robot file, placed with the robot.
        anchor = in_body_frame(plate.pose, joint.anchor) + agv.origin
        np.testing.assert_allclose(anchor, (0, 0, 0.0325), atol=1e-12)
        np.testing.assert_allclose(joint.anchor, (-0.72608, -0.39892, 0.0325), atol=1e-5)
        np.testing.assert_allclose(joint.axis, (-1, 0, 0), atol=1e-12)


def test_agv_sensors(scene: scenes.Scene) -> None:
    agv = _agv(scene)
    assert [(s.kind, s.name) for s in agv.sensors] == [
        *[("floorline", f"Line{k}") for k in range(5)],
        ("solenoid", "solenoid1"),
        ("IRSharp", "MicroSwitch"),
    ]
    assert {s.body for s in agv.sensors} == {"BasePlate"}
    assert not any(s.absolute_coords for s in agv.sensors)
    # Sensor poses are relative to the re-centred body origin (spec §2.6).
    for k, line in enumerate(agv.sensors[:5]):
        np.testing.assert_allclose(line.pose.position, (0.07, (2 - k) * 0.016, 0.01))
        np.testing.assert_allclose(rotation(line.pose), rot_ray(0, 120 * DEG, 0), atol=1e-12)
        # Rays along the ray frame's +z: down and 30 degrees back (spec §2.6).
        np.testing.assert_allclose(rotation(line.pose) @ Z, (-0.5, 0, -math.sqrt(3) / 2))
        assert line.beam.length == 0.3
        assert (line.beam.initial_width, line.beam.final_width) == (0.006, 0.006)
        assert line.tags == ("black",)
    solenoid, switch = agv.sensors[5:]
    np.testing.assert_allclose(solenoid.pose.position, (0.08, 0, 0))
    np.testing.assert_allclose(rotation(solenoid.pose) @ Z, X, atol=1e-12)  # rays along +x
    assert solenoid.beam.length == 0.02
    assert (solenoid.force[0], solenoid.force[2]) == (10, 0.5)  # fmax, k2
    np.testing.assert_allclose(switch.pose.position, (0.08, -0.0165, 0.007))
    np.testing.assert_allclose(rotation(switch.pose) @ Z, X, atol=1e-12)
    assert switch.beam.length == 0.01


# The steel plate's 0.01 kg at (0, -0.03, -0.015) from the 0.2 kg box's centre.
PART_COM_SHIFT = 0.01 * np.array([0.0, -0.03, -0.015]) / 0.21
# Box centres at the start (spec §6.6); Part4 turns about its centre of mass.
PART_CENTRES = {
    "Part1": ((-0.690, 0.535, 0.0371), 0.0),
    "Part2": ((-0.540, 0.535, 0.0371), 0.0),
    "Part3": ((-0.400, 0.535, 0.0371), 0.0),
    "Part4": ((-0.30393, -0.00143, 0.0371), math.pi / 2),
}


@pytest.mark.parametrize("name", sorted(PART_CENTRES))
def test_part_geometry(scene: scenes.Scene, name: str) -> None:
    part = scene.robot(name)
    assert (part.file, part.joints, part.sensors, part.wheels) == ("part.xml", (), (), ())
    (body,) = part.solids
    assert (body.name, body.kind) == ("part_body", "cuboid")
    assert body.shape.size == pytest.approx((0.09, 0.06, 0.06))
    assert body.mass == 0.2
    assert body.look.color == pytest.approx(rgba(0, 0, 80))
    np.testing.assert_allclose(PART_COM_SHIFT, (0, -0.00143, -0.00071), atol=1e-5)
    np.testing.assert_allclose(body.shape_offset, -PART_COM_SHIFT, atol=1e-12)
    # Origin 0.035 m above the part's frame (before the shift).
    np.testing.assert_allclose(part.origin, np.add((0, 0, 0.035), PART_COM_SHIFT), atol=1e-12)

    shells = part.shells
    assert [(s.name, s.shape.kind) for s in shells] == [
        *[(f"foot_{k}", "sphere") for k in range(4)],
        ("Plate", "cuboid"),
        ("03", "cuboid"),
    ]
    assert {s.body for s in shells} == {"part_body"}
    offset = body.shape_offset
    feet, (plate, tag) = shells[:4], shells[4:]
    # The feet and the plate were declared relative to the box centre and move with it when
    # the plate re-centres the body.
    feet_at = {tuple(np.round(np.subtract(f.pose.position, offset), 9)) for f in feet}
    assert feet_at == {(sx * 0.04, sy * 0.025, -0.03) for sx in (-1, 1) for sy in (-1, 1)}
    for foot in feet:
        assert foot.shape.radius == pytest.approx(0.005)
        assert foot.mass == 0
        assert (foot.surface.mu, foot.surface.softness) == pytest.approx((0.01, 0.1))
    assert plate.mass == pytest.approx(0.01)
    assert plate.flags == frozenset({"ferromagnetic"})
    assert plate.shape.size == pytest.approx((0.08, 0.005, 0.023))
    np.testing.assert_allclose(np.subtract(plate.pose.position, offset), (0, -0.03, -0.015))
    # The RFID tag comes after the massive plate, so its position is taken relative to the
    # re-centred body origin (spec §2.3).
    assert tag.mass == 0
    assert tag.flags == frozenset({"rfidtag"})
    assert tag.shape.size == pytest.approx((0.06, 0.005, 0.023))
    np.testing.assert_allclose(tag.pose.position, (0, -0.03, 0.015))

    centre, theta = PART_CENTRES[name]
    r = rotation(body.pose)
    np.testing.assert_allclose(r, rot_z(theta), atol=1e-12)
    box_centre = np.asarray(body.pose.position) + r @ body.shape_offset
    np.testing.assert_allclose(box_centre, centre, atol=1e-5)
    assert scenes.start_pose(part).theta == pytest.approx(theta, abs=1e-12)
    # The feet's lowest points are at the scene's pos z (part_pos_z = 0.0021).
    lowest = [
        (np.asarray(body.pose.position) + r @ np.asarray(f.pose.position))[2] - f.shape.radius
        for f in feet
    ]
    np.testing.assert_allclose(lowest, 0.0021, atol=1e-12)
