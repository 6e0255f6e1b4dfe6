"""Reading a SimTwo robot file and placing the robot in the scene (spec §1.3, §2.1–§2.6)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from lxml import etree

from scenes import bodies
from scenes.errors import SceneWarning
from scenes.expressions import Defines
from scenes.model import (
    DECIMATION,
    FOCAL_LENGTH,
    GREY,
    CameraMount,
    Controller,
    Drive,
    Joint,
    Look,
    Motor,
    Robot,
    Sensor,
    Shape,
    Shell,
    Solid,
    Source,
    Surface,
    Wheel,
)
from scenes.placement import placed
from scenes.transforms import pose_from, rot_ray, rot_xyz, rot_y, rot_z
from scenes.xmlfiles import SceneFiles
from scenes.xmlvalues import Reader, run_defines

CONTROLLER_MODES = ("pidspeed", "pidposition", "state")  # as a robot file names them
_ROBOT_TAGS = {"kind", "defines", "solids", "wheels", "shells", "sensors", "tools", "articulations"}
_SHELL_TAGS = ("cuboid", "cylinder", "sphere", "camera")
_KINDS = ("omni3", "omni4", "wheelchair", "humanoid", "belt")
_JOINT_TYPES = ("Hinge", "Slider", "Universal", "Fixed", "Ball")
# <wheels> defaults differ from joints' (spec §2.4): controller Kp 0.5, Kf 0.5, 10 ms.
_WHEEL_DRIVE = Drive(controller=Controller(kp=0.5, kf=0.5, period=0.010))


@dataclass
class _Body:
    """A solid while its robot file is read: robot-file frame, before placement.

    offset: body origin minus the shape's centre, in body axes; massive shells move it.
    """

    name: str
    kind: str
    shape: Shape
    rotation: np.ndarray
    center: np.ndarray
    props: dict[str, Any]
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    total_mass: float = 0.0

    def origin(self) -> np.ndarray:
        return self.center + self.rotation @ self.offset


@dataclass
class _Attached:
    """A shell or sensor while its file is read: pose relative to the body's current origin."""

    what: str  # "shell" or "sensor"
    body: str
    position: np.ndarray
    rotation: np.ndarray
    props: dict[str, Any]


@dataclass
class _RobotBuild:
    reader: Reader
    files: SceneFiles
    bodies: list[_Body] = field(default_factory=list)
    attached: list[_Attached] = field(default_factory=list)
    joints: list[Joint] = field(default_factory=list)  # in the robot file's frame
    wheels: list[Wheel] = field(default_factory=list)
    kind: str = ""

    def body(self, name: str) -> _Body | None:
        return next((b for b in self.bodies if b.name == name), None)


def read_robot(
    files: SceneFiles,
    defines: Defines,
    warnings: list[SceneWarning],
    root: etree._Element,
    file: str,
    name: str,
    position: np.ndarray,
    yaw: float,
    source: Source,
) -> tuple[Robot, CameraMount | None]:
    """A robot file's robot, placed at the scene's ``<pos>`` (m) and ``<rot_deg z>`` (rad).

    The file is read with a copy of the global constants (its own never leak out); its
    warnings join `warnings`. Returns the robot and its camera mount (with robot index -1:
    the caller knows the index).
    """
    b = _RobotBuild(Reader(file, defines.copy(), warnings), files)
    r = b.reader
    for el in r.elements(root, _ROBOT_TAGS):
        if el.tag == "kind":
            kind = (el.get("value") or "").strip().lower()
            b.kind = kind if kind in _KINDS else b.kind  # SimTwo stores only these
        elif el.tag == "defines":
            run_defines(r, el)
        elif el.tag == "solids":
            _solids(b, el)
        elif el.tag == "wheels":
            _wheels(b, el)
        elif el.tag == "shells":
            _shells(b, el)
        elif el.tag in ("sensors", "tools"):
            _sensors(b, el)
        else:
            _articulations(b, el)
    if not b.bodies:
        r.warn(root, "ignored", f"robot {name!r} has no solids")
        return Robot(name=name, file=file, kind=b.kind, source=source), None
    return _place(b, name, file, position, yaw, source)


def _solids(b: _RobotBuild, el: etree._Element) -> None:
    r = b.reader
    for child, name in bodies.solid_elements(r, el):
        rotation = rot_xyz(*r.rot(child))
        center = np.array(r.vec(child, "pos"))
        parent = b.body(r.text(child, "solid", ("id",), ""))
        if parent is not None:  # given in an earlier solid's frame
            rotation = parent.rotation @ rotation
            center = parent.rotation @ center + parent.origin()
        props = bodies.solid_props(b.files, r, child)
        shape = bodies.shape(r, child, child.tag, shell=False)
        b.bodies.append(
            _Body(name, child.tag, shape, rotation, center, props, total_mass=props["mass"])
        )


