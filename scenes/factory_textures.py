"""Textures of the bundled RobotAtFactory 4.0 scene (``scenes/robotatfactory4``).

Two kinds of image are written, all lossless PNG, 8-bit grey, byte-identical on every run:

* ``field.png``: the floor mat, 1920 x 1920 px, white, with the 33 floor ArUco markers and thin
  dark outlines of the warehouse and machine cells. It is applied in ``field.xml`` to the field
  cuboid (centred on the world origin, axes = world axes) with ``<texture scale='0.595'>``.
  SimTwo maps it object-linearly, so texture column ``u`` (0 = left) and row ``r``
  (0 = top of the stored image) show world

      y = ((u + 0.5) / 1920 - 0.5) / 0.595        x = ((r + 0.5) / 1920 - 0.5) / 0.595

  (metres; pixel centres at integer ``u``, ``r`` as in OpenCV). The top of the image is the
  -x end of the field and its left edge is -y.
* ``aruco_5x5_1000_NN.png`` for the wall markers NN = 50..65: the 7 x 7-cell marker (5 x 5 data
  cells plus the black border, no white quiet zone) in canonical orientation (ArUco corner 0 at
  the image's top-left). The XML stretches one image over the whole 55 mm marker plate.

World frame throughout: origin at the field centre, x along the 1.68 m side, y along the 1.18 m
side, z up; lengths in metres.

Run ``python -m scenes.factory_textures [OUTDIR]`` to write every texture (default OUTDIR: the
bundled scene folder).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from scenes.loader import BUNDLED_SCENE
from scenes.markers import ARUCO_DICTIONARY
from scenes.textures import texel_coords, texture_coords

__all__ = [
    "FLOOR_MARKERS",
    "FLOOR_MARKER_SIDE_M",
    "FLOOR_TEXTURE_NAME",
    "FLOOR_TEXTURE_PX",
    "FLOOR_TEXTURE_SCALE",
    "MARKER_CELLS",
    "MARKER_CLEARANCE_M",
    "SCENE_DIR",
    "WALL_MARKER_CELL_PX",
    "WALL_MARKER_IDS",
    "FloorMarker",
    "Rect",
    "aruco_dictionary",
    "cell_outlines",
    "floor_marker_corners",
    "machine_cells",
    "main",
    "marker_cells",
    "render_floor_texture",
    "render_wall_marker",
    "texture_to_world",
    "wall_marker_file_name",
    "warehouse_cells",
    "world_to_texture",
    "write_textures",
]

SCENE_DIR = BUNDLED_SCENE
"""The bundled scene folder; textures are written here by default."""

MARKER_CELLS = 7
"""Cells across one marker: 5 data cells plus a one-cell black border on each side."""

FLOOR_TEXTURE_NAME = "field.png"
FLOOR_TEXTURE_PX = 1920
"""Side of the square floor texture, pixels."""
FLOOR_TEXTURE_SCALE = 0.595
"""Texture repeats per metre, as given by ``<texture scale>`` on the field cuboid."""
FLOOR_MARKER_SIDE_M = 0.060
"""Side of a floor marker's black square (7 cells), metres."""

WALL_MARKER_IDS: tuple[int, ...] = tuple(range(50, 66))
WALL_MARKER_CELL_PX = 32
"""Pixels per cell of a wall marker image (224 x 224 px in all)."""

OUTLINE_WIDTH_M = 0.002
"""Width of the printed cell outlines, metres."""
OUTLINE_GREY = 40
"""Grey level of the printed cell outlines (0 black, 255 white)."""
MARKER_CLEARANCE_M = 0.010
"""White margin kept around every floor marker (a little over one 8.6 mm cell): outlines stop
there, so each marker keeps the quiet zone a detector needs."""

SUPERSAMPLING = 16
"""Sub-samples per texel edge when rasterising markers; edges land within 1/16 texel."""

# Field layout (world, metres), the same numbers as the constants in scene.xml.
WAREHOUSE_POS = (0.47, 0.54)
"""|x|, |y| of the warehouse centres: incoming at (-x, +y), outgoing at (+x, -y)."""
MACHINE_POS = (0.3475, 0.075)
"""|x|, |y| of the machine centres: A at (-x, -y), B at (+x, +y)."""
CELL_X = 0.15
"""Cell width along a warehouse (world x) and along a machine's back wall (world y)."""
CELL_Y = 0.08
"""Cell depth: warehouse along world y, machine along world x."""
WALL_THICKNESS = 0.02


