"""Reading a SimTwo scene folder into the scene model, the way SimTwo does (spec §1–§2)."""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from lxml import etree

from scenes import tracks
from scenes.environment import read_environment
from scenes.errors import SceneError, SceneWarning
from scenes.expressions import Defines
from scenes.markers import find_markers
from scenes.model import (
    RGBA,
    Beam,
    CameraMount,
    Canvas,
    Controller,
    Drive,
    Joint,
    Look,
    MeshRef,
    Motor,
    Obstacle,
    Robot,
    Scene,
    Sensor,
    Shape,
    Shell,
    Solid,
    Source,
    Surface,
    Texture,
    TrackShape,
    Wheel,
)
from scenes.textures import read_texture
from scenes.transforms import pose_from, rot_xyz, rot_y, rot_z
from scenes.xmlfiles import parse_xml, parse_xml_bytes, resolve_file
from scenes.xmlvalues import Reader, run_defines

SCENE_FILE = "scene.xml"
BUNDLED_SCENE = Path(__file__).parent / "robotatfactory4"  # the default scene everywhere
_GREY: RGBA = (128 / 255, 128 / 255, 128 / 255, 1.0)
_SCENE_TAGS = {"defines", "robot", "obstacles", "obstacle", "things", "track", "sensors", "tools"}
_ROBOT_TAGS = {"kind", "defines", "solids", "wheels", "shells", "sensors", "tools", "articulations"}
_SOLID_TAGS = ("cuboid", "cylinder", "sphere", "belt", "propeller")
_SHELL_TAGS = ("cuboid", "cylinder", "sphere", "camera")
_SENSOR_TAGS = {
    "IR", "IRSharp", "capacitive", "inductive", "floorline", "ranger2d", "imu", "RFID",
    "beacon", "pentip", "solenoid", "spraygun",
}  # fmt: skip
_SOLID_FLAGS = ("nogravity", "metallic", "ferromagnetic", "rfidtag", "painting_target", "liquid")
_SHELL_FLAGS = ("metallic", "ferromagnetic", "rfidtag")
_JOINT_TYPES = ("Hinge", "Slider", "Universal", "Fixed", "Ball")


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
    """State of one scene load: the folder, the global parser, warnings and files read."""

    folder: Path
    defines: Defines = field(default_factory=Defines)
    warnings: list[SceneWarning] = field(default_factory=list)
    digest: hashlib._Hash = field(default_factory=hashlib.sha256)

    def name(self, path: Path) -> str:
        try:
            return str(path.relative_to(self.folder))
        except ValueError:
            return str(path)

    def read(self, path: Path) -> etree._Element:
        """Parse an included file, adding its bytes to the content hash."""
        self.digest.update(self.name(path).lower().encode() + b"\0" + path.read_bytes())
        return parse_xml(path, self.name(path))

    def texture(self, reader: Reader, el: etree._Element) -> Texture | None:
        tex = reader.first(el, "texture")
        if tex is None:
            return None
        name = reader.text(el, "texture", ("name",), "")
        scale = reader.reals(el, "texture", {"scale": 1.0})["scale"]
        path = resolve_file(self.folder, name) if name else None
        if path is None:
            reader.warn(tex, "missing-file", f"texture file {name!r} not found")
        elif read_texture(path) is None:
            reader.warn(tex, "missing-file", f"texture file {name!r} cannot be decoded as an image")
            path = None
        else:
            self.digest.update(self.name(path).lower().encode() + b"\0" + path.read_bytes())
        return Texture(name=name, path=path, scale=scale)


def _load(
    root: etree._Element, folder: Path, file: str, data: bytes, *, strict: bool, markers: bool
) -> Scene:
    if root.tag != "scene":
        raise SceneError(
            f"{file}:{root.sourceline}: root element is <{root.tag}>, expected <scene>"
        )
    st = _Loading(folder=folder)
    st.digest.update(b"scene.xml\0" + data)
    reader = Reader(file, st.defines, st.warnings)
    robots: list[Robot] = []
    obstacles: list[Obstacle] = []
    things: list[Solid] = []
    track_shapes: list[TrackShape] = []
    sensors: list[Sensor] = []
    camera: CameraMount | None = None
    for el in root:
        if not isinstance(el.tag, str):
            continue
        if el.tag not in _SCENE_TAGS:
            reader.warn(el, "unknown-tag", f"Tag <{el.tag}> not recognised")
        elif el.tag == "defines":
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
        content_hash=st.digest.hexdigest(),
    )