def _drive(r: Reader, el: etree._Element, d: Drive, suffix: str = "") -> Drive:
    """A drive updated from `el`'s motor, gear, encoder, controller, friction and spring."""
    m = d.motor
    motor = r.reals(
        el, "motor" + suffix, {"ri": m.ri, "li": m.li, "ki": m.ki, "vmax": m.vmax, "imax": m.imax}
    )
    active, simple = m.active, m.simple
    for child in r.children(el, "motor" + suffix):
        active = r.boolean(child, "active", active)
        simple = r.boolean(child, "simple", simple)
    encoder = r.reals(
        el, "encoder", {"ppr": d.encoder_ppr, "mean": d.encoder_mean, "stdev": d.encoder_stdev}
    )
    c = d.controller
    gains = r.reals(el, "controller" + suffix, {"kp": c.kp, "ki": c.ki, "kd": c.kd, "kf": c.kf,
                                       "period": c.period * 1000})  # fmt: skip
    period = gains.pop("period")  # the XML's is in milliseconds
    mode, on = c.mode, c.active
    for child in r.children(el, "controller" + suffix):
        # SimTwo resets the mode to pidspeed for a <controller> without one, and compares
        # the name as written: any other (StateFeedback, PIDSpeed) keeps the mode it had.
        named = (child.get("mode") or "pidspeed").strip()
        if named in CONTROLLER_MODES:
            mode = named
        else:
            r.warn(child, "ignored", f"<controller mode={named!r}>: SimTwo knows only "
                   f"{', '.join(CONTROLLER_MODES)} (as written) and keeps mode {mode}")  # fmt: skip
        on = r.boolean(child, "active", on)
    friction = r.reals(el, "friction" + suffix, {"bv": d.friction_bv, "fc": d.friction_fc})
    spring = r.reals(
        el, "spring" + suffix, {"k": d.spring_k, "zeropos": math.degrees(d.spring_zero)}
    )
    return Drive(
        motor=Motor(**motor, active=active, simple=simple),
        gear_ratio=r.reals(el, "gear", {"ratio": d.gear_ratio})["ratio"],
        encoder_ppr=round(encoder["ppr"]),
        encoder_mean=encoder["mean"],
        encoder_stdev=encoder["stdev"],
        controller=Controller(mode=mode, active=on, **gains, period=period / 1000),
        friction_bv=friction["bv"],
        friction_fc=friction["fc"],
        spring_k=spring["k"],
        spring_zero=math.radians(spring["zeropos"]),
    )


@dataclass(frozen=True)
class _WheelDefaults:
    tyre: dict[str, float]
    surface: dict[str, float]
    angle_deg: float = 0.0
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    omni: bool = False
    ident: str = "W"
    drive: Drive = _WHEEL_DRIVE


def _wheels(b: _RobotBuild, el: etree._Element) -> None:
    """``<wheels>``: each wheel becomes a tyre solid hinged to the main body (spec §2.4)."""
    r = b.reader
    if not b.bodies:
        r.warn(el, "ignored", "<wheels> before any solid: no main body to attach to")
        return
    main = b.bodies[0]
    defaults = _WheelDefaults(
        tyre={"mass": 0.13, "radius": 0.09, "width": 0.03, "centerdist": 0.2},
        surface={"mu": 1.0, "mu2": 0.001, "softness": 0.001},
    )
    for child in el:
        if child.tag not in ("default", "wheel"):
            continue
        offset = r.reals(child, "offset", dict(zip("xyz", defaults.offset, strict=True)))
        cur = _WheelDefaults(
            tyre=r.reals(child, "tyre", defaults.tyre),
            surface=r.reals(child, "surface", defaults.surface),
            angle_deg=r.reals(child, "axis", {"angle": defaults.angle_deg})["angle"],
            offset=(offset["x"], offset["y"], offset["z"]),
            omni=defaults.omni or r.has(child, "omni"),
            ident=r.text(child, "ID", ("value",), defaults.ident),
            drive=_drive(r, child, defaults.drive),
        )
        if child.tag == "default":
            defaults = cur
            continue
        n = len(b.wheels)
        a = math.radians(cur.angle_deg)
        radius, d = cur.tyre["radius"], cur.tyre["centerdist"]
        # In the robot file's frame, as SimTwo's CreateWheel places it.
        center = np.array([d * math.cos(a), d * math.sin(a), radius]) + np.asarray(cur.offset)
        name = f"{cur.ident}{n}"
        source = Source(r.file, child.sourceline)
        # A tyre takes `Solid`'s defaults for what a wheel element cannot set.
        props = {
            "mass": cur.tyre["mass"],
            "surface": Surface(**cur.surface),
            "flags": frozenset({"omni"}) if cur.omni else frozenset(),
            "source": source,
        }
        tyre = Shape(kind="cylinder", size=(2 * radius, 2 * radius, cur.tyre["width"]))
        # The tyre's axis (local z) rolled horizontal, pointing out along the azimuth.
        rotation = rot_z(a) @ rot_y(math.pi / 2)
        b.bodies.append(
            _Body(name, "wheel", tyre, rotation, center, props, total_mass=cur.tyre["mass"])
        )
        b.joints.append(
            Joint(
                name=name,
                type="Hinge",
                body1=name,
                body2=main.name,
                anchor=_vec3(center),
                axis=(-math.cos(a), -math.sin(a), 0.0),
                drive=cur.drive,
                source=source,
            )
        )
        b.wheels.append(
            Wheel(
                solid=name,
                joint=name,
                omni=cur.omni,
                angle=a,
                radius=radius,
                width=cur.tyre["width"],
                center_distance=d,
                source=source,
            )
        )


