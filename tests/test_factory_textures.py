"""Tests of the bundled RobotAtFactory 4.0 scene: its textures and its SimTwo XML.

The XML is read here with a small evaluator of SimTwo's expression grammar and SimTwo's
placement rules (spec §1.3: obstacle world position R_o·p_l + p_o, world rotation R_l·R_o), so
these tests check the files themselves, independently of the scene loader.
World frame: origin at the field centre, z up; metres.
"""

from __future__ import annotations

import ast
import math
import os
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import cv2
import numpy as np
import pytest
from lxml import etree

from scenes import factory_textures as ft

SCENE = Path(ft.__file__).resolve().parent / "robotatfactory4"
XML_FILES = ("scene.xml", "field.xml", "agv.xml", "part.xml", "warehouse_in.xml",
             "warehouse_out.xml", "machine_a.xml", "machine_b.xml")  # fmt: skip

# ---------------------------------------------------------------------------------------------
# Reading the XML the way SimTwo does


_FUNCTIONS: dict[str, Callable[..., float]] = {
    "pi": lambda: math.pi,
    "sqrt": math.sqrt,
    "sqr": lambda a: a * a,
    "pow": math.pow,
    "sin": math.sin,
    "cos": math.cos,
    "rad": math.radians,
    "deg": math.degrees,
}
_BINARY = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
}


def evaluate(text: str, constants: Mapping[str, float]) -> float:
    """Evaluate a SimTwo expression (+ - * / parentheses, constants, functions)."""
    return _evaluate_node(ast.parse(text.strip(), mode="eval").body, constants)


def _evaluate_node(node: ast.expr, constants: Mapping[str, float]) -> float:
    match node:
        case ast.Constant(value=float() | int() as value) if not isinstance(value, bool):
            return float(value)
        case ast.Name(id=name):
            return constants[name.lower()]  # SimTwo names are case-insensitive
        case ast.UnaryOp(op=ast.USub(), operand=operand):
            return -_evaluate_node(operand, constants)
        case ast.UnaryOp(op=ast.UAdd(), operand=operand):
            return _evaluate_node(operand, constants)
        case ast.BinOp(left=left, op=op, right=right) if type(op) in _BINARY:
            return _BINARY[type(op)](
                _evaluate_node(left, constants), _evaluate_node(right, constants)
            )
        case ast.Call(func=ast.Name(id=name), args=args, keywords=[]):
            return _FUNCTIONS[name.lower()](*(_evaluate_node(a, constants) for a in args))
    raise ValueError(f"not a SimTwo expression: {ast.unparse(node)}")


def parse_xml(name: str) -> etree._Element:
    """Parse one scene file with a strict parser (our own files must be well-formed)."""
    parser = etree.XMLParser(remove_comments=True, recover=False, resolve_entities=False)
    return etree.parse(str(SCENE / name), parser).getroot()


def register_defines(defines: etree._Element, constants: dict[str, float]) -> None:
    """Add the <const> children of a <defines> element, in document order."""
    for const in defines.iter("const"):
        constants[const.get("name").lower()] = evaluate(const.get("value"), constants)


def vector(parent: etree._Element, tag: str, constants: Mapping[str, float]) -> np.ndarray:
    """Return the x, y, z attributes of ``parent``'s child ``tag``; missing ones are 0."""
    child = parent.find(tag)
    if child is None:
        return np.zeros(3)
    return np.array([evaluate(child.get(a, "0"), constants) for a in "xyz"])


def value(
    parent: etree._Element, path: str, attribute: str, constants: Mapping[str, float]
) -> float:
    """Evaluate one attribute of the element at ``path`` below ``parent``."""
    return evaluate(parent.find(path).get(attribute), constants)


def rotation(rot_deg: np.ndarray) -> np.ndarray:
    """SimTwo's rot_deg matrix Rz(z)·Ry(y)·Rx(x) (degrees in, body-to-parent out)."""
    rx, ry, rz = np.radians(rot_deg)
    cx, sx, cy, sy, cz, sz = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry), np.cos(rz), np.sin(rz)
    x_rot = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    y_rot = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    z_rot = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return z_rot @ y_rot @ x_rot