def _included(st: _Loading, reader: Reader, el: etree._Element, file: str | None, root_tag: str):
    """Resolve and parse a file named by a scene element; None (with a warning) if absent."""
    if not file:
        reader.warn(el, "missing-file", f"<{el.tag}> names no file")
        return None
    path = resolve_file(st.folder, file)
    if path is None:
        reader.warn(el, "missing-file", f"<{el.tag}> file {file!r} not found")
        return None
    root = st.read(path)
    if root.tag != root_tag:
        reader.warn(
            el, "ignored", f"{file}: root element <{root.tag}>, expected <{root_tag}>; not loaded"
        )
        return None
    return path, root


def _element_id(reader: Reader, el: etree._Element, default: str) -> str:
    return reader.text(el, "ID", ("name", "value"), default)


# --- robots -----------------------------------------------------------------------------


@dataclass
class _BodyBuild:
    """A robot solid while its file is read: robot-file frame, before placement."""

    name: str
    kind: str
    shape: Shape
    rotation: np.ndarray
    center: np.ndarray  # geometric centre of the shape
    offset: np.ndarray  # body origin minus centre, body axes (moves with massive shells)
    mass: float
    total_mass: float
    props: dict

    def origin(self) -> np.ndarray:
        return self.center + self.rotation @ self.offset


@dataclass
class _Attached:
    """A shell or sensor while its file is read: pose relative to the body's current origin."""

    what: str  # "shell" or "sensor"
    body: str
    position: np.ndarray
    rotation: np.ndarray
    props: dict


def _scene_robot(
    st: _Loading, reader: Reader, el: etree._Element, index: int
) -> tuple[Robot, CameraMount | None] | None:
    name = _element_id(reader, el, f"robot{index}")
    # <defines> inside <robot> go to the global parser, before the body file is read.
    for d in reader.children(el, "defines"):
        run_defines(reader, d)
    t = np.array(reader.vec(el, "pos"))
    yaw = reader.rot(el)[2]
    file = reader.text(el, "body", ("file",), "")
    got = _included(st, reader, el, file, "robot")
    if got is None:
        return None
    path, root = got
    return _robot_file(st, path, root, name, t, yaw, Source(reader.file, el.sourceline))


def _robot_file(
    st: _Loading,
    path: Path,
    root: etree._Element,
    name: str,
    t: np.ndarray,
    yaw: float,
    source: Source,
) -> tuple[Robot, CameraMount | None]:
    r = Reader(st.name(path), st.defines.copy(), st.warnings)
    bodies: list[_BodyBuild] = []
    attached: list[_Attached] = []
    joints: list[dict] = []
    wheels: list[dict] = []
    kind = ""
    for el in root:
        if not isinstance(el.tag, str):
            continue
        if el.tag not in _ROBOT_TAGS:
            r.warn(el, "unknown-tag", f"Tag <{el.tag}> not recognised")
        elif el.tag == "kind":
            kind = (el.get("value") or "").strip().lower()
        elif el.tag == "defines":
            run_defines(r, el)
        elif el.tag == "solids":
            _solids(st, r, el, bodies)
        elif el.tag == "wheels":
            _wheels(r, el, bodies, joints, wheels)
        elif el.tag == "shells":
            _shells(r, el, bodies, attached)
        elif el.tag in ("sensors", "tools"):
            _body_sensors(r, el, bodies, attached)
        else:
            _articulations(r, el, bodies, joints)
    if not bodies:
        r.warn(root, "ignored", f"robot {name!r} has no solids")
        robot = Robot(name=name, file=r.file, kind=kind, source=source)
        return robot, None
    return _place_robot(r, name, kind, bodies, attached, joints, wheels, t, yaw, source)