@dataclass(frozen=True, slots=True)
class FloorMarker:
    """One ArUco marker printed on the floor mat.

    Attributes:
        marker_id: ID in ``DICT_5X5_1000``.
        x: World x of the marker centre, metres.
        y: World y of the marker centre, metres.
    """

    marker_id: int
    x: float
    y: float


# RobotAtFactory 4.0 floor markers where SimTwo renders them (spec §6.3, "centre" columns).
# All face +z with corner 0 -> corner 1 along world +x and corner 3 -> corner 0 along world +y.
FLOOR_MARKERS: tuple[FloorMarker, ...] = (
    FloorMarker(0, -0.6953, +0.3483),
    FloorMarker(1, -0.5453, +0.3483),
    FloorMarker(2, -0.3952, +0.3483),
    FloorMarker(3, -0.2451, +0.3483),
    FloorMarker(4, +0.0000, +0.3483),
    FloorMarker(5, +0.6953, +0.3483),
    FloorMarker(6, -0.0000, +0.1432),
    FloorMarker(7, +0.2271, +0.1432),
    FloorMarker(8, +0.4682, +0.1432),
    FloorMarker(9, +0.6954, +0.1432),
    FloorMarker(10, -0.6953, -0.0068),
    FloorMarker(11, -0.4682, -0.0068),
    FloorMarker(12, -0.2271, -0.0068),
    FloorMarker(13, +0.0000, -0.0068),
    FloorMarker(14, +0.2271, -0.0068),
    FloorMarker(15, +0.4682, -0.0068),
    FloorMarker(16, +0.6953, -0.0068),
    FloorMarker(17, -0.6953, -0.1568),
    FloorMarker(18, -0.4682, -0.1568),
    FloorMarker(19, -0.2271, -0.1568),
    FloorMarker(20, +0.0000, -0.1568),
    FloorMarker(21, -0.6953, -0.3617),
    FloorMarker(22, -0.0000, -0.3617),
    FloorMarker(23, +0.2451, -0.3617),
    FloorMarker(24, +0.3952, -0.3617),
    FloorMarker(25, +0.5453, -0.3617),
    FloorMarker(26, +0.6953, -0.3617),
    FloorMarker(30, +0.2271, +0.3483),
    FloorMarker(31, +0.4682, +0.3483),
    FloorMarker(32, -0.4682, -0.3617),
    FloorMarker(33, -0.2271, -0.3617),
    FloorMarker(34, -0.6954, +0.1432),
    FloorMarker(35, +0.6953, -0.1568),
)


@dataclass(frozen=True, slots=True)
class Rect:
    """An axis-aligned rectangle on the floor, world metres."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float

    def grown(self, margin: float) -> Rect:
        """Return the rectangle enlarged by ``margin`` metres on every side."""
        return Rect(
            self.x_min - margin, self.x_max + margin, self.y_min - margin, self.y_max + margin
        )


def wall_marker_file_name(marker_id: int) -> str:
    """Return the texture file name of wall marker ``marker_id``."""
    return f"aruco_5x5_1000_{marker_id:02d}.png"


def aruco_dictionary() -> cv2.aruco.Dictionary:
    """Return OpenCV's predefined ``DICT_5X5_1000``, the dictionary of every field marker."""
    return cv2.aruco.getPredefinedDictionary(ARUCO_DICTIONARY)


def marker_cells(marker_id: int) -> np.ndarray:
    """Return the 7 x 7 cell pattern of a marker, uint8, 0 = black, 255 = white.

    Row 0 is the marker's top row, column 0 its left column (canonical ArUco orientation).
    """
    return cv2.aruco.generateImageMarker(aruco_dictionary(), marker_id, MARKER_CELLS, None, 1)


def render_wall_marker(marker_id: int, cell_px: int = WALL_MARKER_CELL_PX) -> np.ndarray:
    """Return a wall marker image: 7 x 7 cells of ``cell_px`` pixels, no quiet zone, uint8."""
    cells = marker_cells(marker_id)
    # Whole pixels per cell keep the cell edges sharp in the stored image.
    return np.repeat(np.repeat(cells, cell_px, axis=0), cell_px, axis=1)


def world_to_texture(x: float, y: float) -> tuple[float, float]:
    """Map a world floor point (metres) to floor-texture pixel coordinates.

    Returns:
        ``(column, row)`` as continuous OpenCV coordinates (pixel centres at integers), with the
        SimTwo object-linear mapping of the field cuboid (see the module docstring).
    """
    s, t = texture_coords(x, y, FLOOR_TEXTURE_SCALE)
    column, row = texel_coords(s, t, FLOOR_TEXTURE_PX, FLOOR_TEXTURE_PX)
    return float(column), float(row)