@dataclass(frozen=True)
class Placed:
    """One obstacle cuboid in world coordinates, composed as SimTwo does."""

    element: etree._Element
    centre: np.ndarray
    rotation: np.ndarray
    size: np.ndarray
    constants: dict[str, float]

    @property
    def world_size(self) -> np.ndarray:
        """Extents along the world axes (exact for the axis-aligned walls)."""
        return np.abs(self.rotation) @ self.size


@dataclass(frozen=True)
class RobotPlacement:
    """A scene <robot> element: its ID, body file, pos, yaw and the constants it sees."""

    name: str
    file: str
    pos: np.ndarray
    yaw_deg: float
    constants: dict[str, float]


@dataclass(frozen=True)
class SceneContents:
    obstacles: dict[str, Placed]
    robots: list[RobotPlacement]


@cache
def scene_contents() -> SceneContents:
    """Walk scene.xml in document order with SimTwo's scoping of constants (spec §1.4)."""
    constants: dict[str, float] = {}
    obstacles: dict[str, Placed] = {}
    robots: list[RobotPlacement] = []
    for child in parse_xml("scene.xml"):
        if child.tag == "defines":
            register_defines(child, constants)
        elif child.tag == "obstacle":
            group = child.find("ID").get("name")
            p_o = vector(child, "pos", constants)
            r_o = rotation(vector(child, "rot_deg", constants))
            for item in parse_xml(child.find("body").get("file")):
                if item.tag == "defines":  # obstacle-file constants are global
                    register_defines(item, constants)
                elif item.tag == "cuboid":
                    name = group + item.find("ID").get("value")
                    obstacles[name] = Placed(
                        element=item,
                        centre=r_o @ vector(item, "pos", constants) + p_o,
                        rotation=rotation(vector(item, "rot_deg", constants)) @ r_o,
                        size=vector(item, "size", constants),
                        constants=dict(constants),
                    )
        elif child.tag == "robot":
            robots.append(
                RobotPlacement(
                    name=child.find("ID").get("name"),
                    file=child.find("body").get("file"),
                    pos=vector(child, "pos", constants),
                    yaw_deg=vector(child, "rot_deg", constants)[2],
                    constants=dict(constants),
                )
            )
    return SceneContents(obstacles, robots)


def robot_file(placement: RobotPlacement) -> tuple[etree._Element, dict[str, float]]:
    """Parse a robot file; its constants are a local copy of the scene's (spec §1.4)."""
    root = parse_xml(placement.file)
    constants = dict(placement.constants)
    for defines in root.iter("defines"):
        register_defines(defines, constants)
    return root, constants


# ---------------------------------------------------------------------------------------------
# Files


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
# Textures


def _detector() -> cv2.aruco.ArucoDetector:
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    return cv2.aruco.ArucoDetector(ft.aruco_dictionary(), params)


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
# Geometry


X, Y, Z = np.eye(3)
# Wall markers (spec §6.4): plate centre, then the world directions of the visible face's
# normal, of the texture's right (object +y) and of its up (object -x).
# 50-61 read exactly as in RobotFactoryPro2022; 62-65 are the half-turned copy of 50-53.
WALL_MARKERS = {
    50: ((-0.695, +0.5695, 0.0995), -Y, +Z, -X),
    51: ((-0.545, +0.5695, 0.0995), -Y, +Z, -X),
    52: ((-0.395, +0.5695, 0.0995), -Y, +Z, -X),
    53: ((-0.245, +0.5695, 0.0995), -Y, +Z, -X),
    54: ((+0.358, +0.000, 0.0995), +X, -Z, +Y),
    55: ((+0.358, +0.150, 0.0995), +X, -Z, +Y),
    56: ((-0.337, -0.150, 0.0995), +X, -Z, +Y),
    57: ((-0.337, +0.000, 0.0995), +X, -Z, +Y),
    58: ((+0.337, +0.000, 0.0995), -X, -Z, -Y),
    59: ((+0.337, +0.150, 0.0995), -X, -Z, -Y),
    60: ((-0.358, -0.150, 0.0995), -X, -Z, -Y),
    61: ((-0.358, +0.000, 0.0995), -X, -Z, -Y),
    62: ((+0.695, -0.5695, 0.0995), +Y, +Z, +X),
    63: ((+0.545, -0.5695, 0.0995), +Y, +Z, +X),
    64: ((+0.395, -0.5695, 0.0995), +Y, +Z, +X),
    65: ((+0.245, -0.5695, 0.0995), +Y, +Z, +X),
}