def _shape(r: Reader, el: etree._Element, kind: str, *, shell: bool) -> Shape:
    """Shape of a robot solid or shell from ``<size>`` and ``<radius>`` (spec §2.2, §2.3)."""
    size = r.reals(el, "size", {"x": 1.0, "y": 1.0, "z": 1.0, "radius": 1.0})
    radius_tag = r.reals(el, "radius", {"value": 1.0})["value"]
    sized_radius = size["radius"] if size["radius"] != 1.0 else radius_tag
    if kind == "cylinder":
        radius = size["x"] if shell or sized_radius == 1.0 else sized_radius
        return Shape(kind="cylinder", size=(2 * radius, 2 * radius, size["z"]))
    if kind == "sphere":
        return Shape(kind="sphere", size=(2 * sized_radius,) * 3)
    return Shape(kind="cuboid", size=(size["x"], size["y"], size["z"]))


def _surface(r: Reader, el: etree._Element, mu: float = -1.0, mu2: float = -1.0) -> Surface:
    v = r.reals(
        el,
        "surface",
        {"mu": mu, "mu2": mu2, "softness": 1e-5, "bounce": 0.0, "bounce_tresh": 0.0},
    )
    return Surface(**v)


def _flags(r: Reader, el: etree._Element, names: tuple[str, ...]) -> frozenset[str]:
    return frozenset(n for n in names if r.has(el, n))


def _solid_props(st: _Loading, r: Reader, el: etree._Element) -> dict:
    """Properties a robot solid and a thing share (mass, look, surface, flags...)."""
    mass = r.reals(
        el, "mass", {"value": 1.0, "I11": 0.0, "I22": 0.0, "I33": 0.0, "I12": 0.0, "I13": 0.0,
                     "I23": 0.0},
    )  # fmt: skip
    inertia = tuple(mass[k] for k in ("I11", "I22", "I33", "I12", "I13", "I23"))
    has_inertia = all(v > 0 for v in inertia[:3])
    id_el = r.first(el, "ID")
    id_kind = (id_el.get("kind") or "").strip().lower() if id_el is not None else ""
    forced = id_kind in ("omni", "mecanumleft", "mecanumright")
    canvas = None
    if r.has(el, "canvas"):
        c = r.reals(el, "canvas", {"width": 256, "heigth": 256})
        canvas = Canvas(width=int(c["width"]), height=int(c["heigth"]))
    mesh = None
    if r.has(el, "mesh"):
        mesh_name = r.text(el, "mesh", ("file",), "")
        m = r.reals(el, "mesh", {"scale": 1.0, "dx": 0.0, "dy": 0.0, "dz": 0.0})
        mesh_path = resolve_file(st.folder, mesh_name) if mesh_name else None
        if mesh_path is None:
            r.warn(r.first(el, "mesh"), "missing-file", f"mesh file {mesh_name!r} not found")
        mesh = MeshRef(
            name=mesh_name, path=mesh_path, scale=m["scale"], offset=(m["dx"], m["dy"], m["dz"])
        )
    drag = r.reals(el, "drag", {"coefficient": 0.0, "stokes": 1e-5, "roll": 1e-3})
    return {
        "mass": mass["value"],
        "inertia": inertia if has_inertia else None,
        "look": Look(color=r.color(el, _GREY), texture=st.texture(r, el)),
        "surface": _surface(r, el, 1.0, 0.001) if forced else _surface(r, el),
        "flags": _flags(r, el, _SOLID_FLAGS),
        "canvas": canvas,
        "mesh": mesh,
        "drag": (drag["coefficient"], drag["stokes"], drag["roll"]),
        "source": Source(r.file, el.sourceline),
    }


