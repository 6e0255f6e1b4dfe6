"""Reading a SimTwo scene folder into the scene model, the way SimTwo does (spec §1–§2)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from lxml import etree

from scenes import bodies, tracks
from scenes.environment import read_environment
from scenes.errors import SceneError, SceneWarning
from scenes.expressions import Defines
from scenes.markers import find_markers
from scenes.model import (
    GREY,
    CameraMount,
    Look,
    Obstacle,
    Robot,
    Scene,
    Sensor,
    Shape,
    Solid,
    Source,
    TrackShape,
)
from scenes.robots import read_robot
from scenes.transforms import pose_from, rot_ray, rot_xyz
from scenes.xmlfiles import SceneFiles, parse_xml, parse_xml_bytes, resolve_file
from scenes.xmlvalues import Reader, run_defines

SCENE_FILE = "scene.xml"
BUNDLED_SCENE = Path(__file__).parent / "robotatfactory4"  # the default scene everywhere
_SCENE_TAGS = {"defines", "robot", "obstacles", "obstacle", "things", "track", "sensors", "tools"}


def load(path: str | Path, *, strict: bool = False, markers: bool = True) -> Scene:
    """Read a SimTwo scene: a scene folder or its ``scene.xml``.

    Files are resolved relative to the scene folder, case-insensitively. What SimTwo
    tolerates (missing files, unknown tags, failed expressions) becomes `Scene.warnings`.

    Args:
        path: the scene folder, or a ``scene.xml`` inside it.
        strict: raise the first warning as a `SceneError` instead of recording it.
        markers: find the ArUco markers in the scene's textures (`Scene.markers`).

    Raises:
        SceneError: no ``scene.xml``, malformed XML in it, or (with `strict`) any warning.
    """
    p = Path(path)
    if p.is_dir():
        folder = p
        file = resolve_file(folder, SCENE_FILE)
        if file is None:
            raise SceneError(f"{folder}: not a SimTwo scene folder: it has no {SCENE_FILE}")
    elif p.is_file():
        folder, file = p.parent, p
    else:
        raise SceneError(f"{p}: no such scene folder or file")
    root = parse_xml(file, str(file))
    return _load(root, folder, file.name, file.read_bytes(), strict=strict, markers=markers)


def load_string(
    xml: str | bytes, folder: str | Path = ".", *, strict: bool = False, markers: bool = True
) -> Scene:
    """Read a scene from the text of a ``scene.xml``; file references resolve in `folder`."""
    data = xml.encode() if isinstance(xml, str) else xml
    root = parse_xml_bytes(data, SCENE_FILE)
    return _load(root, Path(folder), SCENE_FILE, data, strict=strict, markers=markers)


@dataclass
class _Loading:
    """State of one scene load: its files, the global parser and the warnings."""

    files: SceneFiles
    defines: Defines = field(default_factory=Defines)
    warnings: list[SceneWarning] = field(default_factory=list)


def _load(
    root: etree._Element, folder: Path, file: str, data: bytes, *, strict: bool, markers: bool
) -> Scene:
    if root.tag != "scene":
        raise SceneError(
            f"{file}:{root.sourceline}: root element is <{root.tag}>, expected <scene>"
        )
    st = _Loading(SceneFiles(folder))
    st.files.digest.update(b"scene.xml\0" + data + b"\0")
    reader = Reader(file, st.defines, st.warnings)
    robots: list[Robot] = []
    obstacles: list[Obstacle] = []
    things: list[Solid] = []
    track_shapes: list[TrackShape] = []
    sensors: list[Sensor] = []
    camera: CameraMount | None = None
    for el in reader.elements(root, _SCENE_TAGS):
        if el.tag == "defines":
            run_defines(reader, el)
        elif el.tag == "robot":
            loaded = _scene_robot(st, reader, el, len(robots))
            if loaded is not None:
                robot, mount = loaded
                robots.append(robot)
                if mount is not None:
                    camera = replace(mount, robot=len(robots) - 1)
        elif el.tag in ("obstacle", "obstacles"):
            obstacles.extend(_scene_obstacles(st, reader, el))
        elif el.tag == "things":
            for d in reader.children(el, "defines"):
                run_defines(reader, d)
            things.extend(_things_file(st, reader, el))
        elif el.tag == "track":
            track_shapes.extend(_track_file(st, reader, el))
        else:
            sensors.extend(_sensors_file(st, reader, el))
        if strict and st.warnings:
            raise SceneError(str(st.warnings[0]))
    environment = read_environment(folder, st.warnings)
    found = find_markers(obstacles) if markers else ()
    if strict and st.warnings:
        raise SceneError(str(st.warnings[0]))
    return Scene(
        folder=folder,
        robots=tuple(robots),
        obstacles=tuple(obstacles),
        things=tuple(things),
        tracks=tuple(track_shapes),
        sensors=tuple(sensors),
        camera=camera,
        markers=tuple(found),
        constants=st.defines.as_dict(),
        environment=environment,
        warnings=tuple(st.warnings),
        content_hash=st.files.digest.hexdigest(),
    )


def _included(
    st: _Loading, reader: Reader, el: etree._Element, file: str, root_tag: str
) -> tuple[Path, etree._Element] | None:
    """Resolve and parse a file named by a scene element; None (with a warning) if absent."""
    if not file:
        reader.warn(el, "missing-file", f"<{el.tag}> names no file")
        return None
    path = st.files.resolve(file)
    if path is None:
        reader.warn(el, "missing-file", f"<{el.tag}> file {file!r} not found")
        return None
    root = st.files.read(path)
    if root.tag != root_tag:
        reader.warn(
            el, "ignored", f"{file}: root element <{root.tag}>, expected <{root_tag}>; not loaded"
        )
        return None
    return path, root


def _scene_robot(
    st: _Loading, reader: Reader, el: etree._Element, index: int
) -> tuple[Robot, CameraMount | None] | None:
    name = _element_id(reader, el, f"robot{index}")
    # <defines> inside <robot> go to the global parser, before the body file is read.
    for d in reader.children(el, "defines"):
        run_defines(reader, d)
    position = np.array(reader.vec(el, "pos"))
    yaw = reader.rot(el)[2]  # SimTwo ignores x and y here
    got = _included(st, reader, el, reader.text(el, "body", ("file",), ""), "robot")
    if got is None:
        return None
    path, root = got
    source = Source(reader.file, el.sourceline)
    return read_robot(
        st.files, st.defines, st.warnings, root, st.files.name(path), name, position, yaw, source
    )


def _element_id(reader: Reader, el: etree._Element, default: str) -> str:
    return reader.text(el, "ID", ("name", "value"), default)


# --- obstacles, things, track, world sensors --------------------------------------------


def _scene_obstacles(st: _Loading, reader: Reader, el: etree._Element) -> list[Obstacle]:
    group = _element_id(reader, el, "")
    file = el.get("file")
    file = file.strip() if file is not None else reader.text(el, "body", ("file",), "")
    if reader.has(el, "defines"):
        reader.warn(
            reader.first(el, "defines"),
            "ignored",
            "<defines> inside <obstacle> is ignored by SimTwo",
        )
    p_o = np.array(reader.vec(el, "pos"))
    r_o = rot_xyz(*reader.rot(el))
    got = _included(st, reader, el, file, "obstacles")
    if got is None:
        return []
    path, root = got
    # Obstacle files are read with the global parser: their constants leak out (spec §1.4).
    r = Reader(st.files.name(path), st.defines, st.warnings)
    out: list[Obstacle] = []
    for child in root:
        if not isinstance(child.tag, str):
            continue
        if child.tag == "defines":
            run_defines(r, child)
        elif child.tag in ("cuboid", "sphere", "cylinder"):
            out.append(_obstacle(st, r, child, group, p_o, r_o))
    return out


def _obstacle(
    st: _Loading,
    r: Reader,
    el: etree._Element,
    group: str,
    p_o: np.ndarray,
    r_o: np.ndarray,
) -> Obstacle:
    size = r.reals(el, "size", {"x": 1.0, "y": 1.0, "z": 1.0, "radius": -1.0})
    if size["radius"] >= 0:
        size["x"] = size["radius"]
    radius = r.reals(el, "radius", {"value": 0.0})["value"]
    if el.tag == "cylinder":
        rad = max(radius, size["x"])
        shape = Shape(kind="cylinder", size=(2 * rad, 2 * rad, size["z"]))
    elif el.tag == "sphere":
        shape = Shape(kind="sphere", size=(2 * radius,) * 3)
    else:
        shape = Shape(kind="cuboid", size=(size["x"], size["y"], size["z"]))
    shape = bodies.checked(r, el, shape)
    p_l = np.array(r.vec(el, "pos"))
    r_l = rot_xyz(*r.rot(el))
    local_name = r.text(el, "ID", ("name", "value"), "")
    if not local_name:
        local_name = "Obstacle at ({:.1f}, {:.1f}, {:.1f})".format(*p_l)
    return Obstacle(
        name=group + local_name,
        shape=shape,
        # SimTwo composes group rotations in the reverse order: R_l·R_o (spec §1.3).
        pose=pose_from(r_l @ r_o, r_o @ p_l + p_o),
        look=Look(color=r.color(el, GREY), texture=bodies.texture(st.files, r, el)),
        surface=bodies.surface(r, el),
        canvas=bodies.canvas(r, el),
        group=group,
        source=Source(r.file, el.sourceline),
    )


def _things_file(st: _Loading, reader: Reader, el: etree._Element) -> list[Solid]:
    got = _included(st, reader, el, (el.get("file") or "").strip(), "things")
    if got is None:
        return []
    path, root = got
    r = Reader(st.files.name(path), st.defines.copy(), st.warnings)
    # Things are free bodies in world coordinates (no group or robot transform).
    return [
        Solid(
            name=name,
            kind=child.tag,
            shape=bodies.shape(r, child, child.tag, shell=False),
            pose=pose_from(rot_xyz(*r.rot(child)), r.vec(child, "pos")),
            **bodies.solid_props(st.files, r, child),
        )
        for child, name in bodies.solid_elements(r, root)
    ]


def _track_file(st: _Loading, reader: Reader, el: etree._Element) -> list[TrackShape]:
    got = _included(st, reader, el, (el.get("file") or "").strip(), "track")
    if got is None:
        return []
    path, root = got
    return tracks.read_track(Reader(st.files.name(path), st.defines.copy(), st.warnings), root)


def _sensors_file(st: _Loading, reader: Reader, el: etree._Element) -> list[Sensor]:
    got = _included(st, reader, el, (el.get("file") or "").strip(), el.tag)
    if got is None:
        return []
    path, root = got
    r = Reader(st.files.name(path), st.defines.copy(), st.warnings)
    out: list[Sensor] = []
    for child in root:
        if not isinstance(child.tag, str):
            continue
        if child.tag == "defines":
            run_defines(r, child)
        elif child.tag in bodies.SENSOR_TAGS:
            pose = pose_from(rot_ray(*r.rot(child)), r.vec(child, "pos"))
            out.append(Sensor(body=None, pose=pose, **bodies.sensor_props(r, child)))
    return out