def _marker_group(marker_id: int) -> str:
    if marker_id in range(50, 54):
        return "warehouse_in_"
    if marker_id in range(62, 66):
        return "warehouse_out_"
    return "machine_b_" if marker_id in (54, 55, 58, 59) else "machine_a_"


def _distance_to_box(point: np.ndarray, box: Placed) -> float:
    """Distance from a point to an axis-aligned world box (0 on or inside it)."""
    excess = np.abs(point - box.centre) - box.world_size / 2
    return float(np.linalg.norm(np.maximum(excess, 0.0)))


@pytest.mark.parametrize("marker_id", sorted(WALL_MARKERS))
def test_wall_marker_pose_and_reading(marker_id: int) -> None:
    group = _marker_group(marker_id)
    plate = scene_contents().obstacles[f"{group}marker_{marker_id}"]
    centre, normal, right, up = WALL_MARKERS[marker_id]
    np.testing.assert_allclose(plate.centre, centre, atol=1e-9)
    np.testing.assert_allclose(plate.size, (0.055, 0.055, 0.001), atol=1e-12)
    # R_l·R_o maps the plate's +z (the un-mirrored texture face) onto the visible normal.
    np.testing.assert_allclose(plate.rotation @ Z, normal, atol=1e-12)
    np.testing.assert_allclose(plate.rotation @ Y, right, atol=1e-12)
    np.testing.assert_allclose(plate.rotation @ -X, up, atol=1e-12)
    # The -z face lies on the marker support, the +z face 1 mm proud of it.
    support = scene_contents().obstacles[f"{group}marker_support"]
    half = plate.size[2] / 2
    assert _distance_to_box(plate.centre - half * normal, support) == pytest.approx(0, abs=1e-12)
    assert _distance_to_box(plate.centre + half * normal, support) == pytest.approx(2 * half)


@pytest.mark.parametrize("marker_id", sorted(WALL_MARKERS))
def test_wall_marker_texture_spans_the_plate(marker_id: int) -> None:
    plate = scene_contents().obstacles[f"{_marker_group(marker_id)}marker_{marker_id}"]
    texture = plate.element.find("texture")
    assert texture.get("name") == ft.wall_marker_file_name(marker_id)
    # One texture period = the 55 mm plate, so the whole 7 x 7-cell marker shows.
    assert evaluate(texture.get("scale"), plate.constants) == pytest.approx(1 / 0.055)
    colour = plate.element.find("color_rgb")
    assert [colour.get(c) for c in "rgb"] == ["255", "255", "255"]


def test_outgoing_marker_rotation_derivation() -> None:
    group = rotation(np.array([0.0, 0.0, 180.0]))
    pro2022 = rotation(np.array([90.0, 0.0, 0.0])) @ group
    ours = rotation(np.array([-90.0, 0.0, 0.0])) @ group
    # Pro2022's rot_deg x=90 leaves the +z face pointing into the wall (-y): mirrored view.
    np.testing.assert_allclose(pro2022 @ Z, -Y, atol=1e-12)
    # x=-90 under SimTwo's order equals the intended Rz(180)·Rx(90).
    np.testing.assert_allclose(ours, group @ rotation(np.array([90.0, 0.0, 0.0])), atol=1e-12)