def _solids(st: _Loading, r: Reader, el: etree._Element, bodies: list[_BodyBuild]) -> None:
    for child in el:
        if not isinstance(child.tag, str):
            continue
        if child.tag == "defines":
            run_defines(r, child)
            continue
        if child.tag not in _SOLID_TAGS:
            continue
        name = r.text(child, "ID", ("value",), "-1")
        if name == "-1":
            r.warn(child, "ignored", f"<{child.tag}> without <ID value> is skipped, as in SimTwo")
            continue
        shape = _shape(r, child, child.tag, shell=False)
        rotation = rot_xyz(*r.rot(child))
        center = np.array(r.vec(child, "pos"))
        parent_name = r.text(child, "solid", ("id",), "")
        parent = next((b for b in bodies if b.name == parent_name), None)
        if parent is not None:
            rotation = parent.rotation @ rotation
            center = parent.rotation @ center + parent.origin()
        props = _solid_props(st, r, child)
        bodies.append(
            _BodyBuild(
                name=name,
                kind=child.tag,
                shape=shape,
                rotation=rotation,
                center=center,
                offset=np.zeros(3),
                mass=props["mass"],
                total_mass=props["mass"],
                props=props,
            )
        )


def _drive_defaults() -> dict:
    return {
        "motor": {"ri": 1.0, "li": 0.0, "ki": 0.014, "vmax": 24.0, "imax": 4.0},
        "motor_flags": {"active": True, "simple": False},
        "gear": {"ratio": 10.0},
        "encoder": {"ppr": 1000.0, "mean": 0.0, "stdev": -1.0},
        "controller": {"kp": 1.0, "ki": 0.0, "kd": 0.0, "kf": 0.0, "period": 10000.0},
        "controller_mode": "pidspeed",
        "controller_active": False,
        "friction": {"bv": 1e-5, "fc": 1e-3},
        "spring": {"k": 0.0, "zeropos": 0.0},
    }


def _read_drive(r: Reader, el: etree._Element, d: dict, suffix: str = "") -> dict:
    """Update a drive description (motor, gear, encoder, controller, friction, spring)."""
    d = {k: dict(v) if isinstance(v, dict) else v for k, v in d.items()}
    d["motor"] = r.reals(el, "motor" + suffix, d["motor"])
    for m in r.children(el, "motor" + suffix):
        for flag in ("active", "simple"):
            d["motor_flags"][flag] = r.boolean(m, flag, d["motor_flags"][flag])
    d["gear"] = r.reals(el, "gear", d["gear"])
    d["encoder"] = r.reals(el, "encoder", d["encoder"])
    d["controller"] = r.reals(el, "controller", d["controller"])
    for c in r.children(el, "controller"):
        # SimTwo resets the mode to pidspeed for a <controller> without one.
        d["controller_mode"] = (c.get("mode") or "pidspeed").strip().lower()
        d["controller_active"] = r.boolean(c, "active", d["controller_active"])
    d["friction"] = r.reals(el, "friction" + suffix, d["friction"])
    d["spring"] = r.reals(el, "spring" + suffix, d["spring"])
    return d


def _drive(d: dict) -> Drive:
    c = d["controller"]
    return Drive(
        motor=Motor(**d["motor"], **d["motor_flags"]),
        gear_ratio=d["gear"]["ratio"],
        encoder_ppr=round(d["encoder"]["ppr"]),
        encoder_mean=d["encoder"]["mean"],
        encoder_stdev=d["encoder"]["stdev"],
        controller=Controller(
            mode=d["controller_mode"],
            kp=c["kp"],
            ki=c["ki"],
            kd=c["kd"],
            kf=c["kf"],
            period=c["period"] / 1000.0,
            active=d["controller_active"],
        ),
        friction_bv=d["friction"]["bv"],
        friction_fc=d["friction"]["fc"],
        spring_k=d["spring"]["k"],
        spring_zero=math.radians(d["spring"]["zeropos"]),
    )