def texture_to_world(column: float, row: float) -> tuple[float, float]:
    """Map floor-texture pixel coordinates back to a world floor point.

    Args:
        column: Continuous column, 0 = centre of the leftmost pixel.
        row: Continuous row, 0 = centre of the top pixel of the stored image.

    Returns:
        ``(x, y)`` in world metres.
    """
    n = FLOOR_TEXTURE_PX
    return ((row + 0.5) / n - 0.5) / FLOOR_TEXTURE_SCALE, (
        (column + 0.5) / n - 0.5
    ) / FLOOR_TEXTURE_SCALE


def floor_marker_corners(marker: FloorMarker) -> np.ndarray:
    """Return the world corners of a floor marker's black square, shape (4, 2), metres.

    Rows are ArUco corners 0..3 (top-left, top-right, bottom-right, bottom-left of the marker
    image): corner 0 -> 1 points along world +x and corner 3 -> 0 along world +y.
    """
    h = FLOOR_MARKER_SIDE_M / 2
    x, y = marker.x, marker.y
    return np.array([(x - h, y + h), (x + h, y + h), (x + h, y - h), (x - h, y - h)])


def warehouse_cells() -> list[Rect]:
    """Return the eight warehouse cells, world metres.

    A cell runs between the centres of its side walls and from the open front edge of the side
    walls to the face of the back wall; the outgoing warehouse is the point reflection of the
    incoming one.
    """
    wx, wy = WAREHOUSE_POS
    cells = []
    for k in range(4):
        x_centre = -wx + (k - 1.5) * CELL_X
        incoming = Rect(
            x_centre - CELL_X / 2,
            x_centre + CELL_X / 2,
            wy - CELL_Y / 2,
            wy + CELL_Y / 2 - WALL_THICKNESS / 2,
        )
        outgoing = Rect(-incoming.x_max, -incoming.x_min, -incoming.y_max, -incoming.y_min)
        cells += [incoming, outgoing]
    return cells


def machine_cells() -> list[Rect]:
    """Return the eight machine cells (2 x 2 either side of each back wall), world metres."""
    mx, my = MACHINE_POS
    cells = []
    for cx, cy in ((-mx, -my), (mx, my)):
        x_ranges = (
            (cx - WALL_THICKNESS / 2 - CELL_Y, cx - WALL_THICKNESS / 2),
            (cx + WALL_THICKNESS / 2, cx + WALL_THICKNESS / 2 + CELL_Y),
        )
        y_ranges = ((cy - CELL_X, cy), (cy, cy + CELL_X))
        cells += [Rect(*xr, *yr) for xr in x_ranges for yr in y_ranges]
    return cells


def cell_outlines(cells: Sequence[Rect], width: float = OUTLINE_WIDTH_M) -> Iterator[Rect]:
    """Yield the four strips (each ``width`` metres wide, centred on the edge) outlining cells."""
    h = width / 2
    for c in cells:
        yield Rect(c.x_min - h, c.x_max + h, c.y_min - h, c.y_min + h)
        yield Rect(c.x_min - h, c.x_max + h, c.y_max - h, c.y_max + h)
        yield Rect(c.x_min - h, c.x_min + h, c.y_min - h, c.y_max + h)
        yield Rect(c.x_max - h, c.x_max + h, c.y_min - h, c.y_max + h)


def _interval_coverage(lo: float, hi: float, n: int) -> np.ndarray:
    """Return, for each of ``n`` texels, the covered fraction of ``[lo, hi]``.

    ``lo`` and ``hi`` are texel-edge coordinates: texel ``i`` spans ``[i, i + 1]``.
    """
    edges = np.arange(n, dtype=np.float64)
    return np.clip(np.minimum(hi, edges + 1) - np.maximum(lo, edges), 0.0, 1.0)


def _rect_coverage(rect: Rect) -> np.ndarray:
    """Return the exact area fraction of every floor texel covered by ``rect``, float64.

    World x runs down the rows and world y along the columns, so an axis-aligned world
    rectangle is an axis-aligned texel block and its coverage is separable.
    """
    n = FLOOR_TEXTURE_PX
    col_lo, row_lo = world_to_texture(rect.x_min, rect.y_min)
    col_hi, row_hi = world_to_texture(rect.x_max, rect.y_max)
    # +0.5 turns pixel-centre coordinates into texel-edge coordinates.
    rows = _interval_coverage(row_lo + 0.5, row_hi + 0.5, n)
    cols = _interval_coverage(col_lo + 0.5, col_hi + 0.5, n)
    return np.outer(rows, cols)