def _shells(b: _RobotBuild, el: etree._Element) -> None:
    r = b.reader
    for child in el:
        if not isinstance(child.tag, str) or child.tag not in _SHELL_TAGS:
            continue
        body_name = r.text(child, "solid", ("id",), b.bodies[0].name if b.bodies else "")
        body = b.body(body_name)
        if body is None:
            r.warn(child, "ignored", f"shell attached to unknown solid {body_name!r}; skipped")
            continue
        kind = "cuboid" if child.tag == "camera" else child.tag
        mass = r.reals(child, "mass", {"value": 0.0})["value"]
        position = np.array(r.vec(child, "pos"))
        props: dict[str, Any] = {
            "name": r.text(child, "ID", ("value",), "Shell"),
            "shape": bodies.shape(r, child, kind, shell=True),
            "mass": mass,
            "look": Look(color=r.color(child, GREY)),
            "surface": bodies.surface(r, child),
            **bodies.shell_marks(r, child),
            "is_camera": child.tag == "camera",
            "source": Source(r.file, child.sourceline),
        }
        if child.tag == "camera":
            props["focal_length"] = r.reals(child, "focal", {"length": FOCAL_LENGTH})["length"]
            props["decimation"] = r.integer(child, "frame", "decimation", DECIMATION)
        b.attached.append(_Attached("shell", body.name, position, rot_xyz(*r.rot(child)), props))
        if mass > 0 and body.total_mass + mass <= 0:
            r.warn(child, "ignored", f"shell mass {mass} on a body of mass {body.total_mass}")
        elif mass > 0:
            # SimTwo re-centres the body on its new centre of mass; nothing moves visually.
            c = mass * position / (body.total_mass + mass)
            body.offset = body.offset + c
            body.total_mass += mass
            for a in b.attached:
                if a.body == body.name:
                    a.position = a.position - c


def _sensors(b: _RobotBuild, el: etree._Element) -> None:
    r = b.reader
    for child in el:
        if not isinstance(child.tag, str) or child.tag not in bodies.SENSOR_TAGS:
            continue
        body_name = r.text(child, "solid", ("id",), b.bodies[0].name if b.bodies else "")
        if b.body(body_name) is None:
            r.warn(child, "ignored", f"sensor on unknown solid {body_name!r}; skipped")
            continue
        b.attached.append(
            _Attached(
                "sensor",
                body_name,
                np.array(r.vec(child, "pos")),
                rot_ray(*r.rot(child)),
                bodies.sensor_props(r, child),
            )
        )