def _wheels(
    r: Reader,
    el: etree._Element,
    bodies: list[_BodyBuild],
    joints: list[dict],
    wheels: list[dict],
) -> None:
    """``<wheels>``: each wheel becomes a tyre solid and a hinge to the main body (spec §2.4)."""
    if not bodies:
        r.warn(el, "ignored", "<wheels> before any solid: no main body to attach to")
        return
    main = bodies[0]
    drive = _drive_defaults()
    drive["controller"].update({"kp": 0.5, "kf": 0.5, "period": 10.0})
    defaults = {
        "tyre": {"mass": 0.13, "radius": 0.09, "width": 0.03, "centerdist": 0.2},
        "surface": {"mu": 1.0, "mu2": 0.001, "softness": 0.001},
        "angle": 0.0,
        "offset": (0.0, 0.0, 0.0),
        "omni": False,
        "id": "W",
    }
    for child in el:
        if child.tag not in ("default", "wheel"):
            continue
        cur = {k: dict(v) if isinstance(v, dict) else v for k, v in defaults.items()}
        cur["tyre"] = r.reals(child, "tyre", cur["tyre"])
        cur["surface"] = r.reals(child, "surface", cur["surface"])
        cur["angle"] = math.radians(
            r.reals(child, "axis", {"angle": math.degrees(cur["angle"])})["angle"]
        )
        cur["offset"] = tuple(
            r.reals(child, "offset", dict(zip("xyz", cur["offset"], strict=True))).values()
        )
        cur["omni"] = cur["omni"] or r.has(child, "omni")
        cur["id"] = r.text(child, "ID", ("value",), cur["id"])
        cur_drive = _read_drive(r, child, drive)
        if child.tag == "default":
            defaults, drive = cur, cur_drive
            continue
        n = len(wheels)
        tyre = cur["tyre"]
        a = cur["angle"]
        base = main.origin()
        d = tyre["centerdist"]
        center = np.array(
            [base[0] + d * math.cos(a), base[1] + d * math.sin(a), tyre["radius"]]
        ) + np.array(cur["offset"])
        name = f"{cur['id']}{n}"
        props = {
            "mass": tyre["mass"],
            "inertia": None,
            "look": Look(color=_GREY),
            "surface": Surface(
                mu=cur["surface"]["mu"],
                mu2=cur["surface"]["mu2"],
                softness=cur["surface"]["softness"],
            ),
            "flags": frozenset({"omni"}) if cur["omni"] else frozenset(),
            "canvas": None,
            "mesh": None,
            "drag": (0.0, 1e-5, 1e-3),
            "source": Source(r.file, child.sourceline),
        }
        bodies.append(
            _BodyBuild(
                name=name,
                kind="wheel",
                shape=Shape(kind="cylinder", size=(2 * tyre["radius"],) * 2 + (tyre["width"],)),
                rotation=rot_z(a) @ rot_y(math.pi / 2),
                center=center,
                offset=np.zeros(3),
                mass=tyre["mass"],
                total_mass=tyre["mass"],
                props=props,
            )
        )
        joints.append(
            {
                "name": name,
                "type": "Hinge",
                "body1": name,
                "body2": main.name,
                "anchor": center,
                "axis": np.array([-math.cos(a), -math.sin(a), 0.0]),
                "axis2": np.array([0.0, 0.0, 1.0]),
                "limits": None,
                "limits2": None,
                "wrap": True,
                "drive": _drive(cur_drive),
                "drive2": None,
                "description": "",
                "draw": None,
                "source": props["source"],
            }
        )
        wheels.append(
            {
                "solid": name,
                "joint": name,
                "omni": cur["omni"],
                "angle": a,
                "radius": tyre["radius"],
                "width": tyre["width"],
                "center_distance": d,
                "source": props["source"],
            }
        )