WALLS = {
    # obstacle name: world centre, world size (spec §6.5)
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


def test_obstacles_are_the_walls_field_and_markers() -> None:
    markers = {f"{_marker_group(i)}marker_{i}" for i in WALL_MARKERS}
    assert set(scene_contents().obstacles) == set(WALLS) | markers


@pytest.mark.parametrize("name", sorted(WALLS))
def test_wall_geometry_matches_pro2022(name: str) -> None:
    placed = scene_contents().obstacles[name]
    centre, size = WALLS[name]
    np.testing.assert_allclose(placed.centre, centre, atol=1e-9)
    np.testing.assert_allclose(placed.world_size, size, atol=1e-9)
    colour = [placed.element.find("color_rgb").get(c) for c in "rgb"]
    assert colour == (["255"] * 3 if name == "field_floor" else ["30", "144", "255"])


def test_field_texture() -> None:
    floor = scene_contents().obstacles["field_floor"]
    texture = floor.element.find("texture")
    assert texture.get("name") == ft.FLOOR_TEXTURE_NAME
    assert evaluate(texture.get("scale"), floor.constants) == ft.FLOOR_TEXTURE_SCALE


def test_robot_placements() -> None:
    robots = scene_contents().robots
    placements = [(r.name, r.file, *np.round(r.pos, 9), r.yaw_deg) for r in robots]
    assert placements == [
        ("AGV", "agv.xml", -0.725, -0.4, 0.0, 90.0),
        ("Part1", "part.xml", -0.69, 0.535, 0.0021, 0.0),
        ("Part2", "part.xml", -0.54, 0.535, 0.0021, 0.0),
        ("Part3", "part.xml", -0.4, 0.535, 0.0021, 0.0),
        ("Part4", "part.xml", -0.3025, 0.0, 0.0021, 90.0),
    ]


def _ids(parent: etree._Element) -> list[tuple[str, str]]:
    return [(child.tag, child.find("ID").get("value")) for child in parent]


def test_agv_bodies() -> None:
    agv, c = robot_file(scene_contents().robots[0])
    solids = agv.find("solids")
    assert _ids(solids) == [
        ("cuboid", "BasePlate"),
        ("cylinder", "WheelLeft"),
        ("cylinder", "WheelRight"),
    ]
    plate, left, right = solids
    np.testing.assert_allclose(vector(plate, "size", c), (0.14, 0.105, 0.003))
    np.testing.assert_allclose(vector(plate, "pos", c), (0, 0, 0.0165))
    assert value(plate, "mass", "value", c) == 1
    assert plate.find("canvas") is not None
    for wheel, side in ((left, 1), (right, -1)):
        np.testing.assert_allclose(vector(wheel, "pos", c), (0, side * 0.0675, 0.0325))
        np.testing.assert_allclose(vector(wheel, "rot_deg", c), (90, 0, 0))
        assert value(wheel, "size", "x", c) == pytest.approx(0.0325)  # radius
        assert value(wheel, "size", "z", c) == pytest.approx(0.006)  # width
        assert value(wheel, "mass", "value", c) == pytest.approx(0.05)


def test_agv_shells() -> None:
    agv, c = robot_file(scene_contents().robots[0])
    shells = agv.find("shells")
    assert _ids(shells) == [("camera", "camera"), ("cylinder", "Solenoid"), ("sphere", "slide pad")]
    camera, solenoid, pad = shells
    assert camera.find("solid").get("id") == "BasePlate"
    np.testing.assert_allclose(vector(camera, "pos", c), (0.05, 0, 0.1))
    np.testing.assert_allclose(vector(camera, "rot_deg", c), (120, 0, 90))
    np.testing.assert_allclose(vector(camera, "size", c), (0.02, 0.02, 0.04))
    assert value(camera, "focal", "length", c) == 30
    assert camera.find("frame").get("decimation") == "4"  # a plain integer in SimTwo
    np.testing.assert_allclose(vector(solenoid, "pos", c), (0.08, 0, 0))
    np.testing.assert_allclose(vector(solenoid, "rot_deg", c), (0, 90, 0))
    assert value(solenoid, "size", "x", c) == pytest.approx(0.015)
    assert value(solenoid, "size", "z", c) == pytest.approx(0.01)
    np.testing.assert_allclose(vector(pad, "pos", c), (-0.055, 0, -0.008))
    assert value(pad, "radius", "value", c) == pytest.approx(0.008)
    assert value(pad, "mass", "value", c) == pytest.approx(0.02)


def test_agv_joints() -> None:
    agv, c = robot_file(scene_contents().robots[0])
    articulations = agv.find("articulations")
    default = articulations.find("default")
    assert {k: float(v) for k, v in default.find("motor").attrib.items()} == {
        "ri": 6.1, "li": 3.4e-3, "ki": 0.2585, "vmax": 8.2, "imax": 3, "active": 1,
    }  # fmt: skip
    assert value(default, "gear", "ratio", c) == 1
    assert value(default, "friction", "bv", c) == 0.0012
    assert value(default, "friction", "fc", c) == 0.0169
    assert value(default, "encoder", "ppr", c) == 360
    controller = default.find("controller").attrib
    assert dict(controller) == {"mode": "pidspeed", "kp": "1", "ki": "0", "kd": "0",
                                "kf": "0.05", "active": "0", "period": "10"}  # fmt: skip
    joints = articulations.findall("joint")
    assert [j.find("ID").get("value") for j in joints] == ["LeftAxis", "RightAxis"]
    for joint, wheel in zip(joints, ("WheelLeft", "WheelRight"), strict=True):
        assert joint.find("type").get("value") == "Hinge"
        assert dict(joint.find("connect").attrib) == {"B1": wheel, "B2": "BasePlate"}
        np.testing.assert_allclose(vector(joint, "pos", c), (0, 0, 0.0325))
        np.testing.assert_allclose(vector(joint, "axis", c), (0, 1, 0))


def test_agv_sensors() -> None:
    agv, c = robot_file(scene_contents().robots[0])
    sensors = agv.find("sensors")
    assert _ids(sensors) == [
        *[("floorline", f"Line{k}") for k in range(5)],
        ("solenoid", "solenoid1"),
        ("IRSharp", "MicroSwitch"),
    ]
    for k, line in enumerate(sensors[:5]):
        np.testing.assert_allclose(vector(line, "pos", c), (0.07, (2 - k) * 0.016, 0.01))
        np.testing.assert_allclose(vector(line, "rot_deg", c), (0, 120, 0))
        assert value(line, "beam", "length", c) == 0.3
        assert line.find("tag").get("value") == "black"
    solenoid, switch = sensors[5:]
    np.testing.assert_allclose(vector(solenoid, "pos", c), (0.08, 0, 0))
    assert value(solenoid, "beam", "length", c) == 0.02
    assert (value(solenoid, "force", "fmax", c), value(solenoid, "force", "k2", c)) == (10, 0.5)
    np.testing.assert_allclose(vector(switch, "pos", c), (0.08, -0.0165, 0.007))
    assert value(switch, "beam", "length", c) == 0.01


def test_part_geometry() -> None:
    part, c = robot_file(scene_contents().robots[1])
    (body,) = part.find("solids")
    np.testing.assert_allclose(vector(body, "size", c), (0.09, 0.06, 0.06))
    np.testing.assert_allclose(vector(body, "pos", c), (0, 0, 0.035))
    assert value(body, "mass", "value", c) == 0.2
    shells = part.find("shells")
    assert [tag for tag, _ in _ids(shells)] == ["sphere"] * 4 + ["cuboid"] * 2
    feet = {tuple(np.round(vector(f, "pos", c), 9)) for f in shells[:4]}
    assert feet == {(sx * 0.04, sy * 0.025, -0.03) for sx in (-1, 1) for sy in (-1, 1)}
    assert all(value(f, "radius", "value", c) == 0.005 for f in shells[:4])
    plate, tag = shells[4:]
    assert plate.find("ID").get("value") == "Plate"
    assert value(plate, "mass", "value", c) == 0.01
    assert plate.find("ferromagnetic") is not None
    np.testing.assert_allclose(vector(plate, "size", c), (0.08, 0.005, 0.023))
    np.testing.assert_allclose(vector(plate, "pos", c), (0, -0.03, -0.015))
    assert tag.find("ID").get("value") == "03"
    assert tag.find("rfidtag") is not None and tag.find("mass") is None
    np.testing.assert_allclose(vector(tag, "size", c), (0.06, 0.005, 0.023))
    np.testing.assert_allclose(vector(tag, "pos", c), (0, -0.03, 0.015))
