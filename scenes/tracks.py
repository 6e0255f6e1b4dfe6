"""SimTwo ``<track>`` files (floor drawings) as flat world polygons (spec §2.8)."""

from __future__ import annotations

import math

from lxml import etree

from scenes.model import GREY, RGBA, Source, TrackShape
from scenes.xmlvalues import Reader, run_defines

Polygon = tuple[tuple[float, float], ...]
_DEFAULT_COLOR: RGBA = GREY  # $808080
_MAX_COPIES = 1000  # repeats of one shape
_MAX_SEGMENTS = 720  # quads of one arc


def read_track(r: Reader, root: etree._Element) -> list[TrackShape]:
    """Every polygon, line and arc of a track file, with repeats and clones expanded.

    A line is a rectangle with one corner at ``<position x y>``, ``length`` along
    ``angle`` (degrees from +x) and ``width`` to its left; an arc is an annular sector
    drawn as one quad per ``step`` degrees. Clones mirror a shape: ``clone_hflip`` x → -x,
    ``clone_vflip`` y → -y, ``clone_hvflip`` both.
    """
    out: list[TrackShape] = []
    for el in root:
        if not isinstance(el.tag, str):
            continue
        if el.tag == "defines":
            run_defines(r, el)
        elif el.tag == "polygon":
            pts = tuple(
                (r.real(v, "x", 0.0), r.real(v, "y", 0.0)) for v in r.children(el, "vertice")
            )
            z = max((r.real(v, "z", 0.0) for v in r.children(el, "vertice")), default=0.0)
            if len(pts) >= 3:
                out.append(_shape(r, el, "polygon", (pts,), z))
        elif el.tag == "line":
            pos = r.reals(el, "position", {"x": 0.0, "y": 0.0, "z": 0.0, "angle": 0.0})
            size = r.reals(el, "size", {"width": 0.1, "length": 1.0})
            base = _rectangle(pos["x"], pos["y"], math.radians(pos["angle"]), size)
            out.extend(_expanded(r, el, "line", base, pos["z"]))
        elif el.tag == "arc":
            c = r.reals(el, "center", {"x": 0.0, "y": 0.0, "z": 0.0})
            rad = r.reals(el, "radius", {"inner": 0.0, "outer": 1.0})
            ang = r.reals(el, "angle_deg", {"start": 0.0, "stop": 180.0, "step": 15.0})
            base = _arc(r, el, c["x"], c["y"], rad["inner"], rad["outer"], ang)
            out.extend(_expanded(r, el, "arc", base, c["z"]))
    return out


def _shape(
    r: Reader, el: etree._Element, kind: str, polygons: tuple[Polygon, ...], z: float
) -> TrackShape:
    color = _DEFAULT_COLOR
    for c in r.children(el, "color"):
        color = r.rgb24(c, "rgb24", color)
        color = (*color[:3], r.real(c, "alpha", color[3]))
    tags = tuple((t.get("value") or "").strip() for t in r.children(el, "tag"))
    return TrackShape(
        kind=kind,
        polygons=polygons,
        z=z,
        color=color,
        tags=tags,
        source=Source(r.file, el.sourceline),
    )


def _rectangle(x: float, y: float, angle: float, size: dict[str, float]) -> tuple[Polygon, ...]:
    ux, uy = math.cos(angle), math.sin(angle)
    lx, ly = -uy, ux  # to the left of the direction
    length, width = size["length"], size["width"]
    return (
        (
            (x, y),
            (x + length * ux, y + length * uy),
            (x + length * ux + width * lx, y + length * uy + width * ly),
            (x + width * lx, y + width * ly),
        ),
    )


def _arc(
    r: Reader,
    el: etree._Element,
    cx: float,
    cy: float,
    inner: float,
    outer: float,
    ang: dict[str, float],
) -> tuple[Polygon, ...]:
    start, stop = math.radians(ang["start"]), math.radians(ang["stop"])
    step = math.radians(ang["step"]) if ang["step"] > 0 else math.radians(15.0)
    n = max(1, math.ceil(abs(stop - start) / step - 1e-9))
    if n > _MAX_SEGMENTS:
        r.warn(el, "limit", f"arc of {n} steps drawn with {_MAX_SEGMENTS}")
        n = _MAX_SEGMENTS
    quads = []
    for i in range(n):
        a0 = start + (stop - start) * i / n
        a1 = start + (stop - start) * (i + 1) / n
        quads.append(
            (
                (cx + inner * math.cos(a0), cy + inner * math.sin(a0)),
                (cx + outer * math.cos(a0), cy + outer * math.sin(a0)),
                (cx + outer * math.cos(a1), cy + outer * math.sin(a1)),
                (cx + inner * math.cos(a1), cy + inner * math.sin(a1)),
            )
        )
    return tuple(quads)


def _expanded(
    r: Reader, el: etree._Element, kind: str, base: tuple[Polygon, ...], z: float
) -> list[TrackShape]:
    rep = r.reals(el, "repeat", {"x_disp": 0.0, "y_disp": 0.0, "angle_disp": 0.0})
    times = r.integer(el, "repeat", "times", 1)  # a plain integer in SimTwo, not an expression
    if times > _MAX_COPIES:
        r.warn(el, "limit", f"<repeat times={times}> drawn {_MAX_COPIES} times only")
        times = _MAX_COPIES
    copies: list[tuple[Polygon, ...]] = []
    for i in range(max(1, times)):
        a = math.radians(rep["angle_disp"]) * i
        ca, sa = math.cos(a), math.sin(a)
        dx, dy = rep["x_disp"] * i, rep["y_disp"] * i
        copies.append(
            tuple(
                tuple((ca * x - sa * y + dx, sa * x + ca * y + dy) for x, y in poly)
                for poly in base
            )
        )
    flips = [(1, 1)]
    if r.has(el, "clone_hflip"):
        flips.append((-1, 1))
    if r.has(el, "clone_vflip"):
        flips.append((1, -1))
    if r.has(el, "clone_hvflip"):
        flips.append((-1, -1))
    out = []
    for fx, fy in flips:
        polys = tuple(tuple((fx * x, fy * y) for x, y in poly) for copy in copies for poly in copy)
        out.append(_shape(r, el, kind, polys, z))
    return out