def _shells(
    r: Reader, el: etree._Element, bodies: list[_BodyBuild], attached: list[_Attached]
) -> None:
    for child in el:
        if not isinstance(child.tag, str) or child.tag not in _SHELL_TAGS:
            continue
        body_name = r.text(child, "solid", ("id",), bodies[0].name if bodies else "")
        body = next((b for b in bodies if b.name == body_name), None)
        if body is None:
            r.warn(child, "ignored", f"shell attached to unknown solid {body_name!r}; skipped")
            continue
        kind = "cuboid" if child.tag == "camera" else child.tag
        mass = r.reals(child, "mass", {"value": 0.0})["value"]
        position = np.array(r.vec(child, "pos"))
        props = {
            "name": r.text(child, "ID", ("value",), "Shell"),
            "shape": _shape(r, child, kind, shell=True),
            "mass": mass,
            "look": Look(color=r.color(child, _GREY)),
            "surface": _surface(r, child),
            "flags": _flags(r, child, _SHELL_FLAGS),
            "is_camera": child.tag == "camera",
            "source": Source(r.file, child.sourceline),
        }
        if child.tag == "camera":
            props["focal_length"] = r.reals(child, "focal", {"length": 50.0})["length"]
            props["decimation"] = r.integer(child, "frame", "decimation", 4)
        attached.append(_Attached("shell", body.name, position, rot_xyz(*r.rot(child)), props))
        if mass > 0:
            # SimTwo re-centres the body on its new centre of mass; nothing moves visually.
            c = mass * position / (body.total_mass + mass)
            body.offset = body.offset + c
            body.total_mass += mass
            for a in attached:
                if a.body == body.name:
                    a.position = a.position - c


def _body_sensors(
    r: Reader, el: etree._Element, bodies: list[_BodyBuild], attached: list[_Attached]
) -> None:
    for child in el:
        if not isinstance(child.tag, str) or child.tag not in _SENSOR_TAGS:
            continue
        body_name = r.text(child, "solid", ("id",), bodies[0].name if bodies else "")
        if not any(b.name == body_name for b in bodies):
            r.warn(child, "ignored", f"sensor on unknown solid {body_name!r}; skipped")
            continue
        props = _sensor_props(r, child)
        attached.append(
            _Attached(
                "sensor", body_name, np.array(r.vec(child, "pos")), rot_xyz(*r.rot(child)), props
            )
        )


def _sensor_props(r: Reader, el: etree._Element) -> dict:
    beam = r.reals(
        el,
        "beam",
        {"length": 0.8, "initial_width": 0.01, "final_width": 0.015, "angle": 30.0, "rays": 9},
    )
    noise = None
    if r.has(el, "noise"):
        noise = r.reals(
            el,
            "noise",
            {"var_k": 0.0, "var_d": 0.0, "offset": 0.0, "gain": 1.0, "stdev": 0.0, "stdev_p": 0.0},
        )
    force = r.reals(el, "force", {"fmax": 1.0, "k1": 0.0, "k2": 1.0})
    return {
        "kind": el.tag,
        "name": r.text(el, "ID", ("value", "name"), ""),
        "absolute_coords": r.has(el, "absolute_coords"),
        "beam": Beam(
            length=beam["length"],
            initial_width=beam["initial_width"],
            final_width=beam["final_width"],
            angle=math.radians(beam["angle"]),
            rays=round(beam["rays"]),
        ),
        "tags": tuple((t.get("value") or "").strip() for t in r.children(el, "tag")),
        "period": r.reals(el, "period", {"value": 0.01})["value"],
        "noise": noise,
        "force": (force["fmax"], force["k1"], force["k2"]),
        "color": r.color(el, _GREY),
        "source": Source(r.file, el.sourceline),
    }


