"""Properties that robot solids, shells, things and sensors share (spec §2.2, §2.3, §2.6)."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

from lxml import etree

from scenes.model import GREY, Beam, Canvas, Look, MeshRef, Shape, Source, Surface, Texture
from scenes.textures import read_texture
from scenes.xmlfiles import SceneFiles
from scenes.xmlvalues import Reader, run_defines

SOLID_TAGS = ("cuboid", "cylinder", "sphere", "belt", "propeller")
SENSOR_TAGS = frozenset({
    "IR", "IRSharp", "capacitive", "inductive", "floorline", "ranger2d", "imu", "RFID",
    "beacon", "pentip", "solenoid", "spraygun",
})  # fmt: skip
_SOLID_FLAGS = ("nogravity", "metallic", "ferromagnetic", "rfidtag", "painting_target", "liquid")
SHELL_FLAGS = ("metallic", "ferromagnetic", "rfidtag")


def solid_elements(r: Reader, el: etree._Element) -> Iterator[tuple[etree._Element, str]]:
    """The solids of a ``<solids>`` or ``<things>`` element, as (element, ID).

    ``<defines>`` among them apply in document order; a solid without ``<ID value>`` is
    skipped, as SimTwo does, with a warning.
    """
    for child in el:
        if not isinstance(child.tag, str):
            continue
        if child.tag == "defines":
            run_defines(r, child)
        elif child.tag in SOLID_TAGS:
            name = r.text(child, "ID", ("value",), "-1")
            if name == "-1":
                r.warn(
                    child, "ignored", f"<{child.tag}> without <ID value> is skipped, as in SimTwo"
                )
            else:
                yield child, name


def texture(files: SceneFiles, r: Reader, el: etree._Element) -> Texture | None:
    """``<texture name scale>``; a missing or undecodable file warns and keeps path None."""
    tex = r.first(el, "texture")
    if tex is None:
        return None
    name = r.text(el, "texture", ("name",), "")
    scale = r.reals(el, "texture", {"scale": 1.0})["scale"]
    if not name:
        return None  # SimTwo applies nothing
    path = files.resolve(name)
    if path is None:
        r.warn(tex, "missing-file", f"texture file {name!r} not found")
    elif read_texture(path) is None:
        r.warn(tex, "missing-file", f"texture file {name!r} cannot be decoded as an image")
        path = None
    else:
        files.add(path)
    return Texture(name=name, path=path, scale=scale)


def shape(r: Reader, el: etree._Element, kind: str, *, shell: bool) -> Shape:
    """Shape of a robot solid or shell from ``<size>`` and ``<radius>`` (spec §2.2, §2.3).

    Solid cylinders take a radius that differs from 1 (``<size radius>`` or ``<radius>``),
    else ``size x``; shell cylinders always ``size x``. Spheres take the radius.
    """
    size = r.reals(el, "size", {"x": 1.0, "y": 1.0, "z": 1.0, "radius": 1.0})
    radius_tag = r.reals(el, "radius", {"value": 1.0})["value"]
    radius = size["radius"] if size["radius"] != 1.0 else radius_tag
    if kind == "cylinder":
        rad = size["x"] if shell or radius == 1.0 else radius
        return checked(r, el, Shape(kind="cylinder", size=(2 * rad, 2 * rad, size["z"])))
    if kind == "sphere":
        return checked(r, el, Shape(kind="sphere", size=(2 * radius,) * 3))
    return checked(r, el, Shape(kind="cuboid", size=(size["x"], size["y"], size["z"])))


def checked(r: Reader, el: etree._Element, shape: Shape) -> Shape:
    """The shape, with a warning when it has no volume (it is then neither drawn nor
    colliding in the PyBullet world; ODE would make a degenerate geom)."""
    if not shape.has_volume:
        r.warn(el, "ignored", f"<{el.tag}> has size {shape.size}: not drawn, not colliding")
    return shape


def surface(r: Reader, el: etree._Element, mu: float = -1.0, mu2: float = -1.0) -> Surface:
    """``<surface mu mu2 softness bounce bounce_tresh>``."""
    v = r.reals(
        el, "surface", {"mu": mu, "mu2": mu2, "softness": 1e-5, "bounce": 0.0, "bounce_tresh": 0.0}
    )
    return Surface(**v)


def flags(r: Reader, el: etree._Element, names: tuple[str, ...]) -> frozenset[str]:
    """The flag elements (``<metallic/>`` and the like) present on `el`."""
    return frozenset(n for n in names if r.has(el, n))


def shell_marks(r: Reader, el: etree._Element) -> dict[str, Any]:
    """A shell's flags (``<metallic/>`` and the like) and its ``<tag value>`` (GetShellTag)."""
    return {"flags": flags(r, el, SHELL_FLAGS), "tag": r.text(el, "tag", ("value",), "")}