def _outline_layer() -> np.ndarray:
    """Return the cell-outline coverage (0..1, float64) with every marker's margin kept clear."""
    n = FLOOR_TEXTURE_PX
    ink = np.zeros((n, n))
    for strip in cell_outlines([*warehouse_cells(), *machine_cells()]):
        np.maximum(ink, _rect_coverage(strip), out=ink)
    half = FLOOR_MARKER_SIDE_M / 2
    for m in FLOOR_MARKERS:
        keep_clear = Rect(m.x - half, m.x + half, m.y - half, m.y + half).grown(MARKER_CLEARANCE_M)
        ink *= 1.0 - _rect_coverage(keep_clear)
    return ink


def _affine_from_corners(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Return the 2 x 3 affine matrix mapping ``src`` points onto ``dst`` points (least squares).

    Solved in float64; ``cv2.getAffineTransform`` works in float32 only.
    """
    design = np.hstack([src, np.ones((len(src), 1))])
    solution, *_ = np.linalg.lstsq(design, dst, rcond=None)
    return solution.T


def _stamp_marker(texture: np.ndarray, marker: FloorMarker) -> None:
    """Darken ``texture`` (uint8, in place) with ``marker`` at its world pose.

    The 7 x 7 cell image is warped with nearest-neighbour sampling onto a supersampled patch
    around the marker, then box-averaged down to texels, so every texel gets the exact black
    area fraction of its footprint (to 1/SUPERSAMPLING texel).
    """
    k = SUPERSAMPLING
    cells = marker_cells(marker.marker_id)
    # Canonical corners of the cell image, OpenCV pixel-centre coordinates (cell i spans
    # [i - 0.5, i + 0.5]), in ArUco corner order TL, TR, BR, BL.
    e = MARKER_CELLS - 0.5
    src = np.array([(-0.5, -0.5), (e, -0.5), (e, e), (-0.5, e)])
    dst = np.array([world_to_texture(x, y) for x, y in floor_marker_corners(marker)])

    col0 = math.floor(dst[:, 0].min()) - 1
    row0 = math.floor(dst[:, 1].min()) - 1
    width = math.ceil(dst[:, 0].max()) + 2 - col0
    height = math.ceil(dst[:, 1].max()) + 2 - row0
    # Texel-centre coordinates of the patch -> supersampled pixel-centre coordinates.
    dst_fine = k * (dst - (col0, row0) + 0.5) - 0.5

    fine = cv2.warpAffine(
        cells,
        _affine_from_corners(src, dst_fine),
        (width * k, height * k),
        flags=cv2.INTER_NEAREST,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=255,
    )
    coarse = fine.reshape(height, k, width, k).astype(np.float64).mean(axis=(1, 3))
    patch = np.rint(coarse).astype(np.uint8)
    window = texture[row0 : row0 + height, col0 : col0 + width]
    np.minimum(window, patch, out=window)


def render_floor_texture() -> np.ndarray:
    """Return the floor texture, uint8 grey, FLOOR_TEXTURE_PX square, row 0 = top of image."""
    ink = _outline_layer()
    texture = np.rint(255.0 - ink * (255 - OUTLINE_GREY)).astype(np.uint8)
    for marker in FLOOR_MARKERS:
        _stamp_marker(texture, marker)
    return texture


def _write_png(path: Path, image: np.ndarray) -> None:
    """Write ``image`` as a PNG with fixed settings, so equal pixels give equal bytes."""
    ok, data = cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    if not ok:
        raise OSError(f"could not encode {path.name} as PNG")
    path.write_bytes(data.tobytes())


def write_textures(out_dir: Path | str = SCENE_DIR) -> list[Path]:
    """Write the floor texture and the 16 wall-marker textures into ``out_dir``.

    Returns:
        The written paths, floor texture first.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = [out / FLOOR_TEXTURE_NAME]
    _write_png(written[0], render_floor_texture())
    for marker_id in WALL_MARKER_IDS:
        path = out / wall_marker_file_name(marker_id)
        _write_png(path, render_wall_marker(marker_id))
        written.append(path)
    return written


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point: write all textures; returns the exit status."""
    parser = argparse.ArgumentParser(
        prog="python -m scenes.factory_textures",
        description="Write the RobotAtFactory 4.0 floor and wall-marker textures.",
    )
    parser.add_argument(
        "out_dir",
        nargs="?",
        type=Path,
        default=SCENE_DIR,
        help="output folder (default: the bundled scene folder)",
    )
    args = parser.parse_args(argv)
    for path in write_textures(args.out_dir):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