def _articulations(
    r: Reader, el: etree._Element, bodies: list[_BodyBuild], joints: list[dict]
) -> None:
    drive = _drive_defaults()
    drive2 = _drive_defaults()
    draw: tuple[float, float, RGBA] | None = None
    names = {b.name: b for b in bodies}
    for child in el:
        if child.tag not in ("default", "joint"):
            continue
        cur = _read_drive(r, child, drive)
        cur2 = _read_drive(r, child, drive2, "2")
        cur_draw = draw
        if r.has(child, "draw"):
            d = r.reals(child, "draw", {"radius": -1.0, "height": 0.05})
            colour = r.rgb24(r.first(child, "draw"), "rgb24", (0.0, 0.0, 0x80 / 255, 1.0))
            cur_draw = (d["radius"], d["height"], colour)
        if child.tag == "default":
            drive, drive2, draw = cur, cur2, cur_draw
            continue
        name = r.text(child, "ID", ("value",), "-1")
        jtype = r.text(child, "type", ("value",), "")
        if jtype not in _JOINT_TYPES:
            what = f"type {jtype!r}" if jtype else "no <type>"
            r.warn(child, "ignored", f"joint {name!r} has {what}; choose from {_JOINT_TYPES}")
            continue
        ends = []
        for b_attr, s_attr in (("B1", "S1"), ("B2", "S2")):
            ident = r.text(child, "connect", (s_attr, b_attr), "")
            ends.append(ident)
        resolved: list[str | None] = []
        for ident in ends:
            if ident.lower() in ("0", "world"):
                resolved.append(None)
            elif ident in names:
                resolved.append(ident)
            else:
                r.warn(
                    child, "ignored", f"joint {name!r} connects unknown solid {ident!r}; skipped"
                )
                break
        else:
            frame_name = r.text(child, "solid", ("id",), "")
            frame = names.get(frame_name)
            rot = frame.rotation if frame else np.eye(3)
            org = frame.origin() if frame else np.zeros(3)
            axis = r.reals(child, "axis", {"x": 0.0, "y": 0.0, "z": 1.0})
            axis2 = r.reals(child, "axis2", {"x": 0.0, "y": 0.0, "z": 1.0})
            wrap = True
            for a in r.children(child, "axis"):
                wrap = r.boolean(a, "wrap", wrap)
            linear = jtype == "Slider"
            joints.append(
                {
                    "name": name,
                    "type": jtype,
                    "body1": resolved[0],
                    "body2": resolved[1],
                    "anchor": rot @ np.array(r.vec(child, "pos")) + org,
                    "axis": rot @ _unit(axis),
                    "axis2": rot @ _unit(axis2),
                    "limits": _limits(r, child, "limits", linear),
                    "limits2": _limits(r, child, "limits2", linear),
                    "wrap": wrap,
                    "drive": _drive(cur),
                    "drive2": _drive(cur2) if jtype == "Universal" else None,
                    "description": r.text(child, "desc", ("Eng",), ""),
                    "draw": cur_draw,
                    "source": Source(r.file, child.sourceline),
                }
            )


def _unit(v: dict[str, float]) -> np.ndarray:
    a = np.array([v["x"], v["y"], v["z"]])
    n = np.linalg.norm(a)
    return a / n if n > 0 else np.array([0.0, 0.0, 1.0])


def _limits(r: Reader, el: etree._Element, tag: str, linear: bool) -> tuple[float, float] | None:
    if not r.has(el, tag):
        return None
    v = r.reals(el, tag, {"Min": -360.0, "Max": 360.0})
    if linear:
        return (v["Min"], v["Max"])
    lo, hi = math.radians(v["Min"]), math.radians(v["Max"])
    # ODE treats a hinge limit beyond ±pi as no limit at all.
    if lo < -math.pi and hi > math.pi:
        return None
    return (lo, hi)