def canvas(r: Reader, el: etree._Element) -> Canvas | None:
    """``<canvas width heigth>`` (SimTwo's spelling), or None."""
    if not r.has(el, "canvas"):
        return None
    c = r.reals(el, "canvas", {"width": 256, "heigth": 256})
    return Canvas(width=int(c["width"]), height=int(c["heigth"]))


def solid_props(files: SceneFiles, r: Reader, el: etree._Element) -> dict[str, Any]:
    """The `Solid` fields a robot solid and a thing share: mass, look, surface, flags..."""
    mass = r.reals(el, "mass", {"value": 1.0, **dict.fromkeys(("I11", "I22", "I33"), 0.0),
                                **dict.fromkeys(("I12", "I13", "I23"), 0.0)})  # fmt: skip
    inertia = tuple(mass[k] for k in ("I11", "I22", "I33", "I12", "I13", "I23"))
    id_el = r.first(el, "ID")
    id_kind = (id_el.get("kind") or "").strip().lower() if id_el is not None else ""
    # Omni and mecanum rollers force their contact: mu 1, mu2 0.001.
    forced = id_kind in ("omni", "mecanumleft", "mecanumright")
    mesh = None
    if r.has(el, "mesh"):
        name = r.text(el, "mesh", ("file",), "")
        m = r.reals(el, "mesh", {"scale": 1.0, "dx": 0.0, "dy": 0.0, "dz": 0.0})
        path = files.resolve(name)
        if path is None:
            r.warn(r.first(el, "mesh"), "missing-file", f"mesh file {name!r} not found")
        mesh = MeshRef(name=name, path=path, scale=m["scale"], offset=(m["dx"], m["dy"], m["dz"]))
    drag = r.reals(el, "drag", {"coefficient": 0.0, "stokes": 1e-5, "roll": 1e-3})
    return {
        "mass": mass["value"],
        "inertia": inertia if all(v > 0 for v in inertia[:3]) else None,
        "look": Look(color=r.color(el, GREY), texture=texture(files, r, el)),
        "surface": surface(r, el, 1.0, 0.001) if forced else surface(r, el),
        "flags": flags(r, el, _SOLID_FLAGS),
        "canvas": canvas(r, el),
        "mesh": mesh,
        "drag": (drag["coefficient"], drag["stokes"], drag["roll"]),
        "tag": r.text(el, "tag", ("value",), ""),
        "source": Source(r.file, el.sourceline),
    }


def sensor_props(r: Reader, el: etree._Element) -> dict[str, Any]:
    """The `Sensor` fields of a sensor element, apart from its body and pose."""
    beam = r.reals(
        el,
        "beam",
        {"length": 0.8, "initial_width": 0.01, "final_width": 0.015, "angle": 30.0, "rays": 9},
    )
    noise = None
    if r.has(el, "noise"):
        names = ("var_k", "var_d", "offset", "gain", "stdev", "stdev_p")
        noise = r.reals(el, "noise", {n: 1.0 if n == "gain" else 0.0 for n in names})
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
        "color": r.color(el, GREY),
        "source": Source(r.file, el.sourceline),
    }
