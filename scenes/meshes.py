"""Triangle meshes for PyBullet: textured cuboids as OBJ text, floor drawings as triangles."""

from __future__ import annotations

import numpy as np

from scenes.model import TrackShape, Vec3
from scenes.textures import texture_coords

_TRACK_LIFT = 2e-4  # m above the floor, so that drawings win the depth test against it


def box_obj(size: Vec3, scale: float) -> str:
    """An OBJ of a cuboid of full extents `size` (m), centred on its frame, with SimTwo's
    object-linear texture coordinates at `scale` repeats per metre (`texture_coords`)."""
    sx, sy, sz = (v / 2 for v in size)
    lines = []
    faces = []
    n = 0
    for ni, (normal, corners) in enumerate(_box_faces(sx, sy, sz), 1):
        lines.append(f"vn {normal[0]} {normal[1]} {normal[2]}")
        for x, y, z in corners:
            s, t = texture_coords(np.array(x), np.array(y), scale)
            lines.append(f"v {x:.9g} {y:.9g} {z:.9g}")
            lines.append(f"vt {float(s):.9g} {float(t):.9g}")
        base = n + 1
        faces.append(f"f {base}/{base}/{ni} {base + 1}/{base + 1}/{ni} {base + 2}/{base + 2}/{ni}")
        faces.append(f"f {base}/{base}/{ni} {base + 2}/{base + 2}/{ni} {base + 3}/{base + 3}/{ni}")
        n += 4
    return "\n".join(lines + faces) + "\n"


def _box_faces(sx: float, sy: float, sz: float):
    """The six faces of a box of half extents (sx, sy, sz): (normal, corners counter-clockwise
    seen from outside)."""
    return [
        ((0, 0, 1), [(-sx, -sy, sz), (sx, -sy, sz), (sx, sy, sz), (-sx, sy, sz)]),
        ((0, 0, -1), [(-sx, -sy, -sz), (-sx, sy, -sz), (sx, sy, -sz), (sx, -sy, -sz)]),
        ((1, 0, 0), [(sx, -sy, -sz), (sx, sy, -sz), (sx, sy, sz), (sx, -sy, sz)]),
        ((-1, 0, 0), [(-sx, -sy, -sz), (-sx, -sy, sz), (-sx, sy, sz), (-sx, sy, -sz)]),
        ((0, 1, 0), [(-sx, sy, -sz), (-sx, sy, sz), (sx, sy, sz), (sx, sy, -sz)]),
        ((0, -1, 0), [(-sx, -sy, -sz), (sx, -sy, -sz), (sx, -sy, sz), (-sx, -sy, sz)]),
    ]


def track_triangles(track: TrackShape) -> tuple[list[list[float]], list[int]]:
    """A floor drawing's polygons as world vertices (m, lifted just above the floor) and
    triangle indices, each polygon a fan facing up (+z)."""
    vertices: list[list[float]] = []
    indices: list[int] = []
    z = track.z + _TRACK_LIFT
    for poly in track.polygons:
        pts = _ccw(poly)
        start = len(vertices)
        vertices.extend([x, y, z] for x, y in pts)
        for k in range(1, len(pts) - 1):
            indices.extend([start, start + k, start + k + 1])
    return vertices, indices


def _ccw(poly: tuple[tuple[float, float], ...]) -> list[tuple[float, float]]:
    """The polygon's points counter-clockwise seen from above."""
    area = sum(
        x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(poly, poly[1:] + poly[:1], strict=True)
    )
    return list(poly) if area >= 0 else list(reversed(poly))