def _place_robot(
    r: Reader,
    name: str,
    kind: str,
    bodies: list[_BodyBuild],
    attached: list[_Attached],
    joints: list[dict],
    wheels: list[dict],
    t: np.ndarray,
    yaw: float,
    source: Source,
) -> tuple[Robot, CameraMount | None]:
    """Place a robot built in its file's frame at the scene's pos and yaw (spec §1.3)."""
    p0 = bodies[0].origin()
    rz = rot_z(yaw)

    def place(p: np.ndarray) -> np.ndarray:
        return rz @ (p - p0) + p0 + t

    solids = tuple(
        Solid(
            name=b.name,
            kind=b.kind,
            shape=b.shape,
            pose=pose_from(rz @ b.rotation, place(b.origin())),
            shape_offset=tuple(float(v) for v in -b.offset),
            **b.props,
        )
        for b in bodies
    )
    shells: list[Shell] = []
    sensors: list[Sensor] = []
    mount: CameraMount | None = None
    for a in attached:
        pose = pose_from(a.rotation, a.position)
        if a.what == "shell":
            props = dict(a.props)
            focal = props.pop("focal_length", None)
            decimation = props.pop("decimation", None)
            shells.append(Shell(body=a.body, pose=pose, **props))
            if props["is_camera"]:
                mount = CameraMount(
                    robot=-1,
                    body=a.body,
                    name=props["name"],
                    pose=pose,
                    focal_length=focal,
                    decimation=decimation,
                    source=props["source"],
                )
        else:
            sensors.append(Sensor(body=a.body, pose=pose, **a.props))
    placed_joints = tuple(
        Joint(
            **{
                **j,
                "anchor": tuple(float(v) for v in place(j["anchor"])),
                "axis": tuple(float(v) for v in rz @ j["axis"]),
                "axis2": tuple(float(v) for v in rz @ j["axis2"]),
            }
        )
        for j in joints
    )
    robot = Robot(
        name=name,
        file=r.file,
        kind=kind,
        solids=solids,
        shells=tuple(shells),
        joints=placed_joints,
        wheels=tuple(Wheel(**w) for w in wheels),
        sensors=tuple(sensors),
        origin=tuple(float(v) for v in p0),
        placement=tuple(float(v) for v in t),
        placement_yaw=yaw,
        source=source,
    )
    return robot, mount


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
    r = Reader(st.name(path), st.defines, st.warnings)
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
    p_l = np.array(r.vec(el, "pos"))
    r_l = rot_xyz(*r.rot(el))
    local_name = r.text(el, "ID", ("name", "value"), "")
    if not local_name:
        local_name = "Obstacle at ({:.1f}, {:.1f}, {:.1f})".format(*p_l)
    texture = st.texture(r, el)
    canvas = None
    if r.has(el, "canvas"):
        c = r.reals(el, "canvas", {"width": 256, "heigth": 256})
        canvas = Canvas(width=int(c["width"]), height=int(c["heigth"]))
    return Obstacle(
        name=group + local_name,
        shape=shape,
        # SimTwo composes group rotations in the reverse order: R_l·R_o (spec §1.3).
        pose=pose_from(r_l @ r_o, r_o @ p_l + p_o),
        look=Look(color=r.color(el, _GREY), texture=texture),
        surface=_surface(r, el),
        canvas=canvas,
        group=group,
        source=Source(r.file, el.sourceline),
    )


def _things_file(st: _Loading, reader: Reader, el: etree._Element) -> list[Solid]:
    got = _included(st, reader, el, (el.get("file") or "").strip(), "things")
    if got is None:
        return []
    path, root = got
    r = Reader(st.name(path), st.defines.copy(), st.warnings)
    out: list[Solid] = []
    for child in root:
        if not isinstance(child.tag, str):
            continue
        if child.tag == "defines":
            run_defines(r, child)
            continue
        if child.tag not in _SOLID_TAGS:
            continue
        name = r.text(child, "ID", ("value",), "-1")
        if name == "-1":
            r.warn(child, "ignored", f"<{child.tag}> without <ID value> is skipped, as in SimTwo")
            continue
        out.append(
            Solid(
                name=name,
                kind=child.tag,
                shape=_shape(r, child, child.tag, shell=False),
                pose=pose_from(rot_xyz(*r.rot(child)), r.vec(child, "pos")),
                **_solid_props(st, r, child),
            )
        )
    return out


def _track_file(st: _Loading, reader: Reader, el: etree._Element) -> list[TrackShape]:
    got = _included(st, reader, el, (el.get("file") or "").strip(), "track")
    if got is None:
        return []
    path, root = got
    return tracks.read_track(Reader(st.name(path), st.defines.copy(), st.warnings), root)


def _sensors_file(st: _Loading, reader: Reader, el: etree._Element) -> list[Sensor]:
    got = _included(st, reader, el, (el.get("file") or "").strip(), el.tag)
    if got is None:
        return []
    path, root = got
    r = Reader(st.name(path), st.defines.copy(), st.warnings)
    out: list[Sensor] = []
    for child in root:
        if not isinstance(child.tag, str):
            continue
        if child.tag == "defines":
            run_defines(r, child)
        elif child.tag in _SENSOR_TAGS:
            pose = pose_from(rot_xyz(*r.rot(child)), r.vec(child, "pos"))
            out.append(Sensor(body=None, pose=pose, **_sensor_props(r, child)))
    return out