def _articulations(b: _RobotBuild, el: etree._Element) -> None:
    r = b.reader
    drive = drive2 = Drive()
    draw: tuple[float, float, tuple[float, float, float, float]] = (
        -1.0,
        0.05,
        (0.0, 0.0, 0x80 / 255, 1.0),  # SimTwo's: no marker, $800000 dark blue
    )
    for child in el:
        if child.tag not in ("default", "joint"):
            continue
        cur, cur2 = _drive(r, child, drive), _drive(r, child, drive2, "2")
        cur_draw = draw
        if r.has(child, "draw"):  # updates what <default> set, attribute by attribute
            d = r.reals(child, "draw", {"radius": draw[0], "height": draw[1]})
            colour = draw[2]
            for el_draw in r.children(child, "draw"):
                colour = r.rgb24(el_draw, "rgb24", colour)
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
        ends: list[str | None] = []
        for s_attr, b_attr in (("S1", "B1"), ("S2", "B2")):
            ident = r.text(child, "connect", (s_attr, b_attr), "")
            if ident.lower() in ("0", "world"):
                ends.append(None)
            elif b.body(ident) is not None:
                ends.append(ident)
            else:
                r.warn(
                    child, "ignored", f"joint {name!r} connects unknown solid {ident!r}; skipped"
                )
                break
        if len(ends) < 2:
            continue
        if ends[0] is None:  # SimTwo always makes the named solid body 1, the world body 2
            ends.reverse()
        frame = b.body(r.text(child, "solid", ("id",), ""))
        rot = frame.rotation if frame else np.eye(3)
        org = frame.origin() if frame else np.zeros(3)
        wrap = True
        for a in r.children(child, "axis"):
            wrap = r.boolean(a, "wrap", wrap)
        linear = jtype == "Slider"
        b.joints.append(
            Joint(
                name=name,
                type=jtype,
                body1=ends[0],
                body2=ends[1],
                anchor=_vec3(rot @ np.array(r.vec(child, "pos")) + org),
                axis=_vec3(rot @ _unit(r.reals(child, "axis", {"x": 0.0, "y": 0.0, "z": 1.0}))),
                axis2=_vec3(rot @ _unit(r.reals(child, "axis2", {"x": 0.0, "y": 0.0, "z": 1.0}))),
                limits=_limits(r, child, "limits", linear),
                limits2=_limits(r, child, "limits2", linear),
                wrap=wrap,
                drive=cur,
                drive2=cur2 if jtype == "Universal" else None,
                description=r.text(child, "desc", ("Eng",), ""),
                draw=cur_draw,
                source=Source(r.file, child.sourceline),
            )
        )


def _unit(v: dict[str, float]) -> np.ndarray:
    a = np.array([v["x"], v["y"], v["z"]])
    n = np.linalg.norm(a)
    return a / n if n > 0 else np.array([0.0, 0.0, 1.0])


def _limits(r: Reader, el: etree._Element, tag: str, linear: bool) -> tuple[float, float] | None:
    """Joint limits: metres for sliders, else degrees read and returned in radians."""
    if not r.has(el, tag):
        return None
    v = r.reals(el, tag, {"Min": -360.0, "Max": 360.0})
    if linear:
        return (v["Min"], v["Max"])
    lo, hi = math.radians(v["Min"]), math.radians(v["Max"])
    # ODE ignores a hinge stop beyond ±pi: that side is unlimited.
    lo = -math.inf if lo < -math.pi else lo
    hi = math.inf if hi > math.pi else hi
    return None if (lo, hi) == (-math.inf, math.inf) else (lo, hi)


def _vec3(v: np.ndarray) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def _place(
    b: _RobotBuild, name: str, file: str, t: np.ndarray, yaw: float, source: Source
) -> tuple[Robot, CameraMount | None]:
    """Place a robot built in its file's frame (spec §1.3): turn by `yaw` about the main
    body, whose origin P0 ends at P0 + t."""
    p0 = b.bodies[0].origin()
    rz = rot_z(yaw)
    solids = tuple(
        Solid(
            name=body.name,
            kind=body.kind,
            shape=body.shape,
            pose=pose_from(rz @ body.rotation, placed(body.origin(), p0, rz, t)),
            shape_offset=_vec3(-body.offset),
            **body.props,
        )
        for body in b.bodies
    )
    shells: list[Shell] = []
    sensors: list[Sensor] = []
    mount: CameraMount | None = None
    for a in b.attached:
        pose = pose_from(a.rotation, a.position)
        if a.what == "sensor":
            sensors.append(Sensor(body=a.body, pose=pose, **a.props))
            continue
        props = dict(a.props)
        focal = props.pop("focal_length", None)
        decimation = props.pop("decimation", None)
        shells.append(Shell(body=a.body, pose=pose, **props))
        if props["is_camera"]:  # the last camera loaded wins
            mount = CameraMount(
                robot=-1,
                body=a.body,
                name=props["name"],
                pose=pose,
                focal_length=focal,
                decimation=decimation,
                source=props["source"],
            )
    joints = tuple(
        replace(
            j,
            anchor=_vec3(placed(np.asarray(j.anchor), p0, rz, t)),
            axis=_vec3(rz @ np.asarray(j.axis)),
            axis2=_vec3(rz @ np.asarray(j.axis2)),
        )
        for j in b.joints
    )
    robot = Robot(
        name=name,
        file=file,
        kind=b.kind,
        solids=solids,
        shells=tuple(shells),
        joints=joints,
        wheels=tuple(b.wheels),
        sensors=tuple(sensors),
        origin=_vec3(p0),
        placement=_vec3(t),
        placement_yaw=yaw,
        source=source,
    )
    return robot, mount
